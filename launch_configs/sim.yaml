# The full node set on a simulated game: paper preset, lockstep (as fast as it goes).
#   target/release/shepherd launch launch_configs/sim.yaml [--arg seed:=7] [--arg policy:=paper-lut]
# Every node prints to the screen (`output: screen`; launch's default, log, would keep
# stdout in ~/.ros/log only); the plant's exit ends the launch (`on_exit: shutdown`).
launch:
  - arg: {name: preset, default: paper}
  # A rules file (YAML or JSON, `shepherd rules show` prints one) over the preset, for every node.
  - arg: {name: rules_file, default: ""}
  - arg: {name: seed, default: "1"}
  - arg: {name: policy, default: rollout}
  # Weights from `shepherd dqn train`, for --arg policy:=dqn.
  - arg: {name: dqn_file, default: ""}
  # An action-delay predictor (`shepherd delay fit`); empty: the one fitted on the in-process
  # plant for the preset (made once and cached).
  - arg: {name: delay_file, default: ""}
  - arg: {name: lockstep, default: "true"}
  # What the plant speaks: direct (/planner/setpoint in, /drone/odom out), px4 or mavlink
  # (a flight stack's side, for a bridge: sim_px4.yaml, sim_mavlink.yaml).
  - arg: {name: interface, default: direct}
  # A parameter file for the plant's flight-stack side (arena pose, the stack's parameters).
  - arg: {name: plant_params, default: $(dirname)/params/common.yaml}
  - arg: {name: real_time_factor, default: "1.0"}
  # The drone's vehicle model: point (the fast default) or quadrotor (sim_quadrotor.yaml).
  - arg: {name: vehicle_model, default: point}
  # The planner's cruise: field (a velocity field with a safety layer) or mppi (path-integral control).
  - arg: {name: cruise, default: field}
  # The sensing: oracle (every robot, with its id) or camera (the drone's cameras, anonymous
  # detections the estimator tracks; sim_camera.yaml).
  - arg: {name: sensor_model, default: oracle}
  # Simulations stay on this host (LOCALHOST, SUBNET or OFF).
  - arg: {name: discovery_range, default: LOCALHOST}
  - set_env: {name: ROS_AUTOMATIC_DISCOVERY_RANGE, value: $(var discovery_range)}
  # Which side of the set this launch starts: the simulated world (plant and sensor, the
  # "ground") and the onboard nodes (estimator, decider, planner, the "vehicle"), for a
  # set split across two hosts (tests/link.rs: a lossy link between them).
  - arg: {name: run_ground, default: "true"}
  - arg: {name: run_vehicle, default: "true"}
  - node:
      exec: sim_sensor
      name: sim_sensor
      if: $(var run_ground)
      output: screen
      param:
        - {from: $(dirname)/params/common.yaml}
        - {name: preset, value: $(var preset)}
        - {name: rules_file, value: $(var rules_file)}
        - {name: seed, value: $(var seed)}
        - {name: lockstep, value: $(var lockstep)}
        - {name: sensor_model, value: $(var sensor_model)}
  - node:
      exec: arena_estimator
      name: arena_estimator
      if: $(var run_vehicle)
      output: screen
      param:
        - {from: $(dirname)/params/common.yaml}
        - {name: preset, value: $(var preset)}
        - {name: rules_file, value: $(var rules_file)}
        - {name: lockstep, value: $(var lockstep)}
        - {name: sensor_model, value: $(var sensor_model)}
  - node:
      exec: decider
      name: decider
      if: $(var run_vehicle)
      output: screen
      param:
        - {from: $(dirname)/params/common.yaml}
        - {name: preset, value: $(var preset)}
        - {name: rules_file, value: $(var rules_file)}
        - {name: policy, value: $(var policy)}
        - {name: dqn_file, value: $(var dqn_file)}
        - {name: delay_file, value: $(var delay_file)}
        - {name: seed, value: $(var seed)}
        - {name: lockstep, value: $(var lockstep)}
        - {name: sensor_model, value: $(var sensor_model)}
  - node:
      exec: trajectory_planner
      name: trajectory_planner
      if: $(var run_vehicle)
      output: screen
      param:
        - {from: $(dirname)/params/common.yaml}
        - {name: preset, value: $(var preset)}
        - {name: rules_file, value: $(var rules_file)}
        - {name: lockstep, value: $(var lockstep)}
        - {name: planner.cruise, value: $(var cruise)}
  - node:
      exec: sim_plant
      name: sim_plant
      if: $(var run_ground)
      output: screen
      # The plant ends by itself at game over: that ends the launch (under ros2 launch too).
      on_exit: shutdown
      param:
        - {from: $(dirname)/params/common.yaml}
        - {from: $(var plant_params)}
        - {name: use_sim_time, value: false}
        - {name: preset, value: $(var preset)}
        - {name: rules_file, value: $(var rules_file)}
        - {name: seed, value: $(var seed)}
        - {name: lockstep, value: $(var lockstep)}
        - {name: real_time_factor, value: $(var real_time_factor)}
        - {name: interface, value: $(var interface)}
        - {name: vehicle_model, value: $(var vehicle_model)}
