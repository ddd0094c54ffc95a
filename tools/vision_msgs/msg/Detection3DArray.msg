# vision_msgs/Detection3DArray (vision_msgs 4.x, ROS 2 Jazzy); see ../NOTICE.md.
std_msgs/Header header
Detection3D[] detections
