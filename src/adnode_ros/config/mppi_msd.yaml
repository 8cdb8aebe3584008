# MPPI preset msd: mass-spring-damper (docs/architecture.md: H 20, N 500, λ 1e-2, σ 5 N; cost Σ w_p x² + w_v ẋ²).
# The one definition of MPPISettings.preset("msd") (control/mppi/settings.py reads this file).
# ros2 run adnode_ros mppi_planner --ros-args --params-file <this file>
mppi_planner:
  ros__parameters:
    robot: msd
    horizon: 20
    num_samples: 500
    lambda_: 0.01
    noise_sigma: [5.0]
    iterations: 1
    warm_start: true
    seed: 0
    device: cpu
    dtype: float32
    action_low: []
    action_high: []
    msd_critic:  # this task's critic (control/mppi/cost_weights.py)
      w_position: 100.0
      w_velocity: 1.0
