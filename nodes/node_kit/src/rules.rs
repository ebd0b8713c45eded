//! The rules a node plays by: its `preset` parameter, then the rules file its `rules_file`
//! parameter names (YAML or JSON, as `shepherd rules show` prints), then each `KEY=VALUE`
//! of its `rules_set` parameter. Every game node (plant, estimator, decider, planner) takes
//! these three parameters, and `shepherd launch --rules FILE --set KEY=VALUE` gives them to
//! all four.

use std::path::PathBuf;

use game_model::{PresetName, Rules, RulesError};

/// Why a node's rules could not be put together.
#[derive(Debug, thiserror::Error)]
pub enum RulesLoadError {
    #[error("cannot read the rules file {path} (parameter rules_file): {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error(transparent)]
    Rules(#[from] RulesError),
}

/// The rules of `preset`, changed by the file `rules_file` (none when empty) and by `sets`.
pub fn load(preset: PresetName, rules_file: &str, sets: &[String]) -> Result<Rules, RulesLoadError> {
    let text = if rules_file.is_empty() {
        None
    } else {
        Some(std::fs::read_to_string(rules_file).map_err(|source| RulesLoadError::Read { path: rules_file.into(), source })?)
    };
    Ok(Rules::layered(preset, text.as_deref().map(|t| (rules_file, t)), sets)?)
}

/// A node's parameters that say which rules it plays by.
pub trait GameRules {
    fn rule_source(&self) -> (PresetName, &str, &[String]);
    /// The rules these parameters give.
    fn rules(&self) -> Result<Rules, RulesLoadError> {
        let (preset, file, sets) = self.rule_source();
        load(preset, file, sets)
    }
}

/// Implements `GameRules` for parameter structs with `preset`, `rules_file` and `rules_set`.
#[macro_export]
macro_rules! game_rules {
    ($($t:ty),*) => {$(
        impl $crate::rules::GameRules for $t {
            fn rule_source(&self) -> ($crate::game_model::PresetName, &str, &[String]) {
                (self.preset, &self.rules_file, &self.rules_set)
            }
        }
    )*};
}
pub use crate::game_rules;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn file_and_sets_are_read_and_a_missing_file_is_named() {
        let dir = std::env::temp_dir().join(format!("node-kit-rules-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("r.yaml");
        std::fs::write(&f, "robots:\n  reversal_duration: 2.15\n").unwrap();
        let r = load(PresetName::Iarc, f.to_str().unwrap(), &["robots.count=3".into()]).unwrap();
        assert_eq!((r.robots.reversal_duration, r.robots.count), (2.15, 3));
        let e = load(PresetName::Iarc, "/nonexistent/r.yaml", &[]).unwrap_err().to_string();
        assert!(e.contains("/nonexistent/r.yaml") && e.contains("rules_file"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
