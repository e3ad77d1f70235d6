# Pose in header.frame_id (the world frame); twist in child_frame_id (the body frame).
std_msgs/Header header
string child_frame_id
geometry_msgs/PoseWithCovariance pose
geometry_msgs/TwistWithCovariance twist
