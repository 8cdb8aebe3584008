# mppi_planner node settings for the Sphero graphs (the MPPI settings come from
# mppi_sphero_goal.yaml, or mppi_sphero_path.yaml with task: sphero_circle). Lock-step against
# the sim stand-in (sim_sphero); the hardware graph (sphero) overrides mode: realtime.
# ros2 run adnode_ros mppi_planner --ros-args --params-file mppi_sphero_goal.yaml \
#   --params-file <this file>
# A relative model_path is looked up in the working directory, then in the package's
# share/adnode_ros (colcon installs models/ there), then in the source checkout; set
# models_dir to use your own checkpoints folder (models_dir/<robot>/<kind>).
mppi_planner:
  ros__parameters:
    mode: lockstep
    model_path: models/sphero/adnode_p2
    task: goal                 # goal: the table centre (no goal parameter = the origin);
                               # sphero_circle: Table 4's circle (takes no goal)
    lockstep_wait_s: 1.0       # = the sim_bridge's lockstep_wait_s
    odom_timeout_s: 0.3        # realtime: 4.5 control steps of 4/60 s (Bluetooth and camera delay)
    threads: 1
    warmup_seed: 0             # = the sim_bridge's seed, so episode e draws warm-up seed + e
    explore_prob: 0.0
    publish_planned_path: true
    max_odom_jump_m: 0.25      # odometry this far from the last within an episode: safe command
    goal_limit_m: 1.27         # the 9-ft pool table is 2.54 m x 1.27 m, centred on odom
