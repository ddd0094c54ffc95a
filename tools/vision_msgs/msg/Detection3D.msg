# vision_msgs/Detection3D (vision_msgs 4.x, ROS 2 Jazzy); see ../NOTICE.md.
std_msgs/Header header
ObjectHypothesisWithPose[] results
BoundingBox3D bbox
string id
