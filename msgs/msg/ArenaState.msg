# Everything the decider and the planner know (also used for the plant's ground truth).
std_msgs/Header header
RobotState[] robots
ObstacleState[] obstacles
geometry_msgs/Point drone_position
geometry_msgs/Vector3 drone_velocity
float64 drone_yaw  # [rad] counter-clockwise from +x
