"""Start the sngnn_estimator node (and, optionally, the demo scene player).

    ros2 launch sngnn_ros estimator.launch.py
    ros2 launch sngnn_ros estimator.launch.py params_file:=/path/my.yaml play_scene:=true

Needs a ROS 2 install with launch_ros (not available from the PyPI wheels).
The parameters file is in ROS params format with the node name as its key
(`sngnn_estimator: ros__parameters: ...`, see config/estimator.yaml).
"""
# ruff: noqa: I001  (the repo's launch/ folder makes isort take `launch` for first-party)

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare


def generate_launch_description() -> LaunchDescription:
    params_file = LaunchConfiguration("params_file")
    use_sim_time = LaunchConfiguration("use_sim_time")
    return LaunchDescription([
        DeclareLaunchArgument(
            "params_file",
            default_value=PathJoinSubstitution(
                [FindPackageShare("sngnn_ros"), "config", "estimator.yaml"]),
            description="ROS parameters file for sngnn_estimator",
        ),
        DeclareLaunchArgument("use_sim_time", default_value="false",
                              description="use the /clock topic (simulation)"),
        DeclareLaunchArgument("play_scene", default_value="false",
                              description="also start scene_player with the bundled scene"),
        Node(
            package="sngnn_ros",
            executable="estimator",
            name="sngnn_estimator",
            output="screen",
            emulate_tty=True,
            parameters=[params_file,
                        {"use_sim_time": ParameterValue(use_sim_time, value_type=bool)}],
        ),
        Node(
            package="sngnn_ros",
            executable="scene_player",
            name="scene_player",
            output="screen",
            condition=IfCondition(LaunchConfiguration("play_scene")),
            parameters=[{"use_sim_time": ParameterValue(use_sim_time, value_type=bool)}],
        ),
    ])
