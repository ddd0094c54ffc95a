# vision_msgs/ObjectHypothesis (vision_msgs 4.x, ROS 2 Jazzy); see ../NOTICE.md.
string class_id
float64 score
