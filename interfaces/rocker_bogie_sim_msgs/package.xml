<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rocker_bogie_sim_msgs</name>
  <version>0.1.0</version>
  <description>
    Messages of rocker_bogie_sim: PhysicsStep (the simulator's full state in one model step)
    and WheelState (one wheel of it). Definitions in rocker_bogie_sim's msg_defs/.
  </description>
  <maintainer email="rocker-bogie-sim@example.invalid">rocker_bogie_sim developers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <depend>builtin_interfaces</depend>
  <depend>geometry_msgs</depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
