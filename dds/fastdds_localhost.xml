<?xml version="1.0" encoding="UTF-8"?>
<!--
  grstab: Fast DDS profile that keeps every DDS participant on this machine (docs/security.md).

  Fast DDS 2.14 (the version under ROS 2 Jazzy's rmw_fastrtps_cpp) binds its UDP sockets on every
  interface (0.0.0.0) by default, even with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, which only
  restricts whom discovery talks to. This profile, the default participant profile of every node
  that reads it, replaces the built-in transports by
    - shared memory (same-host data, no socket at all), and
    - UDPv4 restricted to the loopback interface (127.0.0.1: discovery and anything SHM cannot carry),
  and turns multicast discovery off (peers are found by unicast on 127.0.0.1, participant ids 0-31 of the
  domain), so that no socket is bound to 0.0.0.0 or to an external address.

  Use:  export FASTRTPS_DEFAULT_PROFILES_FILE=$PWD/dds/fastdds_localhost.xml
        (FASTDDS_DEFAULT_PROFILES_FILE is the name Fast DDS 3 reads; setting both does no harm.)
  The tests (tests/ros_helpers.py isolated_ros_env) and the demo (tools/scenario.py) set it.
  Checked by tests/test_dds_profile.py (the sockets of a node with and without it, and pub/sub with it).
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>grstab_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>grstab_loopback_udpv4</transport_id>
        <type>UDPv4</type>
        <!-- participants found per host through the initial peer 127.0.0.1 (participant ids 0 to 31),
             as rmw_fastrtps_cpp's own localhost transport -->
        <maxInitialPeersRange>32</maxInitialPeersRange>
        <interfaces>
          <allowlist>
            <interface name="127.0.0.1"/>
          </allowlist>
        </interfaces>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="grstab_localhost" is_default_profile="true">
      <rtps>
        <useBuiltinTransports>false</useBuiltinTransports>
        <userTransports>
          <transport_id>grstab_shm</transport_id>
          <transport_id>grstab_loopback_udpv4</transport_id>
        </userTransports>
        <builtin>
          <metatrafficUnicastLocatorList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </initialPeersList>
        </builtin>
        <defaultUnicastLocatorList>
          <locator>
            <udpv4>
              <address>127.0.0.1</address>
            </udpv4>
          </locator>
        </defaultUnicastLocatorList>
      </rtps>
    </participant>
  </profiles>
</dds>
