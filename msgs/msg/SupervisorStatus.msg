# The vehicle supervisor's state (px4_bridge, mavlink_bridge): sent on every transition and
# once a second, latched.
std_msgs/Header header
# preflight, guided, arming, taking_off, offboarding, game, hold, landing, disarming, done
string state
# Why it was entered: sequence, game_over, commanded, estimate_stale, setpoint_stale,
# offboard_lost, geofence, ceiling, battery_low, step_timeout, disarmed
string reason
string previous_state
builtin_interfaces/Time state_since
# The flight stack as last heard (link false: not heard within the vehicle timeout).
bool link
bool armed
# offboard, hold, takeoff, land, other
string vehicle_mode
bool landed
