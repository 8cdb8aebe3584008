# sim_bridge as the Sphero BOLT stand-in (sim/sphero.py): the MuJoCo diff-drive robot on a 9-ft
# pool table with paper patches from a layout file (config/sphero_layouts), driven through the
# Sphero command mapping, 15 Hz control on a 60 fps camera (a command every 4 frames), lock-step.
# No /sim/env_factors: texture_labeler publishes the friction label from /robot/pose, as on
# hardware. ros2 run adnode_ros sim_bridge --ros-args --params-file <this file>
sim_bridge:
  ros__parameters:
    robot: sphero
    layout: layout1
    random_start: true
    seed: 0
    mode: lockstep
    lockstep_wait_s: 1.0
    command_timeout_s: 0.5
    camera_enabled: true
    camera_width: 640
    camera_height: 480
    camera_fps: 60.0
    episode_steps: 0
    episodes: 0
    episode_gap_s: 1.0
