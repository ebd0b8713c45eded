# A vehicle setpoint in the arena frame (ENU), in the spirit of PX4's TrajectorySetpoint:
# NaN means "not controlled". Position and velocity together mean track the position with
# the velocity as feed-forward.
std_msgs/Header header
float64[3] position  # [m] x, y, z in the arena frame (z up)
float64[3] velocity  # [m/s] feed-forward velocity
float64 yaw  # [rad] counter-clockwise from +x
