# The full node set on a simulated game: iarc (firmware) preset, lockstep.
#   target/release/shepherd launch launch_configs/sim_iarc.yaml [--arg seed:=7] [--arg policy:=paper-lut]
# sim.yaml with the iarc preset; every argument of sim.yaml can be given here.
launch:
  - include:
      file: $(dirname)/sim.yaml
      arg:
        - {name: preset, value: iarc}
