# The full node set through PX4's interface: the plant plays PX4 (uXRCE-DDS topics, NED,
# offboard rules, land detector, failsafes) and px4_bridge is the node set's side; the
# estimator, decider and planner are the same nodes as in sim.yaml. Lockstep by default.
#   target/release/shepherd launch launch_configs/sim_px4.yaml [--arg seed:=7] [--arg lockstep:=false]
# On a real vehicle: drop the plant, run px4_bridge beside the uXRCE-DDS agent, set
# arena_pose in params/px4.yaml, and set PX4's COM_DISARM_LAND to -1 (head blocks touch down
# armed) and MIS_TAKEOFF_ALT to the cruise altitude.
launch:
  - arg: {name: lockstep, default: "true"}
  - arg: {name: preset, default: paper}
  - arg: {name: rules_file, default: ""}
  # The plant's flight-stack parameters (a copy with fault injection, for instance).
  - arg: {name: plant_params, default: $(dirname)/params/px4.yaml}
  - include:
      file: $(dirname)/sim.yaml
      arg:
        - {name: preset, value: $(var preset)}
        - {name: rules_file, value: $(var rules_file)}
        - {name: interface, value: px4}
        - {name: plant_params, value: $(var plant_params)}
        - {name: lockstep, value: $(var lockstep)}
  - node:
      exec: px4_bridge
      name: px4_bridge
      output: screen
      param:
        - {from: $(dirname)/params/common.yaml}
        - {from: $(dirname)/params/px4.yaml}
        - {name: preset, value: $(var preset)}
        - {name: rules_file, value: $(var rules_file)}
        - {name: lockstep, value: $(var lockstep)}
