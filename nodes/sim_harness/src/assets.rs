//! Making the decider's asset files (the action-delay predictor and the LUT) and keeping
//! them in a cache keyed by everything they depend on, so that `shepherd sim` and
//! `shepherd launch` need no preparation step and pay for a build only once.

use std::path::{Path, PathBuf};

use game_model::{ActionDelayPredictor, Rules};
use policies::{DqnMeta, Lut, LutError, PolicyAssets, PolicyName, QNet, Sampling};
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
    #[error("refusing to write {path}: it is {kind}, not a regular file (outputs are written only to regular files, never over a device, FIFO, socket or directory)")]
    NotRegular { path: PathBuf, kind: &'static str },
    #[error("refusing to use {path} as an output directory: it is {kind}, not a directory")]
    NotDirectory { path: PathBuf, kind: &'static str },
    #[error(transparent)]
    Rules(#[from] pipeline::rules::RulesLoadError),
    #[error("the action-delay fit flew {failures} flights and none accomplished its action: no predictor to cache")]
    NoFlights { failures: usize },
    #[error("the dqn policy needs weights (--dqn FILE), from `shepherd dqn train --preset {0} --out FILE`; they are never made on the fly")]
    NoWeights(game_model::PresetName),
}

/// A policy's assets for an in-process game, through the policy registry: each from its
/// file when one is given, else the cached one (fitted or built first if need be). A
/// Q-network is never made here (training takes minutes): it needs its file.
pub struct CachedAssets<'a> {
    pub cfg: &'a LoopConfig,
    pub delay: Option<&'a Path>,
    pub lut: Option<&'a Path>,
    pub dqn: Option<&'a Path>,
    /// How a table not given is built (samples per cell, seed, sampling).
    pub samples: usize,
    pub lut_seed: u64,
    pub sampling: Sampling,
    /// Told of the state cells done while a table is built.
    pub progress: &'a (dyn Fn(usize) + Sync),
}

impl<'a> CachedAssets<'a> {
    /// Everything cached, tables of `samples` per cell (seed 1, common sampling).
    pub fn cached(cfg: &'a LoopConfig, samples: usize) -> CachedAssets<'a> {
        CachedAssets { cfg, delay: None, lut: None, dqn: None, samples, lut_seed: 1, sampling: Sampling::Common, progress: &|_| {} }
    }
}

impl PolicyAssets for CachedAssets<'_> {
    type Error = BuildError;
    fn predictor(&self) -> Result<ActionDelayPredictor, BuildError> {
        predictor_for(self.cfg, self.delay)
    }
    fn lut(&self) -> Result<Lut, BuildError> {
        if let Some(f) = self.lut {
            return Ok(assets::load_lut(f, &self.cfg.rules)?);
        }
        lut_for(&self.cfg.rules, &self.predictor()?, self.samples, self.lut_seed, self.sampling, None, self.progress)
    }
    fn dqn(&self) -> Result<(QNet, DqnMeta), BuildError> {
        let path = self.dqn.ok_or(BuildError::NoWeights(self.cfg.rules.preset))?;
        Ok(assets::load_dqn(path, &self.cfg.rules)?)
    }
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

/// The file system object at `path` (through symlinks), if any, or the error reading it.
fn existing(path: &Path) -> Result<Option<std::fs::Metadata>, BuildError> {
    match std::fs::metadata(path) {
        Ok(m) => Ok(Some(m)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(source) => Err(BuildError::Write { path: path.to_path_buf(), source }),
    }
}

/// Checks, before any work, that `path` can take an output file: it is absent or a regular
/// file (through symlinks). A device, FIFO, socket or directory is refused, never replaced.
pub fn check_output_file(path: &Path) -> Result<(), BuildError> {
    match existing(path)? {
        Some(m) if !m.is_file() => Err(BuildError::NotRegular { path: path.to_path_buf(), kind: input_file::kind_of(m.file_type()) }),
        _ => Ok(()),
    }
}

/// Checks, before any work, that `dir` can take output files: it is absent (it will be
/// made) or a directory.
pub fn check_output_dir(dir: &Path) -> Result<(), BuildError> {
    match existing(dir)? {
        Some(m) if !m.is_dir() => Err(BuildError::NotDirectory { path: dir.to_path_buf(), kind: input_file::kind_of(m.file_type()) }),
        _ => Ok(()),
    }
}

/// Writes `bytes` to `path` atomically: through a temporary file of its own in the same
/// directory, renamed over the target, so a reader never sees half a file and no other
/// file is touched. Only a regular file (or none) is written: a device, FIFO or directory
/// at `path` is refused (`check_output_file`); a symlink is followed, so the file it names
/// is the one replaced and the link stays.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), BuildError> {
    check_output_file(path)?;
    let resolved = std::fs::canonicalize(path).ok();
    let path = resolved.as_deref().unwrap_or(path);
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
        fitted_on: String::new(),
    };
    (file, report)
}

/// Fits the predictor on given flights (recorded games: `delay_fit::samples_from_bag`) and
/// wraps it as a predictor file saying what it was fitted on.
pub fn fit_predictor_on(rules: &game_model::Rules, samples: Vec<delay_fit::DelaySample>, fresh: Vec<delay_fit::DelaySample>, options: FitOptions, fitted_on: String) -> (PredictorFile, FitReport) {
    let flights = samples.len();
    let report = delay_fit::fit_samples(rules, samples, fresh, 0, options);
    let file = PredictorFile {
        format: PREDICTOR_FORMAT.into(),
        preset: rules.preset,
        rules_fingerprint: rules.fingerprint(),
        predictor: report.predictor.clone(),
        quantile: options.quantile,
        obstacle_feature: options.obstacle_feature,
        coverage_fit: report.coverage_fit,
        coverage_fresh: report.coverage_fresh,
        coverage_fresh_clear: report.coverage_fresh_clear,
        coverage_fresh_obstructed: report.coverage_fresh_obstructed,
        flights,
        seed: 0,
        fitted_on,
    };
    (file, report)
}

/// The cached predictor file for `cfg` (fitted with the default settings when missing).
pub fn cached_predictor(cfg: &LoopConfig) -> Result<PathBuf, BuildError> {
    let set = (&cfg.rules, cfg.control(), cfg.sensing(), cfg.planner_params(), &cfg.nodes.sim_sensor.sensor, &cfg.nodes.arena_estimator.estimator);
    let plant = &cfg.nodes.sim_plant;
    // The vehicle it is fitted on (the point's key is the one it always had).
    let (key, vehicle) = match plant.vehicle_model {
        sim_plant::VehicleModelName::Point => (game_model::rules::fingerprint_of(&set), String::new()),
        v => (game_model::rules::fingerprint_of(&(set, v, &plant.quadrotor)), format!("{}-", v.as_str())),
    };
    let path = cache_dir().join(format!("delay-{}-{vehicle}{key}-n{DEFAULT_FIT_FLIGHTS}.json", cfg.rules.preset));
    if PredictorFile::load(&path, &cfg.rules).is_err() {
        log::info!("fitting the action-delay predictor for the '{}' rules ({} flights)", cfg.rules.preset, 2 * DEFAULT_FIT_FLIGHTS);
        let (file, report) = fit_predictor(cfg, DEFAULT_FIT_FLIGHTS, 1);
        if report.flights_fit == 0 {
            return Err(BuildError::NoFlights { failures: report.failures });
        }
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

/// The nodes of a set whose parameters decide what a decider's predictor is fitted on.
#[derive(Clone, Debug, Default)]
pub struct DeciderPeers {
    pub plant: Option<pipeline::plant::PlantNodeParams>,
    pub planner: Option<pipeline::planner::PlannerNodeParams>,
}

/// Gives a decider's parameters the asset file its policy needs when they name none: the
/// cached one, made first if need be (as `shepherd sim` would use). What `shepherd launch`
/// and `shepherd eval` do before they start a decider.
///
/// `set`: the plant the decider plays against and the planner that flies its decisions,
/// where the set has them: the predictor is fitted on that vehicle model flown by that
/// planner (its `planner` group: the cruise, gains and thresholds).
pub fn provide_decider_assets(p: &mut DeciderNodeParams, set: &DeciderPeers) -> Result<(), BuildError> {
    let mut cfg = LoopConfig::new(pipeline::rules::GameRules::rules(p)?);
    if let Some(plant) = &set.plant {
        cfg.nodes.sim_plant.vehicle_model = plant.vehicle_model;
        cfg.nodes.sim_plant.quadrotor = plant.quadrotor.clone();
    }
    if let Some(planner) = &set.planner {
        cfg.nodes.trajectory_planner.planner = planner.planner.clone();
    }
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
