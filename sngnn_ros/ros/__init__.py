"""The ROS shell of sngnn_ros: nodes, their runtime, and the tools that talk to a ROS graph.

Everything here imports rclpy; the ROS-free parts are `core`, `estimator` and `offline`.
"""
