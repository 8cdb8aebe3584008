# random_driver: random Sphero actions for data collection, kept on the table (the paper's
# "random actions from a randomly placed location"). Use the layout file of the table you drive
# on (its table rectangle bounds the robot).
# ros2 run adnode_ros random_driver --ros-args --params-file <this file>
random_driver:
  ros__parameters:
    mode: nominal_noise        # as `adnode collect sphero` (collect/sphero.py: u_turn
    nominal: [0.0, 0.0]        # within what the heading can follow; uniform draws up to pi/4
    noise_sigma: [0.5, 0.15]   # per step let the commanded heading run away)
    hold_steps: 5
    seed: 0
    layout: bare_table
    margin_m: 0.3
    lookahead_s: 0.5
    release_m: 0.1
    return_speed: 0.3
    drive_heading_tol: 0.5
