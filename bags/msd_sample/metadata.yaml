rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  relative_file_paths:
  - msd_sample_0.mcap
  duration:
    nanoseconds: 27000000000
  starting_time:
    nanoseconds_since_epoch: 0
  message_count: 1616
  topics_with_message_count:
  - topic_metadata:
      name: /sim/ground_truth
      type: nav_msgs/msg/Odometry
      serialization_format: cdr
      offered_qos_profiles: []
      type_description_hash: RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0
    message_count: 408
  - topic_metadata:
      name: /sim/env_factors
      type: sensor_msgs/msg/JointState
      serialization_format: cdr
      offered_qos_profiles: []
      type_description_hash: RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
    message_count: 408
  - topic_metadata:
      name: /cmd
      type: geometry_msgs/msg/TwistStamped
      serialization_format: cdr
      offered_qos_profiles: []
      type_description_hash: RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64
    message_count: 400
  - topic_metadata:
      name: /cmd_applied
      type: geometry_msgs/msg/TwistStamped
      serialization_format: cdr
      offered_qos_profiles: []
      type_description_hash: RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64
    message_count: 400
  compression_format: ''
  compression_mode: ''
  files:
  - path: msd_sample_0.mcap
    starting_time:
      nanoseconds_since_epoch: 0
    duration:
      nanoseconds: 27000000000
    message_count: 1616
  custom_data:
    adnode.robot: msd
  ros_distro: jazzy
