# hri_msgs/Group (ROS4HRI, REP 155): one group of interacting persons, on
# /humans/interactions/groups. Fields as in ros4hri/hri_msgs (see ../NOTICE.md).
std_msgs/Header header
string group_id
string[] members
