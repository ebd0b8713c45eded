# The full node set on a simulated game flown by the rigid-body quadrotor (PX4's X500
# airframe with an on-board cascaded controller: the plant's `quadrotor` parameter group)
# instead of the point vehicle. The decider's action-delay predictor is fitted on this
# vehicle (made once and cached), as `shepherd sim --vehicle quadrotor` does.
#   target/release/shepherd launch launch_configs/sim_quadrotor.yaml [--arg seed:=7] [--arg policy:=paper-lut]
# Through a bridge: sim_px4.yaml or sim_mavlink.yaml with --arg vehicle_model:=quadrotor.
launch:
  - arg: {name: vehicle_model, default: quadrotor}
  - include:
      file: $(dirname)/sim.yaml
      arg:
        - {name: vehicle_model, value: $(var vehicle_model)}
