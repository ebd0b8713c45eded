//! Setting the node parameters of an in-process game one at a time: `sim --tune
//! estimator.apply_actions=false` changes what the estimator node's `estimator.*`
//! parameters would, so that an ablation changes one thing and names it. The keys are the
//! nodes' own parameter groups (`sensor`, `estimator`, `planner`) and `wait_s`; the rules
//! have their own `--set`.

use serde_json::Value;

use crate::game::LoopConfig;

/// The groups (and single settings) `--tune` may reach.
const TUNABLE: [&str; 4] = ["sensor", "estimator", "planner", "wait_s"];

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TuneError {
    #[error("--tune '{0}' is not KEY=VALUE (for example estimator.apply_actions=false)")]
    NotKeyValue(String),
    #[error("--tune {key}: no such setting{hint}")]
    UnknownKey { key: String, hint: String },
    #[error("--tune {key}={value}: {why}")]
    BadValue { key: String, value: String, why: String },
}

/// The settings of `group` (dotted), for an error message.
fn members(tree: &Value, group: &str) -> String {
    match game_model::rules_layers::group_members(tree, group) {
        Ok(Some(names)) => format!(" (the settings under '{group}' are: {})", names.join(", ")),
        _ => String::new(),
    }
}

/// `cfg` with each `KEY=VALUE` of `sets` applied in order. A key that names no setting, a
/// group, or a value the setting does not take is an error naming it; the result is checked
/// as the nodes check their parameters.
pub fn tune(cfg: &LoopConfig, sets: &[String]) -> Result<LoopConfig, TuneError> {
    let mut tree = serde_json::to_value(cfg).expect("a loop configuration serialises");
    let given = tree.clone();
    for kv in sets {
        let (key, raw) = kv.split_once('=').ok_or_else(|| TuneError::NotKeyValue(kv.clone()))?;
        let key = key.trim();
        let unknown = |hint: String| TuneError::UnknownKey { key: key.to_string(), hint };
        let top = key.split('.').next().unwrap_or_default();
        if !TUNABLE.contains(&top) {
            return Err(unknown(format!(" (--tune reaches {}; the rules take --set)", TUNABLE.join(", "))));
        }
        let mut cur = &mut tree;
        let mut walked = String::new();
        for part in key.split('.') {
            cur = cur.get_mut(part).ok_or_else(|| unknown(members(&given, &walked)))?;
            walked = if walked.is_empty() { part.to_string() } else { format!("{walked}.{part}") };
        }
        let bad = |why: String| TuneError::BadValue { key: key.to_string(), value: raw.to_string(), why };
        if cur.is_object() {
            return Err(bad(format!("it is a group{}; set its members", members(&given, key))));
        }
        let value: Value = serde_yaml::from_str(raw).map_err(|e| bad(e.to_string()))?;
        *cur = value;
        serde_json::from_value::<LoopConfig>(tree.clone()).map_err(|e| bad(e.to_string()))?;
    }
    let out: LoopConfig = serde_json::from_value(tree).expect("checked after every setting");
    let checked = [
        out.estimator.validate().map_err(|e| e.to_string()),
        out.planner.validate().map_err(|e| e.to_string()),
        if out.wait_s.is_finite() && out.wait_s > 0.0 { Ok(()) } else { Err("wait_s must be a positive number of seconds".into()) },
        if out.sensor.rate_hz.is_finite() && out.sensor.rate_hz > 0.0 && out.sensor.rate_hz <= out.planner.control_rate_hz { Ok(()) } else { Err("sensor.rate_hz must be positive and at most planner.control_rate_hz".into()) },
    ];
    if let Some(Err(why)) = checked.into_iter().find(Result::is_err) {
        return Err(TuneError::BadValue { key: sets.join(" "), value: String::new(), why });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use game_model::Rules;

    #[test]
    fn one_setting_changes_and_nothing_else() {
        let cfg = LoopConfig::new(Rules::iarc());
        let t = tune(&cfg, &["estimator.apply_actions=false".into(), "planner.cruise_speed=2.5".into()]).unwrap();
        assert!(!t.estimator.apply_actions);
        assert_eq!(t.planner.cruise_speed, 2.5);
        let mut back = t.clone();
        back.estimator.apply_actions = true;
        back.planner.cruise_speed = cfg.planner.cruise_speed;
        assert_eq!(back, cfg);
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
