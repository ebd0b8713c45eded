# The decider's choice (paper eqs. 18, 22): act on target with action, due at
# header.stamp + predicted_delay (eq. 25). has_target false means wait, or with
# ACTION_SEARCH fly over search_point for the camera to find robots (issue 20).
uint8 ACTION_NONE=0
uint8 ACTION_HEAD=1
uint8 ACTION_TOP=2
uint8 ACTION_SEARCH=3
std_msgs/Header header
bool has_target
uint8 target
uint8 action
float64 predicted_delay  # [s] t_a-hat, from header.stamp to the action
float64 expected_reward  # [m] LUT value or rollout estimate (a change of mean y)
string policy
geometry_msgs/Point search_point  # [m] map: where a search flies, z its altitude (ACTION_SEARCH only)
