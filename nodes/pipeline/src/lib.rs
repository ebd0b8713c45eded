//! The node pipeline. For each node of the set (plant, estimator, decider, planner) one
//! folder holds its typed parameter struct, its stepper and its executable:
//!
//! - the **stepper** is the node's core in its lockstep or free-running sequencing, with
//!   messages in and messages out and no transport: the executable feeds it from DDS, the
//!   in-process game (`sim_harness`) feeds it from the other steppers, and `shepherd eval`
//!   feeds it from a bag, so all three run the same code;
//! - the **executable** (`main.rs`) wires the stepper to its topics through
//!   `node_runtime`'s shell, and adds only what needs a wall clock.
//!
//! What they share (the topic table, the core <-> message conversions, the lockstep join,
//! the Stepper seam and its hosts, the rules parameters) is `node_kit`, re-exported here
//! under the same names. The cores themselves (`nodes/cores/*`) know nothing of messages.

pub mod decider;
pub mod estimator;
/// The autopilot's side of MAVLink (the ArduPilot-like plant's).
pub mod mavlink;
pub mod planner;
pub mod plant;
/// PX4's side of uXRCE-DDS (the PX4-like plant's).
pub mod px4;
pub mod sensor;

pub use node_kit::{convert, host, lockstep, log_bad_input, rules, stepper, topics, BadInput, StepBuffer, StepClock};

#[cfg(test)]
mod tests {
    use crate::rules::GameRules;

    #[test]
    fn every_game_node_is_built_with_the_rules_its_parameters_give() {
        let set = vec!["robots.count=3".to_string(), "robots.reversal_duration=2.15".to_string()];
        let plant = crate::plant::PlantStepper::from_params(&crate::plant::PlantNodeParams { game: crate::rules::GameParams { rules_set: set.clone(), ..Default::default() }, ..Default::default() }).unwrap();
        assert_eq!(plant.world().robots.len(), 3);
        assert_eq!(plant.world().rules.robots.reversal_duration, 2.15);
        let est = crate::estimator::EstimatorNodeParams { game: crate::rules::GameParams { rules_set: set.clone(), ..Default::default() }, ..Default::default() };
        let dec = crate::decider::DeciderNodeParams { game: crate::rules::GameParams { rules_set: set.clone(), ..Default::default() }, policy: policies::PolicyName::Idle, ..Default::default() };
        let plan = crate::planner::PlannerNodeParams { game: crate::rules::GameParams { rules_set: set.clone(), ..Default::default() }, ..Default::default() };
        assert_eq!(est.rules().unwrap(), plant.world().rules);
        assert_eq!(dec.rules().unwrap(), plant.world().rules);
        assert_eq!(plan.rules().unwrap(), plant.world().rules);
        // A bad rule fails the node's construction, naming the rule.
        let bad = vec!["robots.count=many".to_string()];
        let e = crate::estimator::EstimatorStepper::from_params(&crate::estimator::EstimatorNodeParams { game: crate::rules::GameParams { rules_set: bad.clone(), ..Default::default() }, ..Default::default() }).err().unwrap().to_string();
        assert!(e.contains("robots.count"), "{e}");
        assert!(crate::planner::PlannerStepper::from_params(&crate::planner::PlannerNodeParams { game: crate::rules::GameParams { rules_set: bad.clone(), ..Default::default() }, ..Default::default() }).is_err());
        assert!(crate::decider::DeciderStepper::from_params(&crate::decider::DeciderNodeParams { game: crate::rules::GameParams { rules_set: bad, ..Default::default() }, policy: policies::PolicyName::Idle, ..Default::default() }).is_err());
    }
}
