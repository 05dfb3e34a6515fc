<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS participant profile for the testbed's own runs (main job, graph runner, tests,
  benchmarks): participant announcements every 0.25 s instead of every 3 s.

  Why: with Fast DDS 2.14 (ros-rclpy 7.1.6) and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, a
  node process that joins a running graph was often found only at the next periodic
  announcement; with this profile it is found within a fraction of a second
  (docs/interfaces.md, "Discovery").
  On localhost the extra traffic is one ~300-byte message per participant every 0.25 s.

  testbed_common.dds_discovery sets FASTRTPS_DEFAULT_PROFILES_FILE to this file for the
  processes it starts unless that variable (or FASTDDS_DEFAULT_PROFILES_FILE) is already set;
  rmw_fastrtps applies its own settings (discovery range, domain) on top of it.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="testbed_quick_discovery" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseDuration><sec>10</sec></leaseDuration>
            <leaseAnnouncement><sec>0</sec><nanosec>250000000</nanosec></leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
