# vision_msgs/BoundingBox3D (vision_msgs 4.x, ROS 2 Jazzy); see ../NOTICE.md.
geometry_msgs/Pose center
geometry_msgs/Vector3 size
