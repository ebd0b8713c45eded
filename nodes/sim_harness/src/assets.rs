//! Making the decider's asset files (the action-delay predictor and the LUT) and keeping
//! them in a cache keyed by everything they depend on, so that `shepherd sim` and
//! `shepherd launch` need no preparation step and pay for a build only once.

use std::path::{Path, PathBuf};

use game_model::{ActionDelayPredictor, Rules};
use policies::{Lut, LutError, PolicyName, Sampling};
use pipeline::decider::assets::{self, AssetError, PredictorFile, PREDICTOR_FORMAT};
use pipeline::decider::DeciderNodeParams;

use crate::delay_fit::{self, FitOptions, FitReport};
use crate::game::LoopConfig;

/// Flights per side (fit and fresh) of the default delay fit.
pub const DEFAULT_FIT_FLIGHTS: usize = 400;

#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    #[error(transparent)]
    Asset(#[from] AssetError),
    #[error(transparent)]
    Lut(#[from] LutError),
    #[error("cannot write {path}: {source}")]
    Write { path: PathBuf, source: std::io::Error },
    #[error(transparent)]
    Rules(#[from] pipeline::rules::RulesLoadError),
}

/// `$SHEPHERD_CACHE_DIR`, else `$XDG_CACHE_HOME/shepherd`, else `~/.cache/shepherd`.
pub fn cache_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("SHEPHERD_CACHE_DIR") {
        return PathBuf::from(d);
    }
    if let Some(d) = std::env::var_os("XDG_CACHE_HOME") {
        return PathBuf::from(d).join("shepherd");
    }
    if let Some(h) = std::env::var_os("HOME") {
        return PathBuf::from(h).join(".cache").join("shepherd");
    }
    PathBuf::from("target").join("shepherd-cache")
}

/// Writes `bytes` to `path` atomically: through a temporary file of its own in the same
/// directory, renamed over the target, so a reader never sees half a file and no other
/// file is touched.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), BuildError> {
    let err = |source| BuildError::Write { path: path.to_path_buf(), source };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&dir).map_err(err)?;
    static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = dir.join(format!(".{name}.{}.{}.tmp", std::process::id(), COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed)));
    let written = std::fs::write(&tmp, bytes).and_then(|()| std::fs::rename(&tmp, path));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written.map_err(err)
}

/// Writes a serializable value as pretty JSON, atomically.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<(), BuildError> {
    write_atomic(path, serde_json::to_string_pretty(value).expect("plain data serialises").as_bytes())
}

/// Fits the predictor for `cfg` (the default fit) and wraps it as a predictor file.
pub fn fit_predictor(cfg: &LoopConfig, flights: usize, seed: u64) -> (PredictorFile, FitReport) {
    fit_predictor_with(cfg, flights, seed, FitOptions::default())
}

/// Fits the predictor for `cfg` as `options` say and wraps it as a predictor file.
pub fn fit_predictor_with(cfg: &LoopConfig, flights: usize, seed: u64, options: FitOptions) -> (PredictorFile, FitReport) {
    let report = delay_fit::fit(cfg, flights, seed, options);
    let file = PredictorFile {
        format: PREDICTOR_FORMAT.into(),
        preset: cfg.rules.preset,
        rules_fingerprint: cfg.rules.fingerprint(),
        predictor: report.predictor.clone(),
        quantile: options.quantile,
        obstacle_feature: options.obstacle_feature,
        coverage_fit: report.coverage_fit,
        coverage_fresh: report.coverage_fresh,
        coverage_fresh_clear: report.coverage_fresh_clear,
        coverage_fresh_obstructed: report.coverage_fresh_obstructed,
        flights,
        seed,
    };
    (file, report)
}

/// The cached predictor file for `cfg` (fitted with the default settings when missing).
pub fn cached_predictor(cfg: &LoopConfig) -> Result<PathBuf, BuildError> {
    let key = game_model::rules::fingerprint_of(&(&cfg.rules, &cfg.planner, &cfg.sensor, &cfg.estimator));
    let path = cache_dir().join(format!("delay-{}-{key}-n{DEFAULT_FIT_FLIGHTS}.json", cfg.rules.preset));
    if PredictorFile::load(&path, &cfg.rules).is_err() {
        log::info!("fitting the action-delay predictor for the '{}' rules ({} flights)", cfg.rules.preset, 2 * DEFAULT_FIT_FLIGHTS);
        let (file, _) = fit_predictor(cfg, DEFAULT_FIT_FLIGHTS, 1);
        write_json(&path, &file)?;
    }
    Ok(path)
}

/// The predictor for `cfg`: from `file`, or the cached one.
pub fn predictor_for(cfg: &LoopConfig, file: Option<&Path>) -> Result<ActionDelayPredictor, BuildError> {
    let path = match file {
        Some(f) => f.to_path_buf(),
        None => cached_predictor(cfg)?,
    };
    Ok(assets::load_predictor(&path, &cfg.rules)?)
}

/// The cached LUT file for `rules` and `predictor` with `samples` per cell (built, with
/// `progress` told of the state cells done, when missing).
pub fn cached_lut(rules: &Rules, predictor: &ActionDelayPredictor, samples: usize, seed: u64, sampling: Sampling, progress: &(dyn Fn(usize) + Sync)) -> Result<PathBuf, BuildError> {
    let kind = match sampling {
        Sampling::Common => String::new(),
        Sampling::Independent => "-independent".into(),
    };
    let path = cache_dir().join(format!("lut-{}-{}-{}-M{samples}-s{seed}{kind}.json", rules.preset, rules.fingerprint(), predictor.fingerprint()));
    if assets::load_lut(&path, rules).is_err() {
        let lut = Lut::build_with(rules, predictor, samples, seed, sampling, progress)?;
        write_atomic(&path, lut.to_json().as_bytes())?;
    }
    Ok(path)
}

/// The LUT: from `file`, or the cached one.
pub fn lut_for(rules: &Rules, predictor: &ActionDelayPredictor, samples: usize, seed: u64, sampling: Sampling, file: Option<&Path>, progress: &(dyn Fn(usize) + Sync)) -> Result<Lut, BuildError> {
    let path = match file {
        Some(f) => f.to_path_buf(),
        None => cached_lut(rules, predictor, samples, seed, sampling, progress)?,
    };
    Ok(assets::load_lut(&path, rules)?)
}

/// Gives a decider's parameters the asset file its policy needs when they name none: the
/// cached one, made first if need be (as `shepherd sim` would use). What `shepherd launch`
/// and `shepherd eval` do before they start a decider.
pub fn provide_decider_assets(p: &mut DeciderNodeParams) -> Result<(), BuildError> {
    let cfg = LoopConfig::new(pipeline::rules::GameRules::rules(p)?);
    let given = |s: &str| (!s.is_empty()).then(|| PathBuf::from(s));
    match p.policy {
        // Training takes minutes: the weights come from `shepherd dqn train`, never made here.
        PolicyName::Idle | PolicyName::Dqn => {}
        PolicyName::Rollout => {
            if p.delay_file.is_empty() {
                p.delay_file = cached_predictor(&cfg)?.display().to_string();
            }
        }
        PolicyName::PaperLut => {
            if p.lut_file.is_empty() {
                let predictor = predictor_for(&cfg, given(&p.delay_file).as_deref())?;
                p.lut_file = cached_lut(&cfg.rules, &predictor, p.samples as usize, p.lut_seed, p.lut_sampling, &|_| {})?.display().to_string();
            }
        }
    }
    Ok(())
}
