# The iarc preset as it was before the firmware v2.2 fixes (issue 9): the Create 1 reversal
# time, one global timer schedule, the bumper ignored during any turn, a top touch that
# leaves a noise burst running, 0.1 m robots that may overlap, removal on the line, and
# obstacle robots that stop only for driving ground robots.
#   shepherd sim --rules docs/rules/iarc-before-v2.2.yaml ...
preset: iarc
arena:
  size: 20.0
  duration: 600.0
  removal_margin: 0.0
robots:
  count: 10
  speed: 0.33
  radius: 0.17
  height: 0.1
  top_pad_radius: 0.17
  start_radius: 1.0
  reversal_interval: 20.0
  reversal_at_start: false
  reversal_duration: 2.456
  reversal_direction: -1.0
  top_touch_angle: 0.7853981633974483
  top_touch_turn: clockwise
  noise_interval: 5.0
  noise_duration: 0.85
  noise_max_heading_change: 0.2181661564992912
  timers: global
  top_touch_cancels_noise: false
  separate_overlaps: false
  head_touch_during_turn: ignore
  top_touch_during_turn: interrupt
  exit_rule: remove_as_lost
  bumper_collisions: true
obstacles:
  count: 4
  circle_radius: 5.0
  speed: 0.33
  direction: -1.0
  body_radius: 0.17
  pole_height: 2.0
  stop_for_anything: false
drone:
  start:
  - 10.0
  - 1.0
  max_horizontal_speed: 3.0
  max_vertical_speed: 1.5
  max_acceleration: 4.0
  velocity_time_constant: 0.2
  position_gain: 1.5
  radius: 0.25
  head_block_max_altitude: 0.1
  top_touch_tolerance: 0.03
  max_altitude: 3.0
