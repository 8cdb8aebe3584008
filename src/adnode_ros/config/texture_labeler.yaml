# texture_labeler: the friction label (assigned coefficient: table 0.5, paper 0.2) of the
# texture under the robot on /sim/env_factors, from /robot/pose and a hand-labelled layout file
# (config/sphero_layouts; measure the table and each paper sheet in odom).
# ros2 run adnode_ros texture_labeler --ros-args --params-file <this file>
texture_labeler:
  ros__parameters:
    layout: bare_table
