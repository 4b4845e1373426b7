<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS participant profile for tests and benchmarks: ten initial announcements 50 ms apart
  and a 250 ms lease announcement, so a new process is discovered in about 0.25 s instead of
  up to 2.5 s. Selected with FASTRTPS_DEFAULT_PROFILES_FILE (tests/support/rosproc.py does that).
  Discovery stays on this machine through ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="snake_fast_discovery" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseDuration>
            <sec>10</sec>
          </leaseDuration>
          <leaseAnnouncement>
            <sec>0</sec>
            <nanosec>250000000</nanosec>
          </leaseAnnouncement>
          <initialAnnouncements>
            <count>10</count>
            <period>
              <sec>0</sec>
              <nanosec>50000000</nanosec>
            </period>
          </initialAnnouncements>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
