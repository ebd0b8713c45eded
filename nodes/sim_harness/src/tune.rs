//! Setting the node parameters of an in-process game one at a time: `sim --tune
//! estimator.apply_actions=false` sets the parameter as a parameter file's `/**` would, on
//! every node of the set that has it (`control_rate_hz` on all five, `estimator.*` on the
//! estimator), so that an ablation changes one thing and names it. The keys are the nodes'
//! own parameter names, those an in-process game reads: the two clocks' rates, the groups
//! `sensor`, `estimator`, `planner`, `rollout`, `quadrotor`, `camera` and `search`, `wait_s`,
//! the plant's `vehicle_model` and `sensor_model` (on the sensor, the estimator and the
//! decider); the rules have their own
//! `--set`, the policy and its assets `--policy` and its options.

use node_runtime::RuntimeError;
use serde_json::Value;

use crate::game::{LoopConfig, SetParams};

/// The parameters (or groups) `--tune` may reach.
const TUNABLE: [&str; 12] = ["control_rate_hz", "sensor_rate_hz", "sensor", "estimator", "planner", "rollout", "wait_s", "vehicle_model", "quadrotor", "sensor_model", "camera", "search"];

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TuneError {
    #[error("--tune '{0}' is not KEY=VALUE (for example estimator.apply_actions=false)")]
    NotKeyValue(String),
    #[error("--tune {key}: no such setting{hint}")]
    UnknownKey { key: String, hint: String },
    #[error("--tune {key}={value}: {why}")]
    BadValue { key: String, value: String, why: String },
}

/// The settings of `group` (dotted) in the first tree that has it, for an error message.
fn members(trees: &[(&'static str, Value)], group: &str) -> String {
    for (_, tree) in trees {
        if let Ok(Some(names)) = game_model::rules_layers::group_members(tree, group) {
            return format!(" (the settings under '{group}' are: {})", names.join(", "));
        }
    }
    String::new()
}

/// `cfg` with each `KEY=VALUE` of `sets` applied in order. A key that names no setting, a
/// group, or a value the setting does not take is an error naming it; the result is checked
/// as the nodes check their parameters (and the set as a whole: `SetParams::check`).
pub fn tune(cfg: &LoopConfig, sets: &[String]) -> Result<LoopConfig, TuneError> {
    let mut trees = cfg.nodes.trees();
    for kv in sets {
        let (key, raw) = kv.split_once('=').ok_or_else(|| TuneError::NotKeyValue(kv.clone()))?;
        let key = key.trim();
        let unknown = |hint: String| TuneError::UnknownKey { key: key.to_string(), hint };
        let bad = |why: String| TuneError::BadValue { key: key.to_string(), value: raw.to_string(), why };
        let top = key.split('.').next().unwrap_or_default();
        if !TUNABLE.contains(&top) {
            return Err(unknown(format!(" (--tune reaches {}; the rules take --set)", TUNABLE.join(", "))));
        }
        let value: Value = serde_yaml::from_str(raw).map_err(|e| bad(e.to_string()))?;
        let mut took = false;
        let mut refused: Option<String> = None;
        for (node, tree) in trees.iter_mut() {
            match node_runtime::params::set(tree, node, key, value.clone()) {
                Ok(()) => took = true,
                Err(RuntimeError::UnknownParameter { .. }) => {}
                Err(RuntimeError::BadParameter { why, .. }) => {
                    refused = Some(why);
                    break;
                }
                Err(e) => {
                    refused = Some(e.to_string());
                    break;
                }
            }
        }
        match refused {
            Some(why) if why.contains("group of parameters") => return Err(bad(format!("it is a group{}; set its members", members(&trees, key)))),
            Some(why) => return Err(bad(why)),
            None => {}
        }
        if !took {
            let parent = key.rsplit_once('.').map_or("", |(p, _)| p);
            return Err(unknown(members(&trees, parent)));
        }
        SetParams::from_trees(&trees).map_err(bad)?;
    }
    let nodes = SetParams::from_trees(&trees).expect("checked after every setting");
    nodes.check().map_err(|why| TuneError::BadValue { key: sets.join(" "), value: String::new(), why })?;
    Ok(LoopConfig { nodes, ..cfg.clone() })
}

#[cfg(test)]
mod tests {
    use super::*;
    use game_model::Rules;

    #[test]
    fn one_setting_changes_and_nothing_else() {
        let cfg = LoopConfig::new(Rules::iarc());
        let t = tune(&cfg, &["estimator.apply_actions=false".into(), "planner.cruise_speed=2.5".into()]).unwrap();
        assert!(!t.nodes.arena_estimator.estimator.apply_actions);
        assert_eq!(t.planner_params().cruise_speed, 2.5);
        let mut back = t.clone();
        back.nodes.arena_estimator.estimator.apply_actions = true;
        back.nodes.trajectory_planner.planner.cruise_speed = cfg.planner_params().cruise_speed;
        assert_eq!(back, cfg);
    }

    /// The in-process set is the registry's in-process nodes, each under its name.
    #[test]
    fn the_in_process_set_is_the_registrys() {
        let names: Vec<&str> = LoopConfig::new(Rules::iarc()).nodes.trees().into_iter().map(|(n, _)| n).collect();
        let registry: Vec<&str> = pipeline::nodes::NODES.iter().filter(|n| n.in_process).map(|n| n.exec).collect();
        assert_eq!(names, registry);
    }

    /// A clock's rate is set on every node that counts by it, as `/**` in a parameter file
    /// sets it: the set keeps one rate per clock.
    #[test]
    fn a_rate_reaches_every_node_that_has_it() {
        let cfg = LoopConfig::new(Rules::iarc());
        let t = tune(&cfg, &["control_rate_hz=25".into(), "sensor_rate_hz=5".into()]).unwrap();
        let n = &t.nodes;
        assert!([n.sim_plant.control.control_rate_hz, n.sim_sensor.control.control_rate_hz, n.arena_estimator.control.control_rate_hz, n.decider.control.control_rate_hz, n.trajectory_planner.control.control_rate_hz].iter().all(|r| *r == 25.0));
        assert!([n.sim_plant.sensing.sensor_rate_hz, n.sim_sensor.sensing.sensor_rate_hz, n.arena_estimator.sensing.sensor_rate_hz].iter().all(|r| *r == 5.0));
        assert_eq!((t.sensor_period(), t.control().dt()), (5, 0.04));
        // Their check together: a sensor faster than the control clock.
        let e = tune(&cfg, &["sensor_rate_hz=60".into()]).unwrap_err().to_string();
        assert!(e.contains("sensor_rate_hz = 60"), "{e}");
        // The set's own check: rates that differ between nodes.
        let mut split = cfg.clone();
        split.nodes.decider.control.control_rate_hz = 25.0;
        let e = split.nodes.check().unwrap_err();
        assert!(e.contains("decider") && e.contains("25"), "{e}");
    }

    /// The plant's vehicle model and the quadrotor's airframe are tunable; an airframe the
    /// plant would refuse is refused here with its reason.
    #[test]
    fn the_vehicle_model_and_its_airframe_are_tunable() {
        let cfg = LoopConfig::new(Rules::paper());
        let t = tune(&cfg, &["vehicle_model=quadrotor".into(), "quadrotor.mass=2.5".into(), "quadrotor.control.tilt_max_deg=35".into()]).unwrap();
        assert_eq!(t.nodes.sim_plant.vehicle_model, sim_plant::VehicleModelName::Quadrotor);
        assert_eq!((t.nodes.sim_plant.quadrotor.mass, t.nodes.sim_plant.quadrotor.control.tilt_max_deg), (2.5, 35.0));
        let e = tune(&cfg, &["quadrotor.mass=10".into()]).unwrap_err().to_string();
        assert!(e.contains("does not lift"), "{e}");
        let e = tune(&cfg, &["vehicle_model=blimp".into()]).unwrap_err().to_string();
        assert!(e.contains("vehicle_model"), "{e}");
    }

    /// The names the reports print are the ones the parameters take.
    #[test]
    fn vehicle_and_cruise_names_are_their_parameter_spellings() {
        for v in [sim_plant::VehicleModelName::Point, sim_plant::VehicleModelName::Quadrotor] {
            assert_eq!(serde_json::to_value(v).unwrap(), v.as_str());
        }
        for c in [trajectory_planner::CruiseMode::Field, trajectory_planner::CruiseMode::Mppi] {
            assert_eq!(serde_json::to_value(c).unwrap(), c.as_str());
        }
    }

    #[test]
    fn bad_settings_are_named() {
        let cfg = LoopConfig::new(Rules::iarc());
        let e = tune(&cfg, &["estimator.gain=1".into()]).unwrap_err().to_string();
        assert!(e.contains("estimator.gain") && e.contains("position_gain"), "{e}");
        let e = tune(&cfg, &["planner.cruise_speed=fast".into()]).unwrap_err().to_string();
        assert!(e.contains("planner.cruise_speed=fast"), "{e}");
        let e = tune(&cfg, &["robots.speed=1".into()]).unwrap_err().to_string();
        assert!(e.contains("--set"), "{e}");
        let e = tune(&cfg, &["planner.eta=5".into()]).unwrap_err().to_string();
        assert!(e.contains("eta"), "the nodes' own checks apply: {e}");
        assert!(matches!(tune(&cfg, &["estimator".into()]), Err(TuneError::NotKeyValue(_))));
        let e = tune(&cfg, &["planner.pid=1".into()]).unwrap_err().to_string();
        assert!(e.contains("group"), "{e}");
    }
}
