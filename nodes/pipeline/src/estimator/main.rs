//! `arena_estimator`: the estimator stepper as a node (its topics: the port table of
//! `EstimatorStepper`, docs/nodes.md). The `estimator.*` parameters can be set while it runs.

fn main() {
    pipeline::host::run::<pipeline::estimator::EstimatorStepper>();
}
