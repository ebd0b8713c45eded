# The full node set at real time (1x), free-running: what a flight would see.
#   target/release/shepherd launch launch_configs/sim_realtime.yaml [--arg seed:=7] [--arg policy:=paper-lut]
# sim.yaml, free-running; every argument of sim.yaml can be given here.
launch:
  - include:
      file: $(dirname)/sim.yaml
      arg:
        - {name: lockstep, value: "false"}
