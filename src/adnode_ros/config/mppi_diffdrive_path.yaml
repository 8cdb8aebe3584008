# MPPI preset diffdrive_path: diff-drive path tracking (paper: H 15, N 800, λ 1e-4, σ [0.5, 0.3]; cost J2).
# The one definition of MPPISettings.preset("diffdrive_path") (control/mppi/settings.py reads this file).
# ros2 run adnode_ros mppi_planner --ros-args --params-file <this file>
mppi_planner:
  ros__parameters:
    robot: diffdrive
    horizon: 15
    num_samples: 800
    lambda_: 0.0001
    noise_sigma: [0.5, 0.3]
    iterations: 1
    warm_start: true
    seed: 0
    device: cpu
    dtype: float32
    action_low: []
    action_high: []
    path_critic:  # this task's critic (control/mppi/cost_weights.py)
      w_position: 100.0
      w_velocity: 1.0
      w_heading: 0.5
      path_speed: 0.3
