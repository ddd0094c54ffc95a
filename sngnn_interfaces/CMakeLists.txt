cmake_minimum_required(VERSION 3.8)
project(sngnn_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "srv/GetCompliance.srv"
  DEPENDENCIES geometry_msgs
)

# The request's bound, checked when a request is deserialised too (Jazzy's C type
# support checks it only when serialising): cmake/bound_on_deserialize.cmake.
file(STRINGS "srv/GetCompliance.srv" _bound_line REGEX "^geometry_msgs/PoseStamped\\[<=[0-9]+\\] poses")
string(REGEX REPLACE ".*\\[<=([0-9]+)\\].*" "\\1" _bound "${_bound_line}")
if(NOT _bound MATCHES "^[0-9]+$")
  message(FATAL_ERROR "GetCompliance.srv: no bounded 'poses' field found")
endif()
if(TARGET ${PROJECT_NAME}__rosidl_typesupport_fastrtps_c)
  set(_deser "${CMAKE_CURRENT_BINARY_DIR}/rosidl_typesupport_fastrtps_c/${PROJECT_NAME}/srv/detail/get_compliance__type_support_c.cpp")
  add_custom_command(OUTPUT "${_deser}" APPEND
    COMMAND "${CMAKE_COMMAND}" "-DFILE=${_deser}" "-DBOUND=${_bound}"
            -P "${CMAKE_CURRENT_SOURCE_DIR}/cmake/bound_on_deserialize.cmake")
endif()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
