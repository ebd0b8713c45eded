# The plant's score of the game so far (paper Sec. VII: n_sum, d_sum).
std_msgs/Header header
uint8 herded
uint8 lost
uint8 stalled
uint32 collisions
float64 driven_distance  # [m] d_sum = sum of y_i(0) - y_i(t)
bool finished
