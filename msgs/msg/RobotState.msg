# The estimator's belief about one ground robot.
uint8 STATUS_ACTIVE=0
uint8 STATUS_HERDED=1
uint8 STATUS_LOST=2
uint8 STATUS_STALLED=3
uint8 id
float64 x  # [m] arena frame
float64 y  # [m] arena frame; the green edge is y = 0
float64 heading  # [rad] yaw, counter-clockwise from +x, in [0, 2 pi)
# Turning in place, and the signed rotation still to go (rad, counter-clockwise positive).
bool turning
float64 turn_remaining  # [rad]
# Seconds since the robot's last timer reversal started (the LUT's t axis): the global
# phase under one schedule for all robots (paper eq. 1), each robot's own as the estimator
# infers it under the firmware's per-robot clocks.
float64 time_in_period  # [s]
# Standard deviation of time_in_period (0: known exactly, as under the global schedule).
float64 time_in_period_sigma  # [s]
uint8 status
builtin_interfaces/Time last_seen
# The estimate's uncertainty: the position's covariance, row-major 2x2 (xx, xy, yx, yy), and
# the heading's standard deviation. The time since last seen is header.stamp - last_seen.
float64[4] position_covariance  # [m^2]
float64 heading_sigma  # [rad]
