# One anonymous detection of a camera frame: a robot's top on the floor, with no id (the
# targets look alike; the obstacle robots are told apart by their poles).
uint8 KIND_TARGET=0
uint8 KIND_OBSTACLE=1
uint8 kind
float64 x  # [m] arena frame
float64 y  # [m] arena frame
float64 sigma  # [m] standard deviation of the position noise
uint8 camera  # index of the camera that saw it
