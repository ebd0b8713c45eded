//! The decider's asset files: the action-delay predictor (`shepherd delay fit`) and the
//! reward lookup table (`shepherd lut build`). Loading them lives here, with the checks that
//! they were made for the rules in use; making them is a tool's job (`sim_harness`).

use std::path::{Path, PathBuf};

use game_model::{ActionDelayPredictor, PresetName, Rules};
use lut_decider::{Lut, LutError};
use serde::{Deserialize, Serialize};

pub const PREDICTOR_FORMAT: &str = "shepherd-delay-predictor-v1";

/// A predictor file: the predictor and how it was obtained.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PredictorFile {
    pub format: String,
    pub preset: PresetName,
    pub rules_fingerprint: String,
    pub predictor: ActionDelayPredictor,
    pub coverage_fit: f64,
    pub coverage_fresh: f64,
    pub flights: usize,
    pub seed: u64,
}

/// Why an asset file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum AssetError {
    #[error("cannot read {what} file {path}: {source}")]
    Read { what: &'static str, path: PathBuf, source: std::io::Error },
    #[error("{path} is not a predictor file: {source}")]
    NotAPredictor { path: PathBuf, source: serde_json::Error },
    #[error("{path} has format '{found}', expected '{PREDICTOR_FORMAT}'")]
    PredictorFormat { path: PathBuf, found: String },
    #[error("{path} was fitted for the '{file_preset}' rules (fingerprint {file_fp}), not the '{preset}' rules in use ({fp}); refit with `shepherd delay fit --preset {preset}`")]
    PredictorRules { path: PathBuf, file_preset: PresetName, file_fp: String, preset: PresetName, fp: String },
    #[error("{path}: {source}")]
    BadPredictor { path: PathBuf, source: game_model::ModelError },
    #[error("{} {source}", path.display())]
    Lut { path: PathBuf, source: LutError },
    #[error("{} {source}", path.display())]
    Dqn { path: PathBuf, source: lut_decider::dqn::DqnError },
    #[error(transparent)]
    Rules(#[from] crate::rules::RulesLoadError),
    #[error("policy '{policy}' needs {what}: set -p {param}:=FILE (make one with `{make}`; `shepherd launch` makes and passes it for you)")]
    Missing { policy: lut_decider::PolicyName, what: &'static str, param: &'static str, make: String },
}

fn read(what: &'static str, path: &Path) -> Result<String, AssetError> {
    std::fs::read_to_string(path).map_err(|source| AssetError::Read { what, path: path.to_path_buf(), source })
}

impl PredictorFile {
    /// Reads a predictor file and checks that it was fitted for `rules`.
    pub fn load(path: &Path, rules: &Rules) -> Result<PredictorFile, AssetError> {
        let p = || path.to_path_buf();
        let f: PredictorFile = serde_json::from_str(&read("predictor", path)?).map_err(|source| AssetError::NotAPredictor { path: p(), source })?;
        if f.format != PREDICTOR_FORMAT {
            return Err(AssetError::PredictorFormat { path: p(), found: f.format });
        }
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
    Lut::from_json(&read("LUT", path)?, rules).map_err(|source| AssetError::Lut { path: path.to_path_buf(), source })
}

/// Reads a Q-network weights file (`shepherd dqn train`) and checks that it was trained for `rules`.
pub fn load_dqn(path: &Path, rules: &Rules) -> Result<(lut_decider::QNet, lut_decider::DqnMeta), AssetError> {
    let bytes = std::fs::read(path).map_err(|source| AssetError::Read { what: "DQN weights", path: path.to_path_buf(), source })?;
    lut_decider::QNet::from_safetensors(&bytes, rules).map_err(|source| AssetError::Dqn { path: path.to_path_buf(), source })
}
