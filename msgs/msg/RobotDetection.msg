# One observation of a ground robot, in the arena frame (map: ENU, metres, radians).
uint8 id
float64 x
float64 y
# Yaw, counter-clockwise from +x.
float64 heading
