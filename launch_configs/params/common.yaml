# Parameters shared by the simulated node set (ROS 2 parameter-file format). Under /** each
# node takes the names it has and skips the others.
/**:
  ros__parameters:
    control_rate_hz: 50.0
    sensor_rate_hz: 10.0
    sensor:
      rate_hz: 10.0
    planner:
      control_rate_hz: 50.0
