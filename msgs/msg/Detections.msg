# One sensor frame at header.stamp: the identified robots and obstacle robots (sensor: oracle),
# or a camera frame's anonymous detections.
std_msgs/Header header
RobotDetection[] robots
ObstacleDetection[] obstacles
# Camera sensing (sensor: camera): anonymous detections (no id), and the floor each camera
# saw in this frame; robots and obstacles are then empty.
CameraDetection[] anonymous
CameraFootprint[] footprints
