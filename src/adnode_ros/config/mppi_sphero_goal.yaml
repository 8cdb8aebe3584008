# MPPI preset sphero_goal: Sphero BOLT goal reaching (Table 4; cost J1 on [x, y, cos θ, sin θ, ẋ, ẏ, ω]):
# the diff-drive goal preset with u_turn bounded to ±0.3 rad per step (control/mppi/settings.py says why)
# and λ 0.1, chosen on the in-process Table 4 loop for both models (scripts/sphero_presets.py,
# docs/sphero.md): the diff-drive's 0.01 left an effective sample size of 1-2.
# The one definition of MPPISettings.preset("sphero_goal") (control/mppi/settings.py reads this file).
# ros2 run adnode_ros mppi_planner --ros-args --params-file <this file>
mppi_planner:
  ros__parameters:
    robot: sphero
    horizon: 20
    num_samples: 500
    lambda_: 0.1
    noise_sigma: [0.1, 0.1]
    iterations: 1
    warm_start: true
    seed: 0
    device: cpu
    dtype: float32
    action_low: [-1.0, -0.3]
    action_high: [1.0, 0.3]
    goal_critic:  # this task's critic (control/mppi/cost_weights.py)
      w_velocity: 1.0
      w_heading: 0.5
      goal_speed: 0.6
      slow_radius: 0.3
      heading_fade_radius: 0.05
