"""sngnn_ros: social compliance of robot poses from a graph attention network (SNGNN).

The core (`core`: scene model, graph transforms, GAT, costmap engine; `estimator`:
the node's work without ROS; `offline`: training, evaluation, benchmarks) is
ROS-free; `sngnn_ros.ros.node` is the rclpy shell and `sngnn_ros.msg_adapters`
converts messages.
"""

__version__ = "0.1.0"
