# latent_inference for the quadrotor graph: the AD-NODE Phase 2 model (history latent).
# ros2 run adnode_ros latent_inference --ros-args --params-file <this file>
# A relative model_path is looked up in the working directory, then in the package's
# share/adnode_ros (colcon installs models/ there), then in the source checkout; set
# models_dir to use your own checkpoints folder (models_dir/<robot>/<kind>).
latent_inference:
  ros__parameters:
    model_path: models/quadrotor/adnode_p2
    robot: quadrotor
    device: cpu
    threads: 1
    pair_wait_s: 0.5
    stored_latents: 32
    online_learning:
      enabled: false
      # form (b)'s range: training drew d_x in [-1, 1] N with d_y = d_z = 0 (g knows only d_x)
      low: [-5.0, 0.0, 0.0]
      high: [5.0, 0.0, 0.0]
      prior: [0.0, 0.0, 0.0]
