# rocker_bogie_sim_msgs: the interfaces of rocker_bogie_sim. The .msg files have one source,
# ../../msg_defs/ (which bags/typestore.py also reads); they are copied into msg/ of the build
# folder, where rosidl wants them. Built by colcon on a full ROS 2 install (see the README) and
# by interfaces/build.py into the venv.
cmake_minimum_required(VERSION 3.5)
project(rocker_bogie_sim_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)

set(MSG_DEFS "${CMAKE_CURRENT_SOURCE_DIR}/../../msg_defs" CACHE PATH "folder holding the .msg files")
set(MESSAGES WheelState PhysicsStep)
set(INTERFACE_FILES "")
foreach(name ${MESSAGES})
  configure_file("${MSG_DEFS}/${name}.msg" "${CMAKE_CURRENT_BINARY_DIR}/msg/${name}.msg" COPYONLY)
  list(APPEND INTERFACE_FILES "${CMAKE_CURRENT_BINARY_DIR}:msg/${name}.msg")
endforeach()

rosidl_generate_interfaces(${PROJECT_NAME}
  ${INTERFACE_FILES}
  DEPENDENCIES builtin_interfaces geometry_msgs
)

ament_package()
