# Parameters shared by the simulated node set (ROS 2 parameter-file format). Under /** each
# node takes the names it has and skips the others.
/**:
  ros__parameters:
    # Nodes follow the plant's /clock (the plant itself sets this false: it is the clock).
    use_sim_time: true
    # The set's two clocks, one rate each: the plant steps at control_rate_hz, the sensor
    # makes a frame every control_rate_hz / sensor_rate_hz steps; every node counts by them.
    control_rate_hz: 50.0
    sensor_rate_hz: 10.0
