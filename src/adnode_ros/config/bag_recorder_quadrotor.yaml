# bag_recorder: what the quadrotor graph records (no camera).
bag_recorder:
  ros__parameters:
    topics: [/clock, /robot/odom, /cmd, /cmd_applied, /sim/ground_truth, /sim/env_factors,
             /robot/latent]
    output: ""
    robot: quadrotor
    split_duration_s: 1.0
    compression: zstd
    discovery_period_s: 0.5
    queue_depth: 100
