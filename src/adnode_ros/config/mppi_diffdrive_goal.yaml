# MPPI preset diffdrive_goal: diff-drive goal reaching (paper: H 20, N 500, λ 1e-2, σ [0.1, 0.1]; cost J1).
# The one definition of MPPISettings.preset("diffdrive_goal") (control/mppi/settings.py reads this file).
# ros2 run adnode_ros mppi_planner --ros-args --params-file <this file>
mppi_planner:
  ros__parameters:
    robot: diffdrive
    horizon: 20
    num_samples: 500
    lambda_: 0.01
    noise_sigma: [0.1, 0.1]
    iterations: 1
    warm_start: true
    seed: 0
    device: cpu
    dtype: float32
    action_low: []
    action_high: []
    goal_critic:  # this task's critic (control/mppi/cost_weights.py)
      w_velocity: 1.0
      w_heading: 0.5
      goal_speed: 0.6
      slow_radius: 0.3
      heading_fade_radius: 0.05
