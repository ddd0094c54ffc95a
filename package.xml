<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sngnn_ros</name>
  <version>0.1.0</version>
  <description>
    Social compliance of robot poses from a graph attention network (SNGNN):
    a ROS 2 node that publishes a social costmap and serves per-pose scores,
    with a ROS-free core, training and CLI.
  </description>
  <maintainer email="sngnn-ros@example.com">sngnn_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>  <!-- ParameterDescriptor, SetParametersResult -->
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>  <!-- rclpy.lifecycle: the managed-node services -->
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>sngnn_interfaces</exec_depend>
  <!-- inputs in any frame (imported only when present; without it: one frame) -->
  <exec_depend>tf2_ros</exec_depend>
  <!-- optional tracker messages, imported only when configured (people_type /
       objects_type): hri_msgs and vision_msgs are released for Jazzy
       (apt install ros-jazzy-hri-msgs ros-jazzy-vision-msgs); people_msgs is not
       released for Jazzy (build it from source). Not declared, so that rosdep
       does not fail on a missing people_msgs key. -->
  <!-- the files in launch/ -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- PyTorch from pip (CPU wheel, torch==2.13.0 in tools/requirements.txt): the
       distributions' python3-torch packages are missing or too old for ROS 2 Jazzy
       platforms, so the pip rosdep key is the one that resolves everywhere. -->
  <exec_depend>python3-pytorch-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
