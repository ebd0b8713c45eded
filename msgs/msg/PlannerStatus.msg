# The three-phase planner's report, every control step (paper Table II).
uint8 PHASE_IDLE=0
uint8 PHASE_CRUISE=1
uint8 PHASE_TRACK=2
uint8 PHASE_APPROACH=3
uint8 OUTCOME_IN_PROGRESS=0
uint8 OUTCOME_ACCOMPLISHED=1
uint8 OUTCOME_TARGET_GONE=2
uint8 OUTCOME_TIMEOUT=3
uint8 OUTCOME_OBSTACLE_TOO_CLOSE=4
uint8 OUTCOME_SUPERSEDED=5
std_msgs/Header header
uint8 phase
bool has_target
uint8 target
uint8 action
builtin_interfaces/Time decision_stamp
builtin_interfaces/Time due_stamp
float64 cruise_duration  # [s] of the current or last action
float64 track_duration  # [s]
float64 approach_duration  # [s]
# Of the track time, how long the drone held near the target for the due time (eq. 25).
float64 hold_duration  # [s]
uint8 outcome
