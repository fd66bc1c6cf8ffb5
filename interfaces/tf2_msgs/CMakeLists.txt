# tf2_msgs/msg/TFMessage only, for the PyPI-wheel venv that has no tf2_msgs (interfaces/build.py).
# The definition is upstream's (ros2/geometry2, tf2_msgs/msg/TFMessage.msg) byte for byte, so the
# type, its RIHS01 hash and its wire format are the standard ones. A full ROS 2 install has the
# real package: COLCON_IGNORE keeps colcon from building this one there.
cmake_minimum_required(VERSION 3.5)
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES builtin_interfaces geometry_msgs
)

ament_package()
