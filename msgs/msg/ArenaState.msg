# Everything the decider and the planner know (also used for the plant's ground truth).
std_msgs/Header header
RobotState[] robots
ObstacleState[] obstacles
geometry_msgs/Point drone_position
geometry_msgs/Vector3 drone_velocity
float64 drone_yaw  # [rad] counter-clockwise from +x
# The drone's attitude, body FLU to map: the vehicle model's (ground truth), or the yaw of the
# odometry (an estimate). All zeros: not known (older bags).
geometry_msgs/Quaternion drone_orientation
