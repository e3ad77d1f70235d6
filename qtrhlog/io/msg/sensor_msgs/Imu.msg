# Inertial measurement. Element 0 of a covariance set to -1 means the quantity is not provided;
# a covariance of all zeros means unknown.
std_msgs/Header header
geometry_msgs/Quaternion orientation
float64[9] orientation_covariance
geometry_msgs/Vector3 angular_velocity
float64[9] angular_velocity_covariance
geometry_msgs/Vector3 linear_acceleration
float64[9] linear_acceleration_covariance
