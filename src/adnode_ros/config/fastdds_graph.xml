<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile of the adnode graphs (adnode graph / the launch files set
  FASTRTPS_DEFAULT_PROFILES_FILE to this file unless it is already set).

  Why: Fast DDS's default shared-memory segment is 512 KiB per participant. A 640x480 bgr8
  camera frame is 900 KiB, two per control step, so the sim_bridge's segment is always full:
  its small messages (/cmd_applied) then miss their first send and wait for the reliable
  writer's heartbeat, arriving up to 3 s late (measured: median 45 ms after the next step's
  odometry, 2.9 s worst). With a 32 MiB segment every message goes out at once.

  Every reliable writer heartbeats every 100 ms instead of Fast DDS's 3 s: a sample that is lost
  anyway is repaired by the reader's NACK on the next heartbeat, and while data flows the next
  sample reveals the gap, but after the last one only the periodic heartbeat does. Measured
  (adnode bench graph, diff-drive, AMD EPYC): the bag's last camera frame reached the tracker
  98 ms to 2.7 s late in 5 of 6 runs with 3 s; 19-37 ms in 3 of 3 with 100 ms.

  Two hosts (adnode graph <graph>, part robot on one, part planner on the other): use this
  file on both. The builtin transports stay on, so nodes on the same host talk through shared
  memory and nodes on different hosts through UDPv4 (Fast DDS picks per peer; measured between
  two network namespaces: the messages crossed the veth link). Discovery: same ROS_DOMAIN_ID,
  ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET, and ROS_STATIC_PEERS=<the other host> where multicast
  does not pass (config/graph_two_hosts.env).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>shm_camera_frames</transport_id>
      <type>SHM</type>
      <segment_size>33554432</segment_size>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="adnode_graph" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>shm_camera_frames</transport_id>
      </userTransports>
      <useBuiltinTransports>true</useBuiltinTransports>
    </rtps>
  </participant>
  <data_writer profile_name="adnode_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>100000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
