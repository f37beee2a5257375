# imucal_msgs: the ROS 2 message of imucal's calibrations. Built by colcon in a ROS 2 workspace
# (copy or link this folder into its src/), not by imucal's own build: docs/ros2.md.
cmake_minimum_required(VERSION 3.8)
project(imucal_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Calibration.msg"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
