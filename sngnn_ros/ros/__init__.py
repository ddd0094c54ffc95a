"""The ROS shell of the estimator: everything that talks to a live ROS graph (rclpy, tf2)."""
