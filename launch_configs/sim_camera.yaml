# The full node set on a simulated iarc game sensed by the drone's cameras (the sensor's
# `camera` group: one downward and four outward wide lenses), their detections anonymous:
# the estimator tracks them (its `estimator.tracker` group), the decider weighs each target
# by the chance of finding it and flies searches (its `search` group). Flown by the
# rigid-body quadrotor, whose attitude tilts the cameras' footprints. The same game as
#   shepherd sim --preset iarc --vehicle quadrotor --sensor camera
#   target/release/shepherd launch launch_configs/sim_camera.yaml [--arg seed:=7] [--arg policy:=paper-lut]
# [--arg vehicle_model:=point] [--arg preset:=paper]
launch:
  - arg: {name: preset, default: iarc}
  - arg: {name: vehicle_model, default: quadrotor}
  - include:
      file: $(dirname)/sim.yaml
      arg:
        - {name: preset, value: $(var preset)}
        - {name: vehicle_model, value: $(var vehicle_model)}
        - {name: sensor_model, value: camera}
