# The full node set through MAVLink: the plant plays an ArduPilot Copter (GUIDED-mode
# MAVLink over UDP on 127.0.0.1:14550) and mavlink_bridge is the node set's side; the
# estimator, decider and planner are the same nodes as in sim.yaml. Lockstep by default.
#   target/release/shepherd launch launch_configs/sim_mavlink.yaml [--arg seed:=7] [--arg lockstep:=false]
# On a real vehicle: drop the plant, point mavlink_url at the autopilot's telemetry port,
# set arena_pose in params/mavlink.yaml, and set ArduPilot's DISARM_DELAY to 0 (head blocks
# touch down armed).
launch:
  - arg: {name: lockstep, default: "true"}
  - arg: {name: preset, default: paper}
  - arg: {name: rules_file, default: ""}
  # The plant's flight-stack parameters (a copy with fault injection, for instance).
  - arg: {name: plant_params, default: $(dirname)/params/mavlink.yaml}
  - include:
      file: $(dirname)/sim.yaml
      arg:
        - {name: preset, value: $(var preset)}
        - {name: rules_file, value: $(var rules_file)}
        - {name: interface, value: mavlink}
        - {name: plant_params, value: $(var plant_params)}
        - {name: lockstep, value: $(var lockstep)}
  - node:
      exec: mavlink_bridge
      name: mavlink_bridge
      output: screen
      param:
        - {from: $(dirname)/params/common.yaml}
        - {from: $(dirname)/params/mavlink.yaml}
        - {name: preset, value: $(var preset)}
        - {name: rules_file, value: $(var rules_file)}
        - {name: lockstep, value: $(var lockstep)}
