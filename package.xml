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
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>sngnn_interfaces</exec_depend>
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
