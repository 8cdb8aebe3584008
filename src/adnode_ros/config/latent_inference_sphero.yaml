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
      period_steps: 25
      buffer_size: 10000
      lr: 0.001
      explore_prob: 0.1
      batch_size: 128
      steps_per_update: 20
      seed: 0
      output_path: ""
