# random_driver on the simulated diff-drive (`adnode graph sim_diffdrive --driver random`): the
# data-collection policy of `adnode collect diffdrive --action-hold 5` (uniform actions in the
# bounds, re-drawn every 5 steps: models/README.md), kept inside the 2 m x 2 m arena by the
# boundary rule (layout is not read for the diff-drive).
# ros2 run adnode_ros random_driver --ros-args --params-file <this file> -p use_sim_time:=true
random_driver:
  ros__parameters:
    robot: diffdrive
    mode: uniform
    nominal: [0.0, 0.0]
    noise_sigma: [0.5, 0.4]
    hold_steps: 5
    seed: 0
    layout: bare_table
    margin_m: 0.3
    lookahead_s: 0.5
    release_m: 0.1
    return_speed: 0.3
    drive_heading_tol: 0.5
