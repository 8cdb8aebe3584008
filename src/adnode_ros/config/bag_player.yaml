# bag_player: replay the camera of a recorded diff-drive run (set bag to your bag folder).
# ros2 run adnode_ros bag_player --ros-args --params-file <this file> -p bag:=bags/run1
bag_player:
  ros__parameters:
    bag: bags/diffdrive_sample
    rate: 1.0
    topics: [/camera/image_raw, /camera/camera_info]
    loop: false
    loop_gap_s: 0.25
    clock: true
    wait_for_subscribers_s: 0.0
    start_delay_s: 0.0
    queue_depth: 10
