rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  relative_file_paths:
  - sphero_test_0.mcap
  duration:
    nanoseconds: 45000000000
  starting_time:
    nanoseconds_since_epoch: 0
  message_count: 3018
  topics_with_message_count:
  - topic_metadata:
      name: /robot/odom
      type: nav_msgs/msg/Odometry
      serialization_format: cdr
      offered_qos_profiles: []
      type_description_hash: RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0
    message_count: 606
  - topic_metadata:
      name: /sim/env_factors
      type: sensor_msgs/msg/JointState
      serialization_format: cdr
      offered_qos_profiles: []
      type_description_hash: RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
    message_count: 606
  - topic_metadata:
      name: /cmd_vel
      type: geometry_msgs/msg/Twist
      serialization_format: cdr
      offered_qos_profiles: []
      type_description_hash: RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a
    message_count: 600
  - topic_metadata:
      name: /cmd_applied
      type: geometry_msgs/msg/TwistStamped
      serialization_format: cdr
      offered_qos_profiles: []
      type_description_hash: RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64
    message_count: 600
  - topic_metadata:
      name: /sim/ground_truth
      type: nav_msgs/msg/Odometry
      serialization_format: cdr
      offered_qos_profiles: []
      type_description_hash: RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0
    message_count: 606
  compression_format: ''
  compression_mode: ''
  files:
  - path: sphero_test_0.mcap
    starting_time:
      nanoseconds_since_epoch: 0
    duration:
      nanoseconds: 45000000000
    message_count: 3018
  custom_data:
    adnode.robot: sphero
  ros_distro: jazzy
