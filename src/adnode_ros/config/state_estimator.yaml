# state_estimator defaults: diff-drive, 50 fps camera, dt = 0.04 s (two frames per step),
# frame indices from stamps (simulation and replay). A live camera: mode: live.
# ros2 run adnode_ros state_estimator --ros-args --params-file <this file>
state_estimator:
  ros__parameters:
    fps: 50.0
    control_dt_s: 0.04
    mode: stamp
    buffer_frames: 8
    stored_states: 32
