# latent_inference for the Sphero graphs: the AD-NODE Phase 2 model trained on the sim stand-in
# (models/sphero, see models/README.md; retrain from your robot's bags for hardware).
# ros2 run adnode_ros latent_inference --ros-args --params-file <this file>
# A relative model_path is looked up in the working directory, then in the package's
# share/adnode_ros (colcon installs models/ there), then in the source checkout; set
# models_dir to use your own checkpoints folder (models_dir/<robot>/<kind>).
latent_inference:
  ros__parameters:
    model_path: models/sphero/adnode_p2
    robot: sphero
    device: cpu
    threads: 1
    pair_wait_s: 0.5
    stored_latents: 32
    online_learning:
      enabled: false
      # low / high (one value per factor) unset: the training factors' range widened by one
      # span on each side; prior unset: the checkpoint's adapted estimate, else the middle
      prior_std: 1.0
      process_std: 0.05
      residual_std: 0.5
      max_step: 0.25
      guard_window: 10
      guard_horizon: 5
      change_threshold: 0.0   # the change test, off (docs/learning.md)
      change_window: 4
      change_baseline: 50
      explore_prob: 0.1
      output_path: ""
      queue_size: 256
