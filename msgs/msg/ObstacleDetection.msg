# One observation of an obstacle robot, in the arena frame.
uint8 id
float64 x  # [m] arena frame
float64 y  # [m] arena frame
