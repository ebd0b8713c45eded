//! `decider`: the decider stepper as a node (its topics: the port table of
//! `DeciderStepper`, docs/nodes.md). Its policy's asset file (`lut_file`, `delay_file` or
//! `dqn_file`) must be given.

fn main() {
    pipeline::host::run::<pipeline::decider::DeciderStepper>();
}
