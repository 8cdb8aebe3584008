# bag_recorder: what the diff-drive graph records (the topics training and replay need).
# ros2 run adnode_ros bag_recorder --ros-args --params-file <this file> -p output:=bags/run1
# With use_sim_time:=true messages are logged at sim time (/clock).
bag_recorder:
  ros__parameters:
    topics: [/clock, /robot/odom, /robot/pose, /cmd_applied, /sim/ground_truth,
             /sim/env_factors, /robot/latent, /camera/image_raw, /camera/camera_info]
    output: ""
    robot: diffdrive
    split_duration_s: 1.0
    compression: zstd
    discovery_period_s: 0.5
    queue_depth: 100
