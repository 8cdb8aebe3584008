# bag_recorder: what the quadrotor graph records (no camera).
# Each topic is subscribed at start-up as the project's type of that topic; name others'
# types in `types` (one per topic, same order).
bag_recorder:
  ros__parameters:
    topics: [/clock, /robot/odom, /cmd, /cmd_applied, /sim/ground_truth, /sim/env_factors,
             /robot/latent]
    output: ""
    robot: quadrotor
    split_duration_s: 1.0
    compression: zstd
    queue_depth: 100
    drain_idle_s: 0.2
    drain_timeout_s: 2.0
