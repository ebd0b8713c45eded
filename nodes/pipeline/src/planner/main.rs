//! `trajectory_planner`: the planner stepper as a node (its topics: the port table of
//! `PlannerStepper`, docs/nodes.md).

fn main() {
    pipeline::host::run::<pipeline::planner::PlannerStepper>();
}
