# camera_driver: the first USB camera with the sample (simulated overhead) calibration.
# ros2 run adnode_ros camera_driver --ros-args --params-file <this file>
#   -p calibration_file:=<your camera's calibration YAML>   (or -p video_file:=run.mp4 -p device:=-1)
camera_driver:
  ros__parameters:
    device: 0
    video_file: ""
    fps: 0.0
    loop: false
    calibration_file: overhead_camera.yaml
    frame_id: camera_optical_frame
