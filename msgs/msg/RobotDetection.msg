# One observation of a ground robot, in the arena frame (map: ENU, metres, radians).
uint8 id
float64 x  # [m]
float64 y  # [m]
# Yaw, counter-clockwise from +x.
float64 heading  # [rad]
