# bag_recorder: what the diff-drive graph records (the topics training and replay need).
# ros2 run adnode_ros bag_recorder --ros-args --params-file <this file> -p output:=bags/run1
# With use_sim_time:=true messages are logged at sim time (/clock).
# Each topic is subscribed at start-up as the project's type of that topic; name others'
# types in `types` (one per topic, same order).
bag_recorder:
  ros__parameters:
    topics: [/clock, /robot/odom, /robot/pose, /cmd_applied, /sim/ground_truth,
             /sim/env_factors, /robot/latent, /camera/image_raw, /camera/camera_info]
    output: ""
    robot: diffdrive
    split_duration_s: 1.0
    compression: zstd
    queue_depth: 100
    drain_idle_s: 0.2
    drain_timeout_s: 2.0
