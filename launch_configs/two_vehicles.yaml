# Two vehicles in one graph: two full node sets, /uav1/... and /uav2/..., each playing its
# own game (its own seed and its own /uavN/clock), with no crosstalk between them.
#   target/release/shepherd launch launch_configs/two_vehicles.yaml [--arg seed1:=3] [--arg seed2:=4]
launch:
  - arg: {name: seed1, default: "1"}
  - arg: {name: seed2, default: "2"}
  - arg: {name: policy, default: rollout}
  - group:
      - push_ros_namespace: {namespace: uav1}
      # Each game has its own time: the nodes of a vehicle follow its plant's clock.
      - set_remap: {from: /clock, to: /uav1/clock}
      # Each vehicle's frame tree apart (map -> odom -> base_link twice would clash on /tf).
      - set_remap: {from: /tf, to: /uav1/tf}
      - set_remap: {from: /tf_static, to: /uav1/tf_static}
      - include:
          file: $(dirname)/sim.yaml
          arg:
            - {name: seed, value: $(var seed1)}
            - {name: policy, value: $(var policy)}
            - {name: plant_params, value: $(dirname)/params/two_vehicles.yaml}
  - group:
      - push_ros_namespace: {namespace: uav2}
      - set_remap: {from: /clock, to: /uav2/clock}
      # Each vehicle's frame tree apart (map -> odom -> base_link twice would clash on /tf).
      - set_remap: {from: /tf, to: /uav2/tf}
      - set_remap: {from: /tf_static, to: /uav2/tf_static}
      - include:
          file: $(dirname)/sim.yaml
          arg:
            - {name: seed, value: $(var seed2)}
            - {name: policy, value: $(var policy)}
            - {name: plant_params, value: $(dirname)/params/two_vehicles.yaml}
