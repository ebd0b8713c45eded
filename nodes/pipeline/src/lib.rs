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

pub use node_kit::{convert, host, lockstep, log_bad_input, nodes, rules, stepper, topics, BadInput, StepBuffer, StepClock};

/// What the flight-stack tests share.
#[cfg(test)]
pub(crate) mod test_support {
    use shepherd_msgs::nav_msgs::msg::Odometry;

    /// Two odometries of one body agree: the same attitude (up to the quaternion's sign and
    /// f32 rounding), body rates and body-frame velocity.
    pub fn assert_same_body_odometry(got: &Odometry, want: &Odometry) {
        let (a, b) = (&got.pose.pose.orientation, &want.pose.pose.orientation);
        let dot = (a.x * b.x + a.y * b.y + a.z * b.z + a.w * b.w).abs();
        assert!(dot > 1.0 - 1e-6, "attitude: {a:?} against {b:?}");
        let (ra, rb) = (&got.twist.twist.angular, &want.twist.twist.angular);
        assert!((ra.x - rb.x).abs() < 1e-6 && (ra.y - rb.y).abs() < 1e-6 && (ra.z - rb.z).abs() < 1e-6, "rates: {ra:?} against {rb:?}");
        let (va, vb) = (&got.twist.twist.linear, &want.twist.twist.linear);
        assert!((va.x - vb.x).abs() < 1e-5 && (va.y - vb.y).abs() < 1e-5 && (va.z - vb.z).abs() < 1e-5, "body velocity: {va:?} against {vb:?}");
    }
}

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

    /// One rate per clock: across the set's nodes a rate parameter is one of the two clocks'
    /// top-level names, never a copy in a group (`planner.control_rate_hz` once was one), and
    /// a node that counts sensor frames takes `sensor_rate_hz`.
    #[test]
    fn each_clock_has_one_rate_parameter_under_one_name() {
        use node_runtime::params::flatten;
        let names = |v: Vec<(String, serde_json::Value)>| v.into_iter().map(|(k, _)| k).filter(|k| k.ends_with("control_rate_hz") || k.ends_with("sensor_rate_hz") || k.ends_with(".rate_hz") || k == "rate_hz").collect::<Vec<_>>();
        let sets = [
            ("sim_plant", names(flatten(&crate::plant::PlantNodeParams::default())), true),
            ("sim_sensor", names(flatten(&crate::sensor::SensorNodeParams::default())), true),
            ("arena_estimator", names(flatten(&crate::estimator::EstimatorNodeParams::default())), true),
            ("decider", names(flatten(&crate::decider::DeciderNodeParams::default())), false),
            ("trajectory_planner", names(flatten(&crate::planner::PlannerNodeParams::default())), false),
        ];
        for (node, rates, counts_frames) in sets {
            let want: &[&str] = if counts_frames { &["control_rate_hz", "sensor_rate_hz"] } else { &["control_rate_hz"] };
            assert_eq!(rates, want, "{node}");
        }
        // A rate of one node given to another is the same value: a parameter file's /** sets both.
        let args = node_runtime::RosArgs::parse(["--ros-args", "-p", "control_rate_hz:=25", "-p", "sensor_rate_hz:=5"].map(String::from), "x").unwrap();
        let sensor: crate::sensor::SensorNodeParams = node_runtime::params::resolve("s", "/s", &args).unwrap();
        let est: crate::estimator::EstimatorNodeParams = node_runtime::params::resolve("e", "/e", &args).unwrap();
        assert_eq!((sensor.sensing.period_steps(&sensor.control), est.sensing.period_steps(&est.control)), (5, 5));
        // A sensor faster than the control clock is refused, naming the parameter.
        let fast = node_runtime::RosArgs::parse(["--ros-args", "-p", "sensor_rate_hz:=60"].map(String::from), "x").unwrap();
        let e = node_runtime::params::resolve::<crate::sensor::SensorNodeParams>("s", "/s", &fast).unwrap_err().to_string();
        assert!(e.contains("sensor_rate_hz = 60"), "{e}");
    }
}
