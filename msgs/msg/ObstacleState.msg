# The estimator's belief about one obstacle robot.
uint8 id
float64 x  # [m] arena frame
float64 y  # [m] arena frame
float64 vx  # [m/s]
float64 vy  # [m/s]
