<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile without shared memory: UDPv4 on 127.0.0.1 only. The two parts of a split
  graph (adnode graph <graph> with its part option, robot or planner) on ONE host, talking
  through the network stack as they do between two hosts: tests/system/test_graph_split.py
  and adnode bench graph (its split row) use it. Nothing leaves the machine (every socket is bound to
  127.0.0.1).

  Use it with ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET (or unset), not LOCALHOST: with LOCALHOST
  rmw_fastrtps adds a shared-memory transport of its own to the participant (measured: a
  512 KiB /dev/shm/fastrtps_* segment mapped), and the parts would talk through it.

  Between two machines use fastdds_graph.xml on both (shared memory within a host, UDPv4
  between hosts); see README "Running the graph on two machines".
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>udp_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="adnode_graph_udp_loopback" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>udp_loopback</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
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
