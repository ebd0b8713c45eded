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
    /// Half-width of the 95 % confidence interval of the mean (Student's t).
    pub herded_ci95: f64,
    pub herded_min: u32,
    pub herded_max: u32,
    pub driven_distance_mean_m: f64,
    pub driven_distance_ci95_m: f64,
    pub lost_mean: f64,
    pub stalled_mean: f64,
    pub collisions_total: u32,
    /// Head blocks and top touches reported accomplished without a true contact, per game.
    pub false_head_reports_mean: f64,
    pub false_top_reports_mean: f64,
    /// Time held for due times per game, s, with its 95 % interval.
    pub hold_s_mean: f64,
    pub hold_s_ci95: f64,
    /// Per accomplished action: predicted and flown delay, s.
    pub predicted_delay_mean_s: f64,
    pub flown_delay_mean_s: f64,
    /// Over every decision on a robot: what the decider believed of it against the truth
    /// (`EstimateStats`, weighted by decisions).
    pub estimate: crate::game::EstimateStats,
}

/// Wall-clock figures of a batch (vary run to run).
#[derive(Clone, Debug, Serialize)]
pub struct Timing {
    pub wall_s_total: f64,
    pub wall_s_per_episode: f64,
    /// Simulated seconds per wall second of one episode on one core.
    pub times_real_time: f64,
}

/// The 0.975 quantile of Student's t with `df` degrees of freedom (table to 30, then the
/// Cornish-Fisher expansion, within 1e-3 of the exact value).
pub fn t975(df: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    match df {
        0 => f64::INFINITY,
        1..=30 => T[df - 1],
        _ => {
            let (z, v) = (1.959_964_f64, df as f64);
            z + (z.powi(3) + z) / (4.0 * v) + (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / (96.0 * v * v)
        }
    }
}

/// Mean and the half-width of its 95 % confidence interval (0 for fewer than two values).
pub fn mean_ci95(v: &[f64]) -> (f64, f64) {
    let n = v.len();
    if n == 0 {
        return (0.0, 0.0);
    }
    let mean = v.iter().sum::<f64>() / n as f64;
    if n < 2 {
        return (mean, 0.0);
    }
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    (mean, t975(n - 1) * (var / n as f64).sqrt())
}

pub fn summarize(eps: &[TimedEpisode]) -> Summary {
    let n = eps.len().max(1) as f64;
    let herded: Vec<u32> = eps.iter().map(|e| e.result.score.herded).collect();
    let (herded_mean, herded_ci95) = mean_ci95(&herded.iter().map(|&h| f64::from(h)).collect::<Vec<_>>());
    let (driven_distance_mean_m, driven_distance_ci95_m) = mean_ci95(&eps.iter().map(|e| e.result.score.driven_distance).collect::<Vec<_>>());
    let (hold_s_mean, hold_s_ci95) = mean_ci95(&eps.iter().map(|e| e.result.action_stats.hold_s).collect::<Vec<_>>());
    let accomplished = (eps.iter().map(|e| e.result.accomplished).sum::<u32>()).max(1) as f64;
    Summary {
        episodes: eps.len(),
        herded_mean,
        herded_ci95,
        herded_min: herded.iter().copied().min().unwrap_or(0),
        herded_max: herded.iter().copied().max().unwrap_or(0),
        driven_distance_mean_m,
        driven_distance_ci95_m,
        lost_mean: eps.iter().map(|e| f64::from(e.result.score.lost)).sum::<f64>() / n,
        stalled_mean: eps.iter().map(|e| f64::from(e.result.score.stalled)).sum::<f64>() / n,
        collisions_total: eps.iter().map(|e| e.result.score.collisions).sum(),
        false_head_reports_mean: eps.iter().map(|e| f64::from(e.result.action_stats.false_head_reports)).sum::<f64>() / n,
        false_top_reports_mean: eps.iter().map(|e| f64::from(e.result.action_stats.false_top_reports)).sum::<f64>() / n,
        hold_s_mean,
        hold_s_ci95,
        predicted_delay_mean_s: eps.iter().map(|e| e.result.action_stats.predicted_delay_s).sum::<f64>() / accomplished,
        flown_delay_mean_s: eps.iter().map(|e| e.result.action_stats.flown_delay_s).sum::<f64>() / accomplished,
        estimate: crate::game::EstimateStats::pooled(eps.iter().map(|e| &e.result.estimate_stats)),
    }
}

pub fn timing(eps: &[TimedEpisode]) -> Timing {
    let n = eps.len().max(1) as f64;
    let wall: f64 = eps.iter().map(|e| e.wall_s).sum();
    let sim: f64 = eps.iter().map(|e| e.result.sim_time).sum();
    Timing { wall_s_total: wall, wall_s_per_episode: wall / n, times_real_time: if wall > 0.0 { sim / wall } else { f64::INFINITY } }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn confidence_interval_of_known_samples() {
        // Five values 1..5: mean 3, s = 1.5811, t(4) = 2.776: half-width 1.963.
        let (m, h) = mean_ci95(&[1.0, 2.0, 3.0, 4.0, 5.0]);
        assert!((m - 3.0).abs() < 1e-12 && (h - 1.963).abs() < 1e-3, "{m} {h}");
        // t quantiles from tables: df 60 -> 2.000, df 99 -> 1.984, df 120 -> 1.980.
        for (df, t) in [(60, 2.000), (99, 1.984), (120, 1.980)] {
            assert!((t975(df) - t).abs() < 1e-3, "df {df}: {}", t975(df));
        }
        assert_eq!(mean_ci95(&[4.0]), (4.0, 0.0));
    }
}
