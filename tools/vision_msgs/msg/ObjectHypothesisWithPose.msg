# vision_msgs/ObjectHypothesisWithPose (vision_msgs 4.x, ROS 2 Jazzy); see ../NOTICE.md.
ObjectHypothesis hypothesis
geometry_msgs/PoseWithCovariance pose
