<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rocker_bogie_sim</name>
  <version>0.1.0</version>
  <description>
    Faster-than-real-time quasi-static simulation of a six-wheeled rocker-bogie rover
    (the model of Chottiner, 1992, on JPL's Rocky III): terrain, placement, quasi-Ackerman
    steering and contact forces, with ROS 2 nodes and bag tools built on top.
  </description>
  <maintainer email="rocker-bogie-sim@example.invalid">rocker_bogie_sim developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <!-- optional at run time: without them /tf, /tf_static and physics are not published -->
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>rocker_bogie_sim_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-pil</exec_depend>

  <exec_depend>domain_coordinator</exec_depend>  <!-- the ros_domain fixture of rocker_bogie_sim.testing -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
