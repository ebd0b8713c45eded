//! The rules a node plays by: its `preset` parameter, then the rules file its `rules_file`
//! parameter names (YAML or JSON, as `shepherd rules show` prints), then each `KEY=VALUE`
//! of its `rules_set` parameter. Every game node takes these three parameters (with
//! `use_sim_time`, in [`GameParams`]), and `shepherd launch --rules FILE --set KEY=VALUE`
//! gives them to all.

use std::path::PathBuf;

use game_model::{PresetName, Rules, RulesError};

/// Why a node's rules could not be put together.
#[derive(Debug, thiserror::Error)]
pub enum RulesLoadError {
    #[error("cannot read the rules file {path} (parameter rules_file): {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("rules_file: {0}")]
    Input(#[from] input_file::InputError),
    #[error(transparent)]
    Rules(#[from] RulesError),
}

/// The rules of `preset`, changed by the file `rules_file` (none when empty) and by `sets`.
pub fn load(preset: PresetName, rules_file: &str, sets: &[String]) -> Result<Rules, RulesLoadError> {
    let text = if rules_file.is_empty() {
        None
    } else {
        Some(input_file::read_yaml(std::path::Path::new(rules_file), "rules file", input_file::limits::CONFIG)?)
    };
    Ok(Rules::layered(preset, text.as_deref().map(|t| (rules_file, t)), sets)?)
}

node_runtime::node_parameters! {
    /// The parameters every game node shares (plant, estimator, decider, planner and the
    /// flight-stack bridges): its clock and the rules it plays by. A node's struct takes
    /// them in with `#[common] pub game: GameParams`, so they are its own top-level names.
    pub struct GameParams {
        /// Follow /clock (game time; the simulated plant publishes it and leaves this false).
        pub use_sim_time: bool = false,
        /// Rule preset: paper or iarc.
        pub preset: PresetName = PresetName::Paper,
        /// Rules file (YAML or JSON, as `shepherd rules show` prints) applied over the preset; empty: none.
        pub rules_file: String = String::new(),
        /// Single rule overrides KEY=VALUE (e.g. robots.top_touch_turn=with_reversal), applied after rules_file.
        pub rules_set: Vec<String> = Vec::new(),
    }
}

impl node_runtime::NodeParameters for GameParams {}

impl GameParams {
    /// The rules these parameters give.
    pub fn rules(&self) -> Result<Rules, RulesLoadError> {
        load(self.preset, &self.rules_file, &self.rules_set)
    }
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

/// Implements `GameRules` for parameter structs with `#[common] pub game: GameParams`.
#[macro_export]
macro_rules! game_rules {
    ($($t:ty),*) => {$(
        impl $crate::rules::GameRules for $t {
            fn rule_source(&self) -> ($crate::game_model::PresetName, &str, &[String]) {
                (self.game.preset, &self.game.rules_file, &self.game.rules_set)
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
