//! Rules as data: a preset, then a rules file (YAML or JSON), then single `KEY=VALUE`
//! overrides, each checked against the rule set's own fields. The text of a file comes in
//! from the caller (this crate reads no files).
//!
//! A rules file holds any part of the rule tree, nested as `Rules` is
//! (`robots: {top_touch_turn: clockwise}`) or with dotted keys (`robots.speed: 0.3`). A
//! top-level `preset` key chooses the preset the file starts from. `shepherd rules show`
//! prints a complete file.

use serde_json::Value;

use crate::rules::{PresetName, Rules};

/// Why a rule set could not be put together. `origin` names where the bad part came from
/// (the file's name, or `--set`).
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum RulesError {
    #[error("{origin}: not a rules file (YAML or JSON mapping): {why}")]
    Parse { origin: String, why: String },
    #[error("{origin}: no rule '{key}'{hint}")]
    UnknownKey { origin: String, key: String, hint: String },
    #[error("{origin}: bad value for {key} = {value}: {why}")]
    BadValue { origin: String, key: String, value: String, why: String },
    #[error("--set '{0}' is not KEY=VALUE (for example robots.top_touch_turn=with_reversal)")]
    NotKeyValue(String),
    #[error("{origin}: the rules do not make a playable game: {source}")]
    Invalid { origin: String, source: crate::ModelError },
}

fn show(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// What the dotted `group` of a settings tree is: the names of its members (`Some`), a
/// single setting (`None`), or nothing there at all (`Err`). For error messages that list
/// what could have been meant, here and for other settings trees (the harness's `--tune`).
pub fn group_members(tree: &Value, group: &str) -> Result<Option<Vec<String>>, ()> {
    let mut cur = tree;
    for part in group.split('.').filter(|p| !p.is_empty()) {
        cur = cur.get(part).ok_or(())?;
    }
    Ok(cur.as_object().map(|m| m.keys().cloned().collect()))
}

/// The members of the group that `key`'s parent names, for an error message.
fn hint(tree: &Value, key: &str) -> String {
    let parent = key.rsplit_once('.').map(|(p, _)| p).unwrap_or("");
    match group_members(tree, parent) {
        Ok(Some(names)) => {
            let place = if parent.is_empty() { "the top level".to_string() } else { format!("'{parent}'") };
            format!(" (the rules under {place} are: {})", names.join(", "))
        }
        Ok(None) => format!(" ('{parent}' is a single rule, not a group)"),
        Err(()) => String::new(),
    }
}

/// Sets the leaf `key` (dotted) of `tree` to `value`, checking that the rule exists and
/// that `Rules` takes the new value.
fn set_leaf(tree: &mut Value, origin: &str, key: &str, value: Value) -> Result<(), RulesError> {
    if key == "preset" {
        return Err(RulesError::BadValue {
            origin: origin.into(),
            key: key.into(),
            value: show(&value),
            why: "the preset is chosen by --preset (or the node's preset parameter), or by a rules file's top-level preset key".into(),
        });
    }
    let unknown = || RulesError::UnknownKey { origin: origin.into(), key: key.into(), hint: hint(tree, key) };
    let mut probe = tree.clone();
    let mut cur = &mut probe;
    for part in key.split('.') {
        cur = match cur.get_mut(part) {
            Some(c) => c,
            None => return Err(unknown()),
        };
    }
    let bad = |why: String| RulesError::BadValue { origin: origin.into(), key: key.into(), value: show(&value), why };
    if cur.is_object() {
        return Err(bad("it is a group of rules; set its members".into()));
    }
    if let Value::Number(n) = &value {
        if n.as_f64().is_some_and(|f| !f.is_finite()) {
            return Err(bad("must be finite".into()));
        }
    }
    *cur = value.clone();
    if let Err(e) = serde_json::from_value::<Rules>(probe.clone()) {
        return Err(bad(e.to_string()));
    }
    *tree = probe;
    Ok(())
}

/// Every leaf of a parsed file as (dotted key, value); dotted and nested keys may mix.
fn leaves(prefix: &str, v: &serde_yaml::Value, out: &mut Vec<(String, serde_yaml::Value)>) -> Result<(), String> {
    match v {
        serde_yaml::Value::Mapping(m) => {
            for (k, v) in m {
                let k = match k {
                    serde_yaml::Value::String(s) => s.clone(),
                    other => return Err(format!("key {other:?} is not text")),
                };
                let name = if prefix.is_empty() { k } else { format!("{prefix}.{k}") };
                leaves(&name, v, out)?;
            }
            Ok(())
        }
        serde_yaml::Value::Tagged(t) => leaves(prefix, &t.value, out),
        other => {
            out.push((prefix.to_string(), other.clone()));
            Ok(())
        }
    }
}

fn to_json(origin: &str, key: &str, v: &serde_yaml::Value) -> Result<Value, RulesError> {
    if let serde_yaml::Value::Number(n) = v {
        if n.as_f64().is_some_and(|f| !f.is_finite()) {
            return Err(RulesError::BadValue { origin: origin.into(), key: key.into(), value: format!("{n}"), why: "must be finite".into() });
        }
    }
    serde_json::to_value(v).map_err(|e| RulesError::BadValue { origin: origin.into(), key: key.into(), value: format!("{v:?}"), why: e.to_string() })
}

impl Rules {
    /// The rule set of `preset`, changed by a rules file (`(name, text)`) and then by each
    /// `KEY=VALUE` of `sets` in order. Every key must be a rule and every value of its
    /// type; the result must validate.
    pub fn layered(preset: PresetName, file: Option<(&str, &str)>, sets: &[String]) -> Result<Rules, RulesError> {
        let mut base = preset;
        let mut entries = Vec::new();
        if let Some((name, text)) = file {
            let doc: serde_yaml::Value = serde_yaml::from_str(text).map_err(|e| RulesError::Parse { origin: name.into(), why: e.to_string() })?;
            match &doc {
                serde_yaml::Value::Mapping(_) => {}
                serde_yaml::Value::Null => {}
                _ => return Err(RulesError::Parse { origin: name.into(), why: "the top level is not a mapping".into() }),
            }
            let mut all = Vec::new();
            leaves("", &doc, &mut all).map_err(|why| RulesError::Parse { origin: name.into(), why })?;
            // One rule written twice in one file (nested and dotted: `robots: {speed: 1}` and
            // `robots.speed: 2`) would leave one of them silently unused.
            let mut seen = std::collections::BTreeSet::new();
            if let Some((key, _)) = all.iter().find(|(k, _)| !seen.insert(k.as_str())) {
                return Err(RulesError::Parse { origin: name.into(), why: format!("the rule {key} is given twice (nested and as a dotted key, or twice the same): one would be silently ignored") });
            }
            for (key, v) in all {
                if key == "preset" {
                    let text = v.as_str().unwrap_or_default();
                    base = text.parse().map_err(|e: crate::ModelError| RulesError::BadValue { origin: name.into(), key, value: format!("{v:?}"), why: e.to_string() })?;
                } else {
                    entries.push((name.to_string(), key, v));
                }
            }
        }
        for s in sets {
            let (k, v) = s.split_once('=').ok_or_else(|| RulesError::NotKeyValue(s.clone()))?;
            let k = k.trim();
            if k.is_empty() {
                return Err(RulesError::NotKeyValue(s.clone()));
            }
            // A value is read as YAML: numbers, true/false, names.
            let v: serde_yaml::Value = serde_yaml::from_str(v.trim()).unwrap_or_else(|_| serde_yaml::Value::String(v.trim().to_string()));
            entries.push(("--set".to_string(), k.to_string(), v));
        }
        let mut tree = serde_json::to_value(base.rules()).expect("rules serialise");
        let mut last_origin = "the preset".to_string();
        for (origin, key, v) in entries {
            let json = to_json(&origin, &key, &v)?;
            set_leaf(&mut tree, &origin, &key, json)?;
            last_origin = origin;
        }
        let rules: Rules = serde_json::from_value(tree).expect("every layer was checked against Rules");
        rules.validate().map_err(|source| RulesError::Invalid { origin: last_origin, source })?;
        Ok(rules)
    }

    /// The rules that differ from the preset's, as dotted names (empty for the preset itself).
    pub fn changes(&self) -> Vec<String> {
        let mine = serde_json::to_value(self).expect("rules serialise");
        let preset = serde_json::to_value(self.preset.rules()).expect("rules serialise");
        let mut out = Vec::new();
        fn walk(prefix: &str, a: &Value, b: &Value, out: &mut Vec<String>) {
            match (a, b) {
                (Value::Object(ma), Value::Object(mb)) => {
                    for (k, va) in ma {
                        let name = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                        match mb.get(k) {
                            Some(vb) => walk(&name, va, vb, out),
                            None => out.push(name),
                        }
                    }
                }
                _ if a != b => out.push(prefix.to_string()),
                _ => {}
            }
        }
        walk("", &mine, &preset, &mut out);
        out
    }

    /// A short name for the rule set: the preset, and the rules changed from it with their
    /// values ("paper (robots.exit_rule = stall_at_edge)").
    pub fn describe(&self) -> String {
        let changes = self.changes();
        if changes.is_empty() {
            return self.preset.to_string();
        }
        let tree = serde_json::to_value(self).expect("rules serialise");
        let shown: Vec<String> = changes
            .iter()
            .map(|k| {
                let v = k.split('.').try_fold(&tree, |cur, part| cur.get(part));
                format!("{k} = {}", v.map(show).unwrap_or_default())
            })
            .collect();
        format!("{} ({})", self.preset, shown.join(", "))
    }

    /// The complete rule set as the text of a rules file.
    pub fn to_yaml(&self) -> String {
        serde_yaml::to_string(self).expect("rules serialise")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rules::{ExitRule, TopTouchTurn};

    fn set(s: &[&str]) -> Vec<String> {
        s.iter().map(|x| x.to_string()).collect()
    }

    #[test]
    fn nothing_layered_is_the_preset() {
        for p in PresetName::ALL {
            assert_eq!(Rules::layered(p, None, &[]).unwrap(), p.rules());
            assert!(p.rules().changes().is_empty());
        }
    }

    #[test]
    fn file_then_sets_in_order() {
        let file = "robots:\n  top_touch_turn: random_side\n  speed: 0.3\narena.duration: 300\n";
        let r = Rules::layered(PresetName::Paper, Some(("r.yaml", file)), &set(&["robots.speed=0.25", "robots.exit_rule=stall_at_edge"])).unwrap();
        assert_eq!(r.robots.top_touch_turn, TopTouchTurn::RandomSide);
        assert_eq!(r.robots.speed, 0.25, "--set comes after the file");
        assert_eq!(r.arena.duration, 300.0);
        assert_eq!(r.robots.exit_rule, ExitRule::StallAtEdge);
        let mut changes = r.changes();
        changes.sort();
        assert_eq!(changes, ["arena.duration", "robots.exit_rule", "robots.speed", "robots.top_touch_turn"]);
        assert_ne!(r.fingerprint(), Rules::paper().fingerprint());
    }

    #[test]
    fn a_file_can_choose_its_preset_and_json_is_read() {
        let r = Rules::layered(PresetName::Paper, Some(("r.json", r#"{"preset": "iarc", "robots": {"count": 5}}"#)), &[]).unwrap();
        assert_eq!(r.preset, PresetName::Iarc);
        assert_eq!(r.robots.count, 5);
        assert_eq!(r.obstacles.count, 4);
    }

    #[test]
    fn a_complete_file_round_trips() {
        let mut want = Rules::iarc();
        want.robots.reversal_duration = 2.456;
        let text = want.to_yaml();
        assert_eq!(Rules::layered(PresetName::Paper, Some(("all.yaml", &text)), &[]).unwrap(), want);
    }

    #[test]
    fn one_rule_given_twice_in_a_file_and_implausible_values_are_refused() {
        let e = Rules::layered(PresetName::Iarc, Some(("r.yaml", "robots:\n  speed: 0.3\nrobots.speed: 0.4\n")), &[]).unwrap_err().to_string();
        assert!(e.contains("r.yaml") && e.contains("robots.speed is given twice"), "{e}");
        assert!(Rules::layered(PresetName::Iarc, Some(("r.yaml", "robots:\n  speed: 0.3\nrobots.radius: 0.2\n")), &[]).is_ok());
        // Hostile probe values: each named with its range; and a --set may still override a file.
        for (set, name) in [
            ("obstacles.count=18446744073709551615", "obstacles.count"),
            ("obstacles.count=1000000000", "obstacles.count"),
            ("arena.duration=1e12", "arena.duration"),
            ("robots.speed=1e300", "robots.speed"),
            ("arena.size=1e308", "arena.size"),
            ("drone.position_gain=-1", "drone.position_gain"),
            ("drone.max_altitude=0", "drone.max_altitude"),
            ("robots.start_radius=30", "robots.start_radius"),
        ] {
            let e = Rules::layered(PresetName::Iarc, None, &set_of(set)).unwrap_err().to_string();
            assert!(e.contains(name) && e.contains("must be"), "{set}: {e}");
        }
        for preset in [PresetName::Paper, PresetName::Iarc] {
            assert!(preset.rules().validate().is_ok());
        }
    }

    fn set_of(s: &str) -> Vec<String> {
        vec![s.to_string()]
    }

    #[test]
    fn errors_name_the_key_and_where_it_came_from() {
        let e = Rules::layered(PresetName::Paper, Some(("r.yaml", "robots:\n  sped: 0.3\n")), &[]).unwrap_err().to_string();
        assert!(e.contains("r.yaml") && e.contains("robots.sped") && e.contains("speed"), "{e}");
        let e = Rules::layered(PresetName::Paper, None, &set(&["robots.top_touch_turn=sideways"])).unwrap_err().to_string();
        assert!(e.contains("--set") && e.contains("robots.top_touch_turn") && e.contains("with_reversal"), "{e}");
        let e = Rules::layered(PresetName::Paper, None, &set(&["robots.count=2.5"])).unwrap_err().to_string();
        assert!(e.contains("robots.count"), "{e}");
        let e = Rules::layered(PresetName::Paper, None, &set(&["robots=3"])).unwrap_err().to_string();
        assert!(e.contains("group"), "{e}");
        let e = Rules::layered(PresetName::Paper, None, &set(&["robots.speed"])).unwrap_err().to_string();
        assert!(e.contains("KEY=VALUE"), "{e}");
        let e = Rules::layered(PresetName::Paper, None, &set(&["robots.speed=.nan"])).unwrap_err().to_string();
        assert!(e.contains("finite"), "{e}");
        let e = Rules::layered(PresetName::Paper, None, &set(&["robots.speed=-1"])).unwrap_err().to_string();
        assert!(e.contains("robots.speed") && e.contains("positive"), "{e}");
        let e = Rules::layered(PresetName::Paper, Some(("r.yaml", "- 1\n- 2\n")), &[]).unwrap_err().to_string();
        assert!(e.contains("r.yaml") && e.contains("mapping"), "{e}");
        let e = Rules::layered(PresetName::Paper, Some(("r.yaml", "preset: mars\n")), &[]).unwrap_err().to_string();
        assert!(e.contains("mars"), "{e}");
        let e = Rules::layered(PresetName::Paper, None, &set(&["preset=iarc"])).unwrap_err().to_string();
        assert!(e.contains("--preset"), "{e}");
    }
}
