# One sensor frame: every robot and obstacle robot seen at header.stamp.
std_msgs/Header header
RobotDetection[] robots
ObstacleDetection[] obstacles
