# Attitude R_WB of the body frame B (x forward, y left, z up) in the world frame W
# (x east, y north, z up) as ZYX Euler angles: R_WB = Rz(yaw) * Ry(pitch) * Rx(roll).
# Angles in radians; NaN marks an angle that is not measured (e.g. a potentiometer rig
# without yaw, or the thermopile's direct tilt).
std_msgs/Header header
float64 roll
float64 pitch
float64 yaw
# What measured or computed the angles (e.g. "potentiometer", "px4 vehicle_attitude", "ekf").
string source
