//! Batches of in-process episodes, run in parallel, and their summary.

use rayon::prelude::*;
use serde::Serialize;
use std::sync::atomic::{AtomicBool, Ordering};

use pipeline::decider::PolicySpec;

use crate::game::{run_episode, EpisodeResult, LoopConfig, LoopError, Trace};

/// One episode's result with its wall time (measured here, outside the cores).
#[derive(Clone, Debug, Serialize)]
pub struct TimedEpisode {
    pub result: EpisodeResult,
    pub wall_s: f64,
}

/// Runs episodes `seeds` in parallel; results in seed order. `progress` is called after
/// each episode.
pub fn run_batch(cfg: &LoopConfig, spec: &PolicySpec, seeds: &[u64], progress: &(dyn Fn() + Sync)) -> Result<Vec<TimedEpisode>, LoopError> {
    run_batch_until(cfg, spec, seeds, progress, &AtomicBool::new(false))
}

/// As [`run_batch`], but once `stop` is set no further episode starts: the result holds the
/// episodes that finished, in seed order.
pub fn run_batch_until(cfg: &LoopConfig, spec: &PolicySpec, seeds: &[u64], progress: &(dyn Fn() + Sync), stop: &AtomicBool) -> Result<Vec<TimedEpisode>, LoopError> {
    let done: Vec<Option<TimedEpisode>> = seeds
        .par_iter()
        .map(|&seed| {
            if stop.load(Ordering::Relaxed) {
                return Ok(None);
            }
            let start = std::time::Instant::now();
            let result = run_episode(cfg, seed, spec, None)?;
            let wall_s = start.elapsed().as_secs_f64();
            progress();
            Ok(Some(TimedEpisode { result, wall_s }))
        })
        .collect::<Result<_, LoopError>>()?;
    Ok(done.into_iter().flatten().collect())
}

/// One episode with its trace, for pictures.
pub fn run_traced(cfg: &LoopConfig, spec: &PolicySpec, seed: u64) -> Result<(EpisodeResult, Trace), LoopError> {
    let mut trace = Trace::default();
    let r = run_episode(cfg, seed, spec, Some(&mut trace))?;
    Ok((r, trace))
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
}

/// Wall-clock figures of a batch (vary run to run).
#[derive(Clone, Debug, Serialize)]
pub struct Timing {
    pub wall_s_total: f64,
    pub wall_s_per_episode: f64,
    /// Simulated seconds per wall second of one episode on one core.
    pub times_real_time: f64,
}

pub fn summarize(eps: &[TimedEpisode]) -> Summary {
    let n = eps.len().max(1) as f64;
    let herded: Vec<u32> = eps.iter().map(|e| e.result.score.herded).collect();
    Summary {
        episodes: eps.len(),
        herded_mean: herded.iter().map(|&h| f64::from(h)).sum::<f64>() / n,
        herded_min: herded.iter().copied().min().unwrap_or(0),
        herded_max: herded.iter().copied().max().unwrap_or(0),
        driven_distance_mean_m: eps.iter().map(|e| e.result.score.driven_distance).sum::<f64>() / n,
        lost_mean: eps.iter().map(|e| f64::from(e.result.score.lost)).sum::<f64>() / n,
        stalled_mean: eps.iter().map(|e| f64::from(e.result.score.stalled)).sum::<f64>() / n,
        collisions_total: eps.iter().map(|e| e.result.score.collisions).sum(),
    }
}

pub fn timing(eps: &[TimedEpisode]) -> Timing {
    let n = eps.len().max(1) as f64;
    let wall: f64 = eps.iter().map(|e| e.wall_s).sum();
    let sim: f64 = eps.iter().map(|e| e.result.sim_time).sum();
    Timing { wall_s_total: wall, wall_s_per_episode: wall / n, times_real_time: if wall > 0.0 { sim / wall } else { f64::INFINITY } }
}
