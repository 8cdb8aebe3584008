# latent_inference for the quadrotor graph: the AD-NODE Phase 2 model (history latent).
# ros2 run adnode_ros latent_inference --ros-args --params-file <this file>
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
