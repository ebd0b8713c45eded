//! Getting predictors, tables and policies ready, and running batches of episodes.

use anyhow::{Context, Result};
use rayon::prelude::*;
use serde::Serialize;
use std::path::Path;

use game_model::{ActionDelayPredictor, Rules};
use lut_decider::{IdlePolicy, Lut, PaperLutPolicy, Policy, PolicyName, RolloutParams, RolloutPolicy};

use crate::cache;
use crate::closed_loop::{run_episode, EpisodeResult, LoopConfig, Trace};
use crate::delay_fit::{self, FitReport};

/// Flights per side (fit and fresh) of the default delay fit.
pub const DEFAULT_FIT_FLIGHTS: usize = 400;
/// Coverage quantile of the fit.
pub const FIT_QUANTILE: f64 = 0.97;

/// A predictor file: the predictor and how it was obtained.
#[derive(Clone, Debug, Serialize, serde::Deserialize)]
pub struct PredictorFile {
    pub format: String,
    pub preset: game_model::PresetName,
    pub rules_fingerprint: String,
    pub predictor: ActionDelayPredictor,
    pub coverage_fit: f64,
    pub coverage_fresh: f64,
    pub flights: usize,
    pub seed: u64,
}

pub const PREDICTOR_FORMAT: &str = "shepherd-delay-predictor-v1";

pub fn fit_predictor(cfg: &LoopConfig, flights: usize, seed: u64) -> (PredictorFile, FitReport) {
    let report = delay_fit::fit(cfg, flights, seed, FIT_QUANTILE);
    let file = PredictorFile {
        format: PREDICTOR_FORMAT.into(),
        preset: cfg.rules.preset,
        rules_fingerprint: cfg.rules.fingerprint(),
        predictor: report.predictor.clone(),
        coverage_fit: report.coverage_fit,
        coverage_fresh: report.coverage_fresh,
        flights,
        seed,
    };
    (file, report)
}

pub fn load_predictor(path: &Path, rules: &Rules) -> Result<ActionDelayPredictor> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read predictor file {}", path.display()))?;
    let f: PredictorFile = serde_json::from_str(&text).with_context(|| format!("{} is not a predictor file", path.display()))?;
    anyhow::ensure!(f.format == PREDICTOR_FORMAT, "{} has format '{}', expected '{PREDICTOR_FORMAT}'", path.display(), f.format);
    anyhow::ensure!(
        f.rules_fingerprint == rules.fingerprint(),
        "{} was fitted for the '{}' rules (fingerprint {}), not the '{}' rules in use ({}); refit with `shepherd delay fit --preset {}`",
        path.display(),
        f.preset,
        f.rules_fingerprint,
        rules.preset,
        rules.fingerprint(),
        rules.preset
    );
    f.predictor.validate()?;
    Ok(f.predictor)
}

/// The predictor for `cfg`: from `file`, or fitted with the default settings (cached).
pub fn predictor_for(cfg: &LoopConfig, file: Option<&Path>) -> Result<ActionDelayPredictor> {
    if let Some(f) = file {
        return load_predictor(f, &cfg.rules);
    }
    let key = game_model::rules::fingerprint_of(&(&cfg.rules, &cfg.planner, &cfg.sensor, &cfg.estimator));
    let path = cache::path(&format!("delay-{}-{key}-n{DEFAULT_FIT_FLIGHTS}.json", cfg.rules.preset));
    if let Ok(p) = load_predictor(&path, &cfg.rules) {
        return Ok(p);
    }
    log::info!("fitting the action-delay predictor for the '{}' rules ({} flights)", cfg.rules.preset, 2 * DEFAULT_FIT_FLIGHTS);
    let (file, _) = fit_predictor(cfg, DEFAULT_FIT_FLIGHTS, 1);
    write_json(&path, &file).ok();
    Ok(file.predictor)
}

pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, serde_json::to_string_pretty(value)?).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

/// Builds a LUT, reporting progress through `progress` (state cells done).
pub fn build_lut(rules: &Rules, predictor: &ActionDelayPredictor, samples: usize, seed: u64, progress: &(dyn Fn(usize) + Sync)) -> Result<Lut> {
    Ok(Lut::build(rules, predictor, samples, seed, progress)?)
}

/// The LUT for `rules` and `predictor` with `samples` per cell: from `file`, or built
/// (and cached).
pub fn lut_for(rules: &Rules, predictor: &ActionDelayPredictor, samples: usize, seed: u64, file: Option<&Path>, progress: &(dyn Fn(usize) + Sync)) -> Result<Lut> {
    if let Some(f) = file {
        return Ok(Lut::load(f, rules)?);
    }
    let path = cache::path(&format!("lut-{}-{}-{}-M{samples}-s{seed}.json", rules.preset, rules.fingerprint(), predictor.fingerprint()));
    if let Ok(l) = Lut::load(&path, rules) {
        return Ok(l);
    }
    let lut = build_lut(rules, predictor, samples, seed, progress)?;
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).ok();
    }
    lut.save(&path).ok();
    Ok(lut)
}

/// Everything a policy needs, shared by the episodes of a batch.
#[derive(Clone)]
pub enum PolicySpec {
    PaperLut(Lut),
    Rollout { predictor: ActionDelayPredictor, params: RolloutParams },
    Idle,
}

impl PolicySpec {
    pub fn name(&self) -> PolicyName {
        match self {
            PolicySpec::PaperLut(_) => PolicyName::PaperLut,
            PolicySpec::Rollout { .. } => PolicyName::Rollout,
            PolicySpec::Idle => PolicyName::Idle,
        }
    }
    pub fn instantiate(&self, rules: &Rules, seed: u64) -> Box<dyn Policy> {
        match self {
            PolicySpec::PaperLut(lut) => Box::new(PaperLutPolicy::new(lut.clone())),
            PolicySpec::Rollout { predictor, params } => Box::new(RolloutPolicy::new(rules.clone(), predictor.clone(), params.clone(), seed)),
            PolicySpec::Idle => Box::new(IdlePolicy),
        }
    }
}

/// One episode's result with its wall time (measured here, outside the cores).
#[derive(Clone, Debug, Serialize)]
pub struct TimedEpisode {
    pub result: EpisodeResult,
    pub wall_s: f64,
}

/// Runs episodes `seeds` in parallel; results in seed order.
pub fn run_batch(cfg: &LoopConfig, spec: &PolicySpec, seeds: &[u64], progress: &(dyn Fn() + Sync)) -> Vec<TimedEpisode> {
    seeds
        .par_iter()
        .map(|&seed| {
            let mut policy = spec.instantiate(&cfg.rules, seed);
            let start = std::time::Instant::now();
            let result = run_episode(cfg, seed, policy.as_mut(), None);
            let wall_s = start.elapsed().as_secs_f64();
            progress();
            TimedEpisode { result, wall_s }
        })
        .collect()
}

/// One episode with its trace, for pictures.
pub fn run_traced(cfg: &LoopConfig, spec: &PolicySpec, seed: u64) -> (EpisodeResult, Trace) {
    let mut policy = spec.instantiate(&cfg.rules, seed);
    let mut trace = Trace::default();
    let r = run_episode(cfg, seed, policy.as_mut(), Some(&mut trace));
    (r, trace)
}

/// Summary statistics of a batch.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    pub episodes: usize,
    pub herded_mean: f64,
    pub herded_min: u32,
    pub herded_max: u32,
    pub driven_distance_mean_m: f64,
    pub lost_mean: f64,
    pub stalled_mean: f64,
    pub collisions_total: u32,
    pub wall_s_total: f64,
    pub wall_s_per_episode: f64,
    /// Simulated seconds per wall second of one episode on one core.
    pub times_real_time: f64,
}

pub fn summarize(eps: &[TimedEpisode]) -> Summary {
    let n = eps.len().max(1) as f64;
    let herded: Vec<u32> = eps.iter().map(|e| e.result.score.herded).collect();
    let wall: f64 = eps.iter().map(|e| e.wall_s).sum();
    let sim: f64 = eps.iter().map(|e| e.result.sim_time).sum();
    Summary {
        episodes: eps.len(),
        herded_mean: herded.iter().map(|&h| f64::from(h)).sum::<f64>() / n,
        herded_min: herded.iter().copied().min().unwrap_or(0),
        herded_max: herded.iter().copied().max().unwrap_or(0),
        driven_distance_mean_m: eps.iter().map(|e| e.result.score.driven_distance).sum::<f64>() / n,
        lost_mean: eps.iter().map(|e| f64::from(e.result.score.lost)).sum::<f64>() / n,
        stalled_mean: eps.iter().map(|e| f64::from(e.result.score.stalled)).sum::<f64>() / n,
        collisions_total: eps.iter().map(|e| e.result.score.collisions).sum(),
        wall_s_total: wall,
        wall_s_per_episode: wall / n,
        times_real_time: if wall > 0.0 { sim / wall } else { f64::INFINITY },
    }
}
