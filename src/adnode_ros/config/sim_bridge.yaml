# sim_bridge defaults: the MuJoCo diff-drive robot, lock-step, radial friction field.
# ros2 run adnode_ros sim_bridge --ros-args --params-file <this file>
sim_bridge:
  ros__parameters:
    robot: diffdrive
    field: radial
    field_period_steps: 10
    seed: 0
    mode: lockstep
    lockstep_wait_s: 1.0
    command_timeout_s: 0.5
    camera_enabled: true
    camera_width: 640
    camera_height: 480
    camera_fps: 50.0
    episode_steps: 0
    episodes: 0
    episode_gap_s: 1.0
