# MPPI preset quadrotor: quadrotor hover and circle (paper: H 40, N 4096, λ 0.05, σ [0.25, 0.7, 0.7, 0.7]; cost J3).
# Ours (control/mppi/settings.py says why, with the measurements): λ 0.3, σ_yaw 0.1, actions bounded
# to the training data's range, w_q 5 and a velocity term w_v 0.3 (the paper's values do not hover).
# The one definition of MPPISettings.preset("quadrotor") (control/mppi/settings.py reads this file).
# ros2 run adnode_ros mppi_planner --ros-args --params-file <this file>
mppi_planner:
  ros__parameters:
    robot: quadrotor
    horizon: 40
    num_samples: 4096
    lambda_: 0.3
    noise_sigma: [0.25, 0.7, 0.7, 0.1]
    iterations: 1
    warm_start: true
    seed: 0
    device: cpu
    dtype: float32
    action_low: [-2.0, -2.0, -2.0, -0.5]
    action_high: [2.0, 2.0, 2.0, 0.5]
    quadrotor_critic:  # this task's critic (control/mppi/cost_weights.py)
      w_position: 10.0
      w_quaternion: 5.0
      w_velocity: 0.3
