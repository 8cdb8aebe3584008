# mppi_planner node settings for the diff-drive graph (the MPPI settings come from
# mppi_diffdrive_goal.yaml, or mppi_diffdrive_path.yaml with task: stadium).
# ros2 run adnode_ros mppi_planner --ros-args --params-file mppi_diffdrive_goal.yaml \
#   --params-file <this file>
# A relative model_path is looked up in the working directory, then in the package's
# share/adnode_ros (colcon installs models/ there), then in the source checkout; set
# models_dir to use your own checkpoints folder (models_dir/<robot>/<kind>).
mppi_planner:
  ros__parameters:
    mode: lockstep
    model_path: models/diffdrive/adnode_p2
    task: goal
    goal: [0.0, 0.0]
    lockstep_wait_s: 1.0     # = the sim_bridge's lockstep_wait_s
    odom_timeout_s: 0.2
    threads: 1
    warmup_seed: 0           # = the sim_bridge's seed, so episode e draws warm-up seed + e
    explore_prob: 0.0
    publish_planned_path: true
    max_odom_jump_m: 0.25     # odometry this far from the last within an episode: safe command
    goal_limit_m: 1.0          # the arena is ±1 m
