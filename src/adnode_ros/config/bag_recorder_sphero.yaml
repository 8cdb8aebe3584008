# bag_recorder for the Sphero graphs: what `adnode train sphero --state-topic /robot/odom` reads
# (/robot/odom, /cmd_applied, the texture_labeler's /sim/env_factors) plus the poses, commands and
# latents; the graphs add /clock and /sim/ground_truth (stand-in) or /sphero/battery (hardware).
# ros2 run adnode_ros bag_recorder --ros-args --params-file <this file> -p output:=bags/run1
# Each topic is subscribed at start-up as the project's type of that topic; name others'
# types in `types` (one per topic, same order).
bag_recorder:
  ros__parameters:
    topics: [/robot/odom, /robot/pose, /cmd_applied, /cmd_vel, /sim/env_factors, /robot/latent]
    output: ""
    robot: sphero
    split_duration_s: 1.0
    compression: zstd
    queue_depth: 100
    drain_idle_s: 0.2
    drain_timeout_s: 2.0
