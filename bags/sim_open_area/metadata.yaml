rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 44900000000
  files:
  - duration:
      nanoseconds: 44900000000
    message_count: 563
    path: bag.mcap
    starting_time:
      nanoseconds_since_epoch: 1000100000000
  message_count: 563
  relative_file_paths:
  - bag.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1000100000000
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 450
    topic_metadata:
      name: /crowd/tracks
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/PointCloud2
      type_description_hash: 
        RIHS01_9198cabf7da3796ae6fe19c4cb3bdd3525492988c70522628af5daa124bae2b5
  - message_count: 113
    topic_metadata:
      name: /crowd/causal_effects_gt
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/PointCloud2
      type_description_hash: 
        RIHS01_9198cabf7da3796ae6fe19c4cb3bdd3525492988c70522628af5daa124bae2b5
  version: 9
