# mppi_planner node settings for the quadrotor graph (MPPI settings: mppi_quadrotor.yaml).
# A relative model_path is looked up in the working directory, then in the package's
# share/adnode_ros (colcon installs models/ there), then in the source checkout; set
# models_dir to use your own checkpoints folder (models_dir/<robot>/<kind>).
mppi_planner:
  ros__parameters:
    mode: lockstep
    model_path: models/quadrotor/adnode_p2
    task: hover
    goal: [0.0, 0.0, 0.0]
    lockstep_wait_s: 1.0
    odom_timeout_s: 0.1
    threads: 1
    warmup_seed: 0
    explore_prob: 0.0
    publish_planned_path: true
    max_odom_jump_m: 0.25     # odometry this far from the last within an episode: safe command
    goal_limit_m: 1.0
