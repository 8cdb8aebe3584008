# camera_blob_tracker defaults: the simulated diff-drive's patches and overhead camera.
# ros2 run adnode_ros camera_blob_tracker --ros-args --params-file <this file>
# For a real camera set camera_position / camera_orientation to its pose in odom (optical frame:
# z forward, x right, y down; quaternion [x, y, z, w]) and patch_height_m to the LEDs' height.
camera_blob_tracker:
  ros__parameters:
    front_hsv_low: [170, 120, 80]    # red: the hue range wraps through 0
    front_hsv_high: [10, 255, 255]
    rear_hsv_low: [110, 120, 80]     # blue
    rear_hsv_high: [130, 255, 255]
    min_area_px: 6
    patch_height_m: 0.082
    patch_separation_m: 0.1
    separation_tolerance_m: 0.03
    camera_position: [0.0, 0.0, 2.5]
    camera_orientation: [1.0, 0.0, 0.0, 0.0]
    search_margin_px: 24             # the window about the predicted patches (0: whole frames)
    full_search_every: 30
