# MPPI preset sphero_path: Sphero BOLT path tracking (Table 4's circle; cost J2 on [x, y, cos θ, sin θ, ẋ, ẏ, ω]):
# the diff-drive path preset with u_turn bounded to ±0.3 rad per step, λ 1 and σ (0.2, 0.1), chosen on
# the in-process Table 4 loop for both models (control/mppi/settings.py says how).
# The one definition of MPPISettings.preset("sphero_path") (control/mppi/settings.py reads this file).
# ros2 run adnode_ros mppi_planner --ros-args --params-file <this file>
mppi_planner:
  ros__parameters:
    robot: sphero
    horizon: 15
    num_samples: 800
    lambda_: 1.0
    noise_sigma: [0.2, 0.1]
    iterations: 1
    warm_start: true
    seed: 0
    device: cpu
    dtype: float32
    action_low: [-1.0, -0.3]
    action_high: [1.0, 0.3]
    path_critic:  # this task's critic (control/mppi/cost_weights.py)
      w_position: 100.0
      w_velocity: 1.0
      w_heading: 0.5
      path_speed: 0.3
