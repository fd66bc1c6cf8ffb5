<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS participant profile that `mission` and the test harness use when no Fast DDS
  profile of your own is set (rocker_bogie_sim/ros/discovery.py). A new participant announces
  itself every 0.1 s for its first 10 s instead of 5 times in its first 0.5 s: the nodes that
  `mission` or a test starts come up a second or more after the starting process's own
  participant, and with Fast DDS's own timing joined it only about 3 s after it appeared (its
  periodic announcement period; docs/lockstep.md, "Start-up and end"). Nothing else is changed:
  ROS_AUTOMATIC_DISCOVERY_RANGE still decides where the announcements go (LOCALHOST: to
  127.0.0.1 only).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="rocker_bogie_quick_discovery" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <initialAnnouncements>
            <count>100</count>
            <period><sec>0</sec><nanosec>100000000</nanosec></period>
          </initialAnnouncements>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
