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
  </profiles>
</dds>
