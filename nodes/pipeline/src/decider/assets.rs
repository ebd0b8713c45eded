//! The decider's asset files: the action-delay predictor (`shepherd delay fit`) and the
//! reward lookup table (`shepherd lut build`). Loading them lives here, with the checks that
//! they were made for the rules in use; making them is a tool's job (`sim_harness`).

use std::path::{Path, PathBuf};

use game_model::{ActionDelayPredictor, PresetName, Rules};
use policies::{Lut, LutError};
use serde::{Deserialize, Serialize};

/// v2 carries the detour term (the path's clearance from the obstacle robots as a feature
/// of the fit); a v1 reader refuses it, and this one refuses v1 files (made without it).
pub const PREDICTOR_FORMAT: &str = "shepherd-delay-predictor-v2";

/// A predictor file: the predictor and how it was obtained.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PredictorFile {
    pub format: String,
    pub preset: PresetName,
    pub rules_fingerprint: String,
    pub predictor: ActionDelayPredictor,
    /// The fraction of fitting flights the fit covers, and whether it fitted the detour term.
    pub quantile: f64,
    pub obstacle_feature: bool,
    pub coverage_fit: f64,
    pub coverage_fresh: f64,
    /// Coverage of the fresh flights whose path the predictor reads as clear, and of the others.
    pub coverage_fresh_clear: f64,
    pub coverage_fresh_obstructed: f64,
    pub flights: usize,
    pub seed: u64,
    /// What the fit flew: empty for flights in process (`flights` of them, from `seed`), else
    /// the recorded games it was fitted on (`shepherd delay fit --bags`).
    #[serde(default)]
    pub fitted_on: String,
}

/// Why an asset file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum AssetError {
    #[error(transparent)]
    Input(#[from] input_file::InputError),
    #[error("lut_file {lut} was built with another action-delay predictor than delay_file {delay} gives: the table's values assume its own (rebuild it with `shepherd lut build --delay {delay}`, or leave delay_file empty)")]
    PredictorMismatch { lut: PathBuf, delay: PathBuf },
    #[error("cannot read {what} file {path}: {source}")]
    Read { what: &'static str, path: PathBuf, source: std::io::Error },
    #[error("{path} is not a predictor file: {source}")]
    NotAPredictor { path: PathBuf, source: serde_json::Error },
    #[error("{path} has format '{found}', expected '{PREDICTOR_FORMAT}' (an older shepherd made it: refit with `shepherd delay fit`)")]
    PredictorFormat { path: PathBuf, found: String },
    #[error("{path} was fitted for the '{file_preset}' rules (fingerprint {file_fp}), not the '{preset}' rules in use ({fp}); refit with `shepherd delay fit --preset {preset}`")]
    PredictorRules { path: PathBuf, file_preset: PresetName, file_fp: String, preset: PresetName, fp: String },
    #[error("{path}: {source}")]
    BadPredictor { path: PathBuf, source: game_model::ModelError },
    #[error("{} {source}", path.display())]
    Lut { path: PathBuf, source: LutError },
    #[error("{} {source}", path.display())]
    Dqn { path: PathBuf, source: policies::dqn::DqnError },
    #[error(transparent)]
    Rules(#[from] crate::rules::RulesLoadError),
    #[error("policy '{policy}' needs {what}: set -p {param}:=FILE (make one with `{make}`; `shepherd launch` makes and passes it for you)")]
    Missing { policy: policies::PolicyName, what: &'static str, param: &'static str, make: String },
}

/// A LUT or predictor file's text: a regular file of at most `limits::TABLE` bytes whose
/// JSON nests boundedly.
fn read(what: &'static str, path: &Path) -> Result<String, AssetError> {
    Ok(input_file::read_yaml(path, what, input_file::limits::TABLE)?)
}

impl PredictorFile {
    /// Reads a predictor file and checks that it was fitted for `rules`.
    pub fn load(path: &Path, rules: &Rules) -> Result<PredictorFile, AssetError> {
        let p = || path.to_path_buf();
        let text = read("predictor file", path)?;
        // The format first: an older file lacks fields, and that is the error to name.
        #[derive(Deserialize)]
        struct Format {
            format: String,
        }
        let format = serde_json::from_str::<Format>(&text).map_err(|source| AssetError::NotAPredictor { path: p(), source })?.format;
        if format != PREDICTOR_FORMAT {
            return Err(AssetError::PredictorFormat { path: p(), found: format });
        }
        let f: PredictorFile = serde_json::from_str(&text).map_err(|source| AssetError::NotAPredictor { path: p(), source })?;
        if f.rules_fingerprint != rules.fingerprint() {
            return Err(AssetError::PredictorRules { path: p(), file_preset: f.preset, file_fp: f.rules_fingerprint, preset: rules.preset, fp: rules.fingerprint() });
        }
        f.predictor.validate(rules).map_err(|source| AssetError::BadPredictor { path: p(), source })?;
        Ok(f)
    }
}

/// The predictor of a predictor file made for `rules`.
pub fn load_predictor(path: &Path, rules: &Rules) -> Result<ActionDelayPredictor, AssetError> {
    Ok(PredictorFile::load(path, rules)?.predictor)
}

/// The table of a LUT file built for `rules`.
pub fn load_lut(path: &Path, rules: &Rules) -> Result<Lut, AssetError> {
    Lut::from_json(&read("LUT file", path)?, rules).map_err(|source| AssetError::Lut { path: path.to_path_buf(), source })
}

/// Reads a Q-network weights file (`shepherd dqn train`) and checks that it was trained for `rules`.
pub fn load_dqn(path: &Path, rules: &Rules) -> Result<(policies::QNet, policies::DqnMeta), AssetError> {
    let bytes = input_file::read_bytes(path, "DQN weights", input_file::limits::WEIGHTS)?;
    policies::QNet::from_safetensors(&bytes, rules).map_err(|source| AssetError::Dqn { path: path.to_path_buf(), source })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(rules: &Rules) -> PredictorFile {
        let predictor = ActionDelayPredictor { cruise_intercept_s: 0.6, cruise_s_per_m: 0.35, track_s: 0.84, approach_head_s: 2.2, approach_top_s: 1.3, detour_clearance_m: 2.5, detour_s_per_m: 5.4 };
        PredictorFile {
            format: PREDICTOR_FORMAT.into(),
            preset: rules.preset,
            rules_fingerprint: rules.fingerprint(),
            predictor,
            quantile: 0.97,
            obstacle_feature: true,
            coverage_fit: 0.97,
            coverage_fresh: 0.968,
            coverage_fresh_clear: 0.975,
            coverage_fresh_obstructed: 0.96,
            flights: 400,
            seed: 1,
            fitted_on: String::new(),
        }
    }

    /// The detour term travels in the file; a file in the format before it (v1, no detour
    /// term) is refused with the format named, as a v1 reader refuses a v2 file.
    #[test]
    fn the_predictor_file_carries_the_detour_and_refuses_the_older_format() {
        let rules = Rules::iarc();
        let dir = std::env::temp_dir().join(format!("shepherd-assets-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("delay.json");
        std::fs::write(&path, serde_json::to_string(&file(&rules)).unwrap()).unwrap();
        let back = PredictorFile::load(&path, &rules).unwrap();
        assert_eq!((back.predictor.detour_clearance_m, back.predictor.detour_s_per_m), (2.5, 5.4));
        let v1 = format!(
            r#"{{"format": "shepherd-delay-predictor-v1", "preset": "iarc", "rules_fingerprint": "{}", "predictor": {{"cruise_intercept_s": 7.85, "cruise_s_per_m": 0.35, "track_s": 0.84, "approach_head_s": 2.24, "approach_top_s": 1.34}}, "coverage_fit": 0.97, "coverage_fresh": 0.98, "flights": 400, "seed": 1}}"#,
            rules.fingerprint()
        );
        std::fs::write(&path, v1).unwrap();
        let e = PredictorFile::load(&path, &rules).unwrap_err().to_string();
        assert!(e.contains("shepherd-delay-predictor-v1") && e.contains("refit"), "{e}");
        std::fs::write(&path, "{\"format\": 3}").unwrap();
        assert!(PredictorFile::load(&path, &rules).unwrap_err().to_string().contains("not a predictor file"));
        std::fs::remove_dir_all(&dir).ok();
    }

    /// A LUT and a delay_file beside it whose predictors differ are refused (the table's
    /// values assume its own predictor; hostile probe); the same predictor is fine.
    #[test]
    fn a_lut_built_with_another_predictor_than_delay_file_is_refused() {
        let rules = Rules::iarc();
        let dir = std::env::temp_dir().join(format!("shepherd-assets-mismatch-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = file(&rules);
        let lut = policies::Lut::build(&rules, &f.predictor, 1, 1, &|_| {}).unwrap();
        let (lut_path, same, other) = (dir.join("lut.json"), dir.join("same.json"), dir.join("other.json"));
        std::fs::write(&lut_path, lut.to_json()).unwrap();
        std::fs::write(&same, serde_json::to_string(&f).unwrap()).unwrap();
        let mut g = file(&rules);
        g.predictor.track_s += 0.5;
        std::fs::write(&other, serde_json::to_string(&g).unwrap()).unwrap();
        let params = |delay: &std::path::Path| crate::decider::DeciderNodeParams { policy: policies::PolicyName::PaperLut, lut_file: lut_path.display().to_string(), delay_file: delay.display().to_string(), game: node_kit::rules::GameParams { preset: game_model::PresetName::Iarc, ..Default::default() }, ..Default::default() };
        let e = crate::decider::load_policy(&params(&other)).err().unwrap().to_string();
        assert!(e.contains("another action-delay predictor"), "{e}");
        assert!(crate::decider::load_policy(&params(&same)).is_ok());
        assert!(crate::decider::load_policy(&crate::decider::DeciderNodeParams { delay_file: String::new(), ..params(&same) }).is_ok());
        std::fs::remove_dir_all(&dir).ok();
    }
}
