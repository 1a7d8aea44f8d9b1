<?xml version="1.0" encoding="UTF-8" ?>
<!--
  bha_advisor's default Fast DDS profile: every DDS socket of the node, play, record and the
  tests on the loopback interface (127.0.0.1), no multicast, discovery by unicast to
  127.0.0.1 only. bha_advisor sets FASTRTPS_DEFAULT_PROFILES_FILE to this file unless it (or
  FASTDDS_DEFAULT_PROFILES_FILE) is already set.

  To open the graph to a rig network (other machines): set BHA_ADVISOR_DDS=network (Fast DDS
  defaults: all interfaces, multicast discovery), or point FASTRTPS_DEFAULT_PROFILES_FILE at
  your own profile, e.g. this file with the rig interface's address added to
  interfaceWhiteList, metatrafficUnicastLocatorList and defaultUnicastLocatorList, and the
  other machines' addresses in initialPeersList. See README, "Network exposure".

  Discovery: without multicast, a participant learns of an older one only from that one's
  periodic announcement (Fast DDS: every 3 s), so a subscriber started after its publisher
  waited 0.2-3 s to match (measured, idle machine: 1.4-1.9 s). Announcing every 0.5 s makes
  that 3-250 ms here. A participant killed without leaving the graph stays in it until its
  lease expires: 10 s (Fast DDS: 20 s), twenty announcements.

  Reliable writers: a reader acknowledges samples in answer to the writer's periodic
  heartbeat, every 3 s by Fast DDS default. play, the WITS bridge and the tests wait for the
  acknowledgement of each topic's first sample (bha_advisor/ros/matching.py), so they wait for
  that heartbeat: every 100 ms here (measured: 3.0 s -> 30-210 ms at load 10). A writer sends it
  only while a reader has not acknowledged everything.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>bha_advisor_loopback_udp</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="bha_advisor_loopback" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>bha_advisor_loopback_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <discovery_config>
            <leaseDuration><sec>10</sec></leaseDuration>
            <leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec></leaseAnnouncement>
          </discovery_config>
          <metatrafficUnicastLocatorList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </initialPeersList>
        </builtin>
        <defaultUnicastLocatorList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </defaultUnicastLocatorList>
      </rtps>
    </participant>
    <data_writer profile_name="bha_advisor_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
