# One observation of an obstacle robot, in the arena frame.
uint8 id
float64 x
float64 y
