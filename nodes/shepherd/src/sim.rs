//! `shepherd sim`: games of the node set in one process (the harness), with a table or a
//! JSON report, and trajectory pictures.

use anyhow::Result;
use serde::Serialize;
use std::sync::atomic::{AtomicBool, Ordering};

use game_model::PresetName;
use policies::{LutAxes, PolicyName, PolicyOptions};
use pipeline::decider::PolicySpec;
use sim_harness::batch::{self, Summary, TimedEpisode};
use sim_harness::{assets, plot, LoopConfig};

use crate::cli::SimArgs;
use crate::ui::progress;

/// One episode, as `--json` reports it.
#[derive(Serialize)]
pub struct EpisodeReport {
    pub seed: u64,
    pub herded: u32,
    pub driven_distance_m: f64,
    pub lost: u32,
    pub stalled: u32,
    pub collisions: u32,
    /// The drone's smallest horizontal gap to an obstacle robot below its pole's top, m
    /// (negative: a collision); absent in a game without obstacle robots.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_obstacle_clearance_m: Option<f64>,
    /// Times the policy was asked.
    pub decisions: u32,
    pub head_actions: u32,
    pub top_actions: u32,
    pub failed_actions: u32,
    /// False reports, holds and delays of the game's actions.
    pub action_stats: sim_harness::actions::ActionStats,
    /// The decider's estimates of its targets against the truth.
    pub estimate_stats: sim_harness::game::EstimateStats,
    /// The estimator's tracks against the robots in the arena (MOTA, IDF1, switches, RMSE).
    pub tracking: sim_harness::tracking::TrackerMetrics,
    pub sim_time_s: f64,
    /// Final true state of every robot: x, y, heading, status code.
    pub final_robots: Vec<[f64; 4]>,
}

#[derive(Serialize)]
pub struct TimingReport {
    pub wall_s: f64,
    pub wall_s_per_episode: f64,
    pub times_real_time: f64,
    pub threads: usize,
}

/// What `--json` prints.
#[derive(Serialize)]
pub struct SimReport {
    pub preset: PresetName,
    pub execution: sim_harness::Execution,
    /// The rules that differ from the preset's (from --rules and --set).
    pub rules_changed: Vec<String>,
    pub rules_fingerprint: String,
    pub policy: PolicyName,
    /// The plant's vehicle model and the planner's cruise.
    pub vehicle: sim_plant::VehicleModelName,
    pub cruise: trajectory_planner::CruiseMode,
    /// The sensing (the sensor node's `sensor_model`).
    pub sensor: game_model::SensorModel,
    pub episodes: Vec<EpisodeReport>,
    pub summary: Summary,
    /// Stopped by SIGINT: `episodes` holds those that finished.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub interrupted: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub timing: Option<TimingReport>,
}

impl From<&TimedEpisode> for EpisodeReport {
    fn from(e: &TimedEpisode) -> Self {
        let r = &e.result;
        EpisodeReport {
            seed: r.seed,
            herded: r.score.herded,
            driven_distance_m: r.score.driven_distance,
            lost: r.score.lost,
            stalled: r.score.stalled,
            collisions: r.score.collisions,
            min_obstacle_clearance_m: r.score.min_obstacle_clearance,
            decisions: r.decisions,
            head_actions: r.head_actions,
            top_actions: r.top_actions,
            failed_actions: r.failed,
            action_stats: r.action_stats,
            estimate_stats: r.estimate_stats,
            tracking: r.tracking,
            sim_time_s: r.sim_time,
            final_robots: r.final_robots.clone(),
        }
    }
}

/// The policy the arguments name, through the registry, with its predictor and table
/// fitted, built or loaded.
fn policy_spec(a: &SimArgs, cfg: &LoopConfig, quiet: bool) -> Result<PolicySpec> {
    let building = a.policy == PolicyName::PaperLut && a.lut.is_none();
    let pb = progress(quiet || !building, LutAxes::table_i(&cfg.rules).state_cells() as u64, "LUT cells");
    let inc = |n: usize| pb.inc(n as u64);
    let assets = assets::CachedAssets {
        delay: a.common.delay.as_deref(),
        lut: a.lut.as_deref(),
        dqn: a.dqn.as_deref(),
        lut_seed: a.lut_seed.unwrap_or(1),
        sampling: a.sampling.unwrap_or_default(),
        progress: &inc,
        ..assets::CachedAssets::cached(cfg, a.samples.unwrap_or(1200))
    };
    let options = PolicyOptions { turning: a.turning.unwrap_or_default(), rollout: cfg.nodes.decider.rollout.clone() };
    let spec = PolicySpec::load(a.policy, &options, &assets);
    pb.finish_and_clear();
    Ok(spec?)
}

/// Set by SIGINT: no further episode starts (the ones in progress finish and are reported).
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// The first SIGINT lets the episodes in progress finish; a second one ends the process at
/// once with 130, as a shell expects of Ctrl-C (a long episode need not be waited for).
extern "C" fn on_sigint(_: libc::c_int) {
    if INTERRUPTED.swap(true, Ordering::Relaxed) {
        // SAFETY: _exit is async-signal-safe.
        unsafe { libc::_exit(130) };
    }
}

/// Options that shape a policy the arguments do not run are refused, not ignored.
fn check_policy_options(a: &SimArgs) -> Result<()> {
    let lut_options = [("--lut", a.lut.is_some()), ("--samples", a.samples.is_some()), ("--lut-seed", a.lut_seed.is_some()), ("--sampling", a.sampling.is_some()), ("--turning", a.turning.is_some())];
    if a.policy != PolicyName::Dqn && a.dqn.is_some() {
        anyhow::bail!("--dqn gives the dqn policy its weights; --policy {} does not use them", a.policy);
    }
    if a.policy == PolicyName::Dqn && a.common.delay.is_some() {
        anyhow::bail!("--delay: the dqn policy uses the predictor it was trained with (in its weights file)");
    }
    if a.policy != PolicyName::PaperLut {
        if let Some((name, _)) = lut_options.iter().find(|(_, given)| *given) {
            anyhow::bail!("{name} shapes the paper-lut policy's table; --policy {} does not use one", a.policy);
        }
    }
    if a.policy == PolicyName::Idle && a.common.delay.is_some() {
        anyhow::bail!("--delay is the action-delay predictor of a policy that acts; --policy idle never does");
    }
    if a.policy == PolicyName::PaperLut && a.lut.is_some() && (a.samples.is_some() || a.lut_seed.is_some() || a.sampling.is_some() || a.common.delay.is_some()) {
        anyhow::bail!("--samples, --lut-seed, --sampling and --delay say how to build a table; with --lut FILE the table is read, not built");
    }
    Ok(())
}

pub fn run(a: SimArgs, quiet: bool) -> Result<()> {
    check_policy_options(&a)?;
    if let Some(dir) = &a.plot {
        std::fs::create_dir_all(dir).map_err(|e| anyhow::anyhow!("cannot create the picture directory {}: {e}", dir.display()))?;
    }
    let cfg = a.common.tune.config(a.common.rules.rules()?)?.with_execution(a.execution);
    let spec = policy_spec(&a, &cfg, quiet || a.json)?;
    let seeds: Vec<u64> = (0..a.episodes as u64).map(|k| a.seed.wrapping_add(k)).collect();
    let pb = progress(quiet || a.json, seeds.len() as u64, "episodes");
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, on_sigint as *const () as libc::sighandler_t);
    }
    let start = std::time::Instant::now();
    let eps = batch::run_batch_until(&cfg, &spec, &seeds, &|| pb.inc(1), &INTERRUPTED);
    let wall = start.elapsed().as_secs_f64();
    pb.finish_and_clear();
    let eps = eps?;
    let interrupted = INTERRUPTED.load(Ordering::Relaxed) && eps.len() < seeds.len();
    if interrupted {
        eprintln!("interrupted: {} of {} episodes finished", eps.len(), seeds.len());
    }
    report(&a, &cfg, &spec, &seeds, &eps, wall, interrupted)?;
    if interrupted {
        std::process::exit(130);
    }
    Ok(())
}

fn report(a: &SimArgs, cfg: &LoopConfig, spec: &PolicySpec, seeds: &[u64], eps: &[TimedEpisode], wall: f64, interrupted: bool) -> Result<()> {
    let summary = batch::summarize(eps);
    let timing = batch::timing(eps);
    if let Some(dir) = &a.plot {
        for &seed in seeds.iter().take(10).filter(|s| eps.iter().any(|e| e.result.seed == **s)) {
            let (_, trace) = batch::run_traced(cfg, spec, seed)?;
            let stem = format!("{}-{}-seed{seed}", a.common.rules.preset, spec.name());
            plot::trajectories(dir, &stem, &trace, cfg.rules.arena.size, &format!("{} rules, {}, seed {seed}", cfg.rules.describe(), spec.name()))?;
        }
        if !a.json {
            println!("pictures in {}", dir.display());
        }
    }
    if a.json {
        let report = SimReport {
            preset: a.common.rules.preset,
            execution: cfg.execution,
            rules_changed: cfg.rules.changes(),
            rules_fingerprint: cfg.rules.fingerprint(),
            policy: spec.name(),
            vehicle: cfg.nodes.sim_plant.vehicle_model,
            cruise: cfg.planner_params().cruise,
            sensor: cfg.nodes.sim_sensor.sensor_model,
            episodes: eps.iter().map(EpisodeReport::from).collect(),
            summary,
            interrupted,
            timing: a.timing.then(|| TimingReport { wall_s: wall, wall_s_per_episode: timing.wall_s_per_episode, times_real_time: timing.times_real_time, threads: rayon::current_num_threads() }),
        };
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    print_table(eps);
    println!(
        "\n{} rules, policy {}, {} vehicle, {} cruise, {} sensor, {} execution: {} episode(s)\n  herded n_sum  mean {:.2} ± {:.2} (95 % CI)  min {}  max {}\n  driven d_sum  mean {:.1} ± {:.1} m (ideal 100 m)\n  lost {:.2}  stalled {:.2} per episode;  obstacle collisions {}{}\n  per game: held {:.1} s for due times, false reports {:.2} head / {:.2} top;  per action: predicted {:.2} s, flown {:.2} s\n  wall {:.2} s on {} threads;  one episode {:.3} s = {:.0}x real time",
        cfg.rules.describe(),
        spec.name(),
        cfg.nodes.sim_plant.vehicle_model.as_str(),
        cfg.planner_params().cruise.as_str(),
        cfg.nodes.sim_sensor.sensor_model,
        cfg.execution,
        summary.episodes,
        summary.herded_mean,
        summary.herded_ci95,
        summary.herded_min,
        summary.herded_max,
        summary.driven_distance_mean_m,
        summary.driven_distance_ci95_m,
        summary.lost_mean,
        summary.stalled_mean,
        summary.collisions_total,
        eps.iter().filter_map(|e| e.result.score.min_obstacle_clearance).reduce(f64::min).map(|c| format!(", closest {c:.2} m")).unwrap_or_default(),
        summary.hold_s_mean,
        summary.false_head_reports_mean,
        summary.false_top_reports_mean,
        summary.predicted_delay_mean_s,
        summary.flown_delay_mean_s,
        wall,
        rayon::current_num_threads(),
        timing.wall_s_per_episode,
        timing.times_real_time
    );
    if cfg.execution == sim_harness::Execution::ClosedLoop {
        let t = sim_harness::tracking::pooled(eps.iter().map(|e| &e.result.tracking));
        println!(
            "  tracking (within {:.1} m, every sensor step): MOTA {:.3}  IDF1 {:.3}  id switches {:.1} per game  misses {:.1} %  false tracks {:.1} %  position RMSE {:.3} m",
            t.threshold_m,
            t.mota,
            t.idf1,
            t.id_switches as f64 / eps.len().max(1) as f64,
            100.0 * t.misses as f64 / t.ground_truth.max(1) as f64,
            100.0 * t.false_positives as f64 / t.ground_truth.max(1) as f64,
            t.position_rmse_m
        );
    }
    Ok(())
}

fn print_table(eps: &[TimedEpisode]) {
    println!("{:>6} {:>7} {:>5} {:>8} {:>10} {:>11} {:>6} {:>5} {:>7} {:>8}", "seed", "herded", "lost", "stalled", "d_sum(m)", "collisions", "head", "top", "failed", "wall(s)");
    for e in eps {
        let r = &e.result;
        println!(
            "{:>6} {:>7} {:>5} {:>8} {:>10.1} {:>11} {:>6} {:>5} {:>7} {:>8.3}",
            r.seed, r.score.herded, r.score.lost, r.score.stalled, r.score.driven_distance, r.score.collisions, r.head_actions, r.top_actions, r.failed, e.wall_s
        );
    }
}
