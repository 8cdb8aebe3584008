# sphero_driver: a Sphero BOLT over Bluetooth (spherov2 + bleak; BlueZ and the D-Bus system bus).
# ros2 run adnode_ros sphero_driver --ros-args --params-file <this file> -p toy_name:=SB-1A2B
# The patch colours match camera_blob_tracker.yaml (front red, rear blue); aim the robot so that
# heading 0 points where you want it and put front_patch_rect on the matrix edge facing it.
sphero_driver:
  ros__parameters:
    toy_name: ""              # empty = the first BOLT the scan finds
    scan_timeout_s: 10.0
    connect_attempts: 3
    reconnect_initial_s: 0.5
    reconnect_max_s: 8.0
    command_timeout_s: 0.5    # node clock; the Sphero's control step is 4/60 s
    initial_heading_deg: 0.0
    yaw_at_zero_rad: 0.0
    front_patch_rgb: [255, 0, 0]
    rear_patch_rgb: [0, 0, 255]
    front_patch_rect: [2, 0, 5, 1]
    rear_patch_rect: [2, 6, 5, 7]
    battery_period_s: 5.0
