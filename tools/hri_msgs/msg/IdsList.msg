# hri_msgs/IdsList (ROS4HRI, REP 155): the ids currently tracked, e.g. on
# /humans/persons/tracked. Fields as in ros4hri/hri_msgs (see ../NOTICE.md).
std_msgs/Header header
string[] ids
