# people_msgs/People and Person with the fields of wg-perception/people (ros2 branch),
# for `sngnn navigate --ros` and `sngnn soak --walking` in a venv without a ROS workspace:
# built by tools/build_people_msgs into build/people_msgs_install (never into .venv).
# COLCON_IGNORE keeps colcon from building it next to a real people_msgs.
cmake_minimum_required(VERSION 3.8)
project(people_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Person.msg"
  "msg/People.msg"
  DEPENDENCIES geometry_msgs std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
