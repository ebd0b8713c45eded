//! `sim_sensor`: the detection sensor stepper as a node (its topics: the port table of
//! `SensorStepper`, docs/nodes.md).

fn main() {
    pipeline::host::run::<pipeline::sensor::SensorStepper>();
}
