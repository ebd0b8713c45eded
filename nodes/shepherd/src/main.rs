//! `shepherd`: headless closed-loop games, LUT build and sweep, action-delay fit.

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;
use std::path::PathBuf;
use std::time::Instant;

use game_model::PresetName;
use lut_decider::{LutAxes, PolicyName, RolloutParams};
use shepherd::experiments::{self, PolicySpec, TimedEpisode};
use shepherd::{plot, LoopConfig};

/// Onboard autonomy for IARC Mission 7's shepherd game: the LUT decision and three-phase
/// control scheme of Zhu et al. (IEEE TNNLS 2018), simulated headless in one process.
#[derive(Parser)]
#[command(name = "shepherd", version, propagate_version = true)]
struct Cli {
    /// More log output (-v info, -vv debug).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    /// Only errors; no progress bars.
    #[arg(short, long, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run 600 s games of the full closed loop (plant, sensor, estimator, decider,
    /// planner) in process, and print each episode's score and a summary.
    Sim(SimArgs),
    /// Build the reward lookup table, or sweep its sample count (paper Fig. 7(c)).
    #[command(subcommand)]
    Lut(LutCommand),
    /// Fit the action-delay predictor by flying the planner and drone model.
    #[command(subcommand)]
    Delay(DelayCommand),
    /// Start the ROS 2 node set of a launch file (each node its own process) and report the
    /// game's score when it ends.
    Launch(LaunchArgs),
    /// Get, set or list a running node's parameters (like `ros2 param`).
    #[command(subcommand)]
    Param(ParamCommand),
    /// Evaluate a recorded game from its bag: score, herd times, decision timeline, the
    /// action-delay predictor's error; offline replays of a decider policy.
    Eval(EvalArgs),
    /// Replay a bag onto the DDS graph, like `ros2 bag play`.
    Play(PlayArgs),
    /// Bag maintenance.
    #[command(subcommand)]
    Bag(BagCommand),
}

#[derive(Args)]
struct ParamOpts {
    /// Request format: fastdds (rmw_fastrtps) or cyclone (rmw_cyclonedds).
    #[arg(long, value_enum, default_value = "fastdds")]
    mapping: shepherd::param_tool::Mapping,
    /// Seconds to wait for the node's reply.
    #[arg(long, default_value_t = 5.0)]
    timeout: f64,
}

#[derive(Args)]
struct EvalArgs {
    /// Bag directory (or its .mcap file).
    bag: PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
    /// Draw trajectories.{png,svg} and timeline.{png,svg} into DIR.
    #[arg(long, value_name = "DIR")]
    plot: Option<PathBuf>,
    /// Replay the recorded arena states through this decider policy offline and report
    /// where its choices differ from the recorded ones.
    #[arg(long)]
    policy: Option<PolicyName>,
    /// LUT file for --policy paper-lut (default: build or take from the cache).
    #[arg(long, value_name = "FILE")]
    lut: Option<PathBuf>,
    /// Replay the recorded inputs (detections, odometry, planner reports) through the
    /// estimator and decider cores with the recorded parameters, and check that they make
    /// exactly the recorded decisions.
    #[arg(long)]
    reproduce: bool,
}

#[derive(Args)]
struct PlayArgs {
    /// Bag directory (or its .mcap file).
    bag: PathBuf,
    /// Playback speed factor.
    #[arg(long, default_value_t = 1.0)]
    rate: f64,
    /// Publish /clock from the bag's time at HZ (default 40 Hz when given without a value).
    #[arg(long, value_name = "HZ", num_args = 0..=1, default_missing_value = "40")]
    clock: Option<f64>,
    /// Play only these topics.
    #[arg(long, num_args = 1..)]
    topics: Vec<String>,
    /// Start this many seconds into the bag.
    #[arg(long, default_value_t = 0.0, value_name = "S")]
    start_offset: f64,
    /// Play only this many seconds of the bag (from the start offset).
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Play again from the start when done (until Ctrl-C).
    #[arg(long = "loop")]
    loop_: bool,
    /// Wait this long for subscribers to match before playing, s.
    #[arg(long, default_value_t = 1.0, value_name = "S")]
    wait_for_subscribers: f64,
}

#[derive(Subcommand)]
enum BagCommand {
    /// Rebuild a bag whose recorder was killed (or whose file is damaged): every readable
    /// message goes into a complete MCAP file with a new metadata.yaml.
    Recover { bag: PathBuf },
    /// Topics, counts, time span and damage of a bag.
    Info { bag: PathBuf },
    /// Benchmark the recorder: its storage path against a bare mcap writer, and a
    /// bag_recorder process over DDS at rising message rates (run it in a network namespace).
    Bench {
        /// Messages for the storage comparison.
        #[arg(long, default_value_t = 500_000)]
        messages: usize,
        /// Bytes per message (serialized, with the 4-byte CDR header).
        #[arg(long, default_value_t = 100)]
        size: usize,
        /// Messages per DDS run.
        #[arg(long, default_value_t = 200_000)]
        dds_messages: usize,
        /// Target publish rates for the DDS runs, msg/s.
        #[arg(long, value_delimiter = ',', default_value = "20000,50000,100000,200000,250000,300000")]
        rates: Vec<f64>,
        /// Skip the DDS runs.
        #[arg(long)]
        no_dds: bool,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Subcommand)]
enum ParamCommand {
    /// Print a parameter's value.
    Get {
        node: String,
        name: String,
        #[command(flatten)]
        opts: ParamOpts,
    },
    /// Set a parameter (VALUE is YAML: 0.5, true, text).
    Set {
        node: String,
        name: String,
        value: String,
        #[command(flatten)]
        opts: ParamOpts,
    },
    /// List a node's parameters.
    List {
        node: String,
        #[command(flatten)]
        opts: ParamOpts,
    },
}

#[derive(Args)]
struct LaunchArgs {
    /// Launch file (ROS 2 YAML launch format), e.g. launch_configs/sim.yaml.
    file: PathBuf,
    /// Set a launch argument: NAME:=VALUE (repeatable).
    #[arg(long = "arg", value_name = "NAME:=VALUE")]
    args: Vec<String>,
    /// Print the outcome as one JSON object.
    #[arg(long)]
    json: bool,
    /// Give up after this many seconds of wall time.
    #[arg(long)]
    timeout: Option<f64>,
    /// Forward only warnings and errors from the nodes.
    #[arg(long)]
    quiet_nodes: bool,
    /// Do not record the game.
    #[arg(long)]
    no_record: bool,
    /// Where recorded bags go.
    #[arg(long, value_name = "DIR", default_value = "bags")]
    bag_dir: PathBuf,
}

#[derive(Args, Clone)]
struct Common {
    /// Rule preset: `paper` (the paper's simulation) or `iarc` (the ground-robot firmware).
    #[arg(long, default_value = "paper")]
    preset: PresetName,
    /// Action-delay predictor file from `shepherd delay fit`; without it, the predictor is
    /// fitted once and cached.
    #[arg(long, value_name = "FILE")]
    delay: Option<PathBuf>,
}

#[derive(Args)]
struct SimArgs {
    #[command(flatten)]
    common: Common,
    /// Decision policy: `paper-lut` (the paper's greedy LUT policy), `rollout` (ours), or
    /// `idle` (the drone never acts: a baseline).
    #[arg(long, default_value = "rollout")]
    policy: PolicyName,
    /// Number of episodes; episode k uses seed S + k.
    #[arg(long, default_value_t = 1)]
    episodes: u64,
    /// Seed of the first episode.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Print one JSON object instead of tables.
    #[arg(long)]
    json: bool,
    /// With --json, also report wall-clock timing (which makes the output vary run to run).
    #[arg(long)]
    timing: bool,
    /// Write trajectory pictures (PNG and SVG, like the paper's Fig. 7(a)(b)) to DIR.
    #[arg(long, value_name = "DIR")]
    plot: Option<PathBuf>,
    /// LUT file from `shepherd lut build` (paper-lut); without it, built and cached.
    #[arg(long, value_name = "FILE")]
    lut: Option<PathBuf>,
    /// Samples per LUT cell M when the LUT is built here.
    #[arg(long, default_value_t = 1200)]
    samples: usize,
    /// Seed of the LUT build.
    #[arg(long, default_value_t = 1)]
    lut_seed: u64,
}

#[derive(Subcommand)]
enum LutCommand {
    /// Build the LUT (Algorithm 2) and write it to a file.
    Build {
        #[command(flatten)]
        common: Common,
        /// Samples per cell M (eq. 20).
        #[arg(long, default_value_t = 1200)]
        samples: usize,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long, value_name = "FILE")]
        out: PathBuf,
    },
    /// n_sum and d_sum of the paper's LUT policy against M (paper Fig. 7(c)), and how often
    /// each table's greedy operation agrees with the largest-M table's (eq. 23).
    Sweep {
        #[command(flatten)]
        common: Common,
        #[arg(long, default_value_t = 60)]
        from: usize,
        #[arg(long, default_value_t = 1200)]
        to: usize,
        #[arg(long, default_value_t = 60)]
        step: usize,
        /// Episodes per M (the paper uses 5).
        #[arg(long, default_value_t = 5)]
        episodes: u64,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Directory for the table (JSON, CSV) and the picture (PNG, SVG).
        #[arg(long, value_name = "DIR", default_value = "sweep")]
        out: PathBuf,
    },
}

#[derive(Subcommand)]
enum DelayCommand {
    /// Fit t_a(d) = t_cr(d) + t_tr + t_ap (eqs. 24-25) and write its parameters.
    Fit {
        #[arg(long, default_value = "paper")]
        preset: PresetName,
        /// Flights for the fit, and as many fresh ones to check it.
        #[arg(long, default_value_t = experiments::DEFAULT_FIT_FLIGHTS)]
        flights: usize,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long, value_name = "FILE")]
        out: PathBuf,
    },
}

fn progress(quiet: bool, len: u64, what: &str) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(len);
    pb.set_style(ProgressStyle::with_template("{msg:>14} [{bar:40}] {pos}/{len} {elapsed_precise} eta {eta}").expect("valid template").progress_chars("=> "));
    pb.set_message(what.to_string());
    pb
}

fn main() {
    let cli = Cli::parse();
    let level = if cli.quiet {
        log::LevelFilter::Error
    } else {
        match cli.verbose {
            0 => log::LevelFilter::Warn,
            1 => log::LevelFilter::Info,
            _ => log::LevelFilter::Debug,
        }
    };
    // The DDS stack's warnings (distribution names, unmatched GUIDs) are noise for users.
    env_logger::Builder::new().filter_level(level).filter_module("ros2_client", log::LevelFilter::Error).filter_module("rustdds", log::LevelFilter::Error).format_timestamp(None).init();
    if let Err(e) = run(cli) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run(cli: Cli) -> Result<()> {
    let quiet = cli.quiet;
    match cli.command {
        Command::Sim(a) => sim(a, quiet),
        Command::Lut(LutCommand::Build { common, samples, seed, out }) => lut_build(common, samples, seed, out, quiet),
        Command::Lut(LutCommand::Sweep { common, from, to, step, episodes, seed, out }) => lut_sweep(common, from, to, step, episodes, seed, out, quiet),
        Command::Delay(DelayCommand::Fit { preset, flights, seed, out }) => delay_fit(preset, flights, seed, out),
        Command::Launch(a) => launch(a),
        Command::Param(p) => param(p),
        Command::Eval(a) => eval(a),
        Command::Play(a) => play(a),
        Command::Bag(BagCommand::Recover { bag }) => bag_recover(&bag),
        Command::Bag(BagCommand::Info { bag }) => bag_info(&bag),
        Command::Bag(BagCommand::Bench { messages, size, dds_messages, rates, no_dds, json }) => bag_bench(messages, size, dds_messages, &rates, no_dds, json),
    }
}

fn lut_with_progress(cfg: &LoopConfig, predictor: &game_model::ActionDelayPredictor, samples: usize, seed: u64, file: Option<&std::path::Path>, quiet: bool) -> Result<lut_decider::Lut> {
    let cells = LutAxes::table_i(&cfg.rules).state_cells();
    let pb = progress(quiet, cells as u64, "LUT cells");
    let lut = experiments::lut_for(&cfg.rules, predictor, samples, seed, file, &|n| pb.inc(n as u64));
    pb.finish_and_clear();
    lut
}

fn policy_spec(a: &SimArgs, cfg: &LoopConfig, quiet: bool) -> Result<PolicySpec> {
    if a.policy == PolicyName::Idle {
        return Ok(PolicySpec::Idle);
    }
    let predictor = experiments::predictor_for(cfg, a.common.delay.as_deref())?;
    Ok(match a.policy {
        PolicyName::PaperLut => PolicySpec::PaperLut(lut_with_progress(cfg, &predictor, a.samples, a.lut_seed, a.lut.as_deref(), quiet)?),
        PolicyName::Rollout => PolicySpec::Rollout { predictor, params: RolloutParams::default() },
        PolicyName::Idle => PolicySpec::Idle,
    })
}

fn sim(a: SimArgs, quiet: bool) -> Result<()> {
    anyhow::ensure!(a.episodes >= 1, "--episodes must be at least 1");
    anyhow::ensure!(a.samples >= 1, "--samples must be at least 1");
    let cfg = LoopConfig::new(a.common.preset.rules());
    let spec = policy_spec(&a, &cfg, quiet || a.json)?;
    let seeds: Vec<u64> = (0..a.episodes).map(|k| a.seed + k).collect();
    let pb = progress(quiet || a.json, seeds.len() as u64, "episodes");
    let start = Instant::now();
    let eps = experiments::run_batch(&cfg, &spec, &seeds, &|| pb.inc(1));
    let wall = start.elapsed().as_secs_f64();
    pb.finish_and_clear();
    let summary = experiments::summarize(&eps);
    if let Some(dir) = &a.plot {
        for &seed in seeds.iter().take(10) {
            let (_, trace) = experiments::run_traced(&cfg, &spec, seed);
            let stem = format!("{}-{}-seed{seed}", a.common.preset, spec.name());
            plot::trajectories(dir, &stem, &trace, cfg.rules.arena.size, &format!("{} rules, {}, seed {seed}", a.common.preset, spec.name()))?;
        }
        if !a.json {
            println!("pictures in {}", dir.display());
        }
    }
    if a.json {
        let episodes: Vec<_> = eps
            .iter()
            .map(|e| {
                let r = &e.result;
                json!({
                    "seed": r.seed,
                    "herded": r.score.herded,
                    "driven_distance_m": r.score.driven_distance,
                    "lost": r.score.lost,
                    "stalled": r.score.stalled,
                    "collisions": r.score.collisions,
                    "decisions": r.decisions,
                    "head_actions": r.head_actions,
                    "top_actions": r.top_actions,
                    "failed_actions": r.failed,
                    "sim_time_s": r.sim_time,
                    "final_robots": r.final_robots,
                })
            })
            .collect();
        let mut out = json!({
            "preset": a.common.preset,
            "policy": spec.name(),
            "episodes": episodes,
            "summary": {
                "episodes": summary.episodes,
                "herded_mean": summary.herded_mean,
                "herded_min": summary.herded_min,
                "herded_max": summary.herded_max,
                "driven_distance_mean_m": summary.driven_distance_mean_m,
                "lost_mean": summary.lost_mean,
                "stalled_mean": summary.stalled_mean,
                "collisions_total": summary.collisions_total,
            }
        });
        if a.timing {
            out["timing"] = json!({
                "wall_s": wall,
                "wall_s_per_episode": summary.wall_s_per_episode,
                "times_real_time": summary.times_real_time,
                "threads": rayon::current_num_threads(),
            });
        }
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    print_table(&eps);
    println!(
        "\n{} rules, policy {}: {} episode(s)\n  herded n_sum  mean {:.2}  min {}  max {}\n  driven d_sum  mean {:.1} m (ideal 100 m)\n  lost {:.2}  stalled {:.2} per episode;  obstacle collisions {}\n  wall {:.2} s on {} threads;  one episode {:.3} s = {:.0}x real time",
        a.common.preset,
        spec.name(),
        summary.episodes,
        summary.herded_mean,
        summary.herded_min,
        summary.herded_max,
        summary.driven_distance_mean_m,
        summary.lost_mean,
        summary.stalled_mean,
        summary.collisions_total,
        wall,
        rayon::current_num_threads(),
        summary.wall_s_per_episode,
        summary.times_real_time
    );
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

fn lut_build(common: Common, samples: usize, seed: u64, out: PathBuf, quiet: bool) -> Result<()> {
    anyhow::ensure!(samples >= 1, "--samples must be at least 1");
    let cfg = LoopConfig::new(common.preset.rules());
    let predictor = experiments::predictor_for(&cfg, common.delay.as_deref())?;
    let cells = LutAxes::table_i(&cfg.rules).state_cells();
    let pb = progress(quiet, cells as u64, "LUT cells");
    let start = Instant::now();
    let lut = experiments::build_lut(&cfg.rules, &predictor, samples, seed, &|n| pb.inc(n as u64))?;
    let secs = start.elapsed().as_secs_f64();
    pb.finish_and_clear();
    lut.save(&out)?;
    let total = (lut.meta.axes.cells() * samples) as f64;
    println!(
        "wrote {} ({} rules, M = {samples}, {} cells): built in {secs:.2} s on {} threads, {:.2} M samples/s",
        out.display(),
        common.preset,
        lut.meta.axes.cells(),
        rayon::current_num_threads(),
        total / secs / 1e6
    );
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn lut_sweep(common: Common, from: usize, to: usize, step: usize, episodes: u64, seed: u64, out: PathBuf, quiet: bool) -> Result<()> {
    anyhow::ensure!(from >= 1 && step >= 1 && to >= from, "need 1 <= --from <= --to and --step >= 1");
    anyhow::ensure!(episodes >= 1, "--episodes must be at least 1");
    let cfg = LoopConfig::new(common.preset.rules());
    let predictor = experiments::predictor_for(&cfg, common.delay.as_deref())?;
    let ms: Vec<usize> = (from..=to).step_by(step).collect();
    let pb = progress(quiet, ms.len() as u64, "M values");
    let seeds: Vec<u64> = (0..episodes).map(|k| seed + k).collect();
    let mut rows = Vec::new();
    let reference = experiments::build_lut(&cfg.rules, &predictor, *ms.last().expect("at least one M"), 1, &|_| {})?;
    for &m in &ms {
        let lut = experiments::build_lut(&cfg.rules, &predictor, m, 1, &|_| {})?;
        let argmax_agreement = lut.argmax_agreement(&reference);
        let eps = experiments::run_batch(&cfg, &PolicySpec::PaperLut(lut), &seeds, &|| {});
        let s = experiments::summarize(&eps);
        rows.push(plot::SweepRow { samples: m, herded_mean: s.herded_mean, driven_distance_mean_m: s.driven_distance_mean_m, argmax_agreement });
        pb.inc(1);
    }
    pb.finish_and_clear();
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let mut csv = String::from("samples_per_cell,herded_mean,driven_distance_mean_m,argmax_agreement\n");
    println!("{:>6} {:>8} {:>10} {:>10}", "M", "n_sum", "d_sum(m)", "agreement");
    for r in &rows {
        println!("{:>6} {:>8.2} {:>10.1} {:>10.3}", r.samples, r.herded_mean, r.driven_distance_mean_m, r.argmax_agreement);
        csv.push_str(&format!("{},{},{},{}\n", r.samples, r.herded_mean, r.driven_distance_mean_m, r.argmax_agreement));
    }
    let stem = format!("lut-sweep-{}", common.preset);
    std::fs::write(out.join(format!("{stem}.csv")), csv)?;
    experiments::write_json(&out.join(format!("{stem}.json")), &rows)?;
    plot::sweep(&out, &stem, &rows, &format!("paper-lut, {} rules, {episodes} episodes per M", common.preset))?;
    println!("table and picture in {}", out.display());
    Ok(())
}

fn delay_fit(preset: PresetName, flights: usize, seed: u64, out: PathBuf) -> Result<()> {
    anyhow::ensure!(flights >= 10, "--flights must be at least 10");
    let cfg = LoopConfig::new(preset.rules());
    let start = Instant::now();
    let (file, report) = experiments::fit_predictor(&cfg, flights, seed);
    let secs = start.elapsed().as_secs_f64();
    experiments::write_json(&out, &file)?;
    let p = &file.predictor;
    println!(
        "wrote {}: t_a(d) = {:.2} s + {:.3} s/m * d + t_tr {:.2} s + t_ap (head {:.2} s, top {:.2} s)\n  covers {:.1} % of {} fitting flights and {:.1} % of {} fresh flights; {} flights without contact; {secs:.1} s",
        out.display(),
        p.cruise_intercept_s,
        p.cruise_s_per_m,
        p.track_s,
        p.approach_head_s,
        p.approach_top_s,
        100.0 * report.coverage_fit,
        report.flights_fit,
        100.0 * report.coverage_fresh,
        report.flights_fresh,
        report.failures
    );
    Ok(())
}

fn launch(a: LaunchArgs) -> Result<()> {
    let mut overrides = Vec::new();
    for s in &a.args {
        let (k, v) = s.split_once(":=").ok_or_else(|| anyhow::anyhow!("--arg expects NAME:=VALUE, got '{s}'"))?;
        overrides.push((k.to_string(), v.to_string()));
    }
    let text = std::fs::read_to_string(&a.file).with_context(|| format!("cannot read launch file {}", a.file.display()))?;
    let file = shepherd::launch::LaunchFile::parse(&text, &a.file, &overrides)?;
    let bag = (!a.no_record).then(|| {
        let stem = a.file.file_stem().and_then(|s| s.to_str()).unwrap_or("game").to_string();
        let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
        a.bag_dir.join(format!("{stem}-{secs}-{}", std::process::id()))
    });
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
    let outcome = rt.block_on(shepherd::launch::run(&file, a.timeout.map(std::time::Duration::from_secs_f64), a.quiet_nodes || a.json, bag.as_deref()))?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&outcome)?);
    } else {
        println!(
            "\ngame {}: herded {}  d_sum {:.1} m  lost {}  stalled {}  collisions {}\n  {:.1} s of game in {:.1} s wall = {:.1}x real time",
            if outcome.finished { "over" } else { "stopped" },
            outcome.herded,
            outcome.driven_distance_m,
            outcome.lost,
            outcome.stalled,
            outcome.collisions,
            outcome.sim_time_s,
            outcome.wall_s,
            outcome.times_real_time
        );
        let rss: Vec<String> = outcome.peak_rss_kib.iter().map(|(n, k)| format!("{n} {:.1} MiB", *k as f64 / 1024.0)).collect();
        println!("  peak RSS: {}", rss.join(", "));
        if let Some(b) = &outcome.bag {
            println!("  recorded to {b}");
        }
    }
    if !outcome.failed_nodes.is_empty() {
        anyhow::bail!("node failure: {}", outcome.failed_nodes.join("; "));
    }
    if outcome.interrupted {
        std::process::exit(130);
    }
    Ok(())
}

fn param(p: ParamCommand) -> Result<()> {
    use shepherd::param_tool;
    let t = |o: &ParamOpts| std::time::Duration::from_secs_f64(o.timeout.max(0.1));
    match p {
        ParamCommand::Get { node, name, opts } => println!("{}", param_tool::get(&node, &name, opts.mapping, t(&opts))?),
        ParamCommand::Set { node, name, value, opts } => {
            param_tool::set(&node, &name, &value, opts.mapping, t(&opts))?;
            println!("set {name} := {value} on {node}");
        }
        ParamCommand::List { node, opts } => {
            for n in param_tool::list(&node, opts.mapping, t(&opts))? {
                println!("{n}");
            }
        }
    }
    Ok(())
}

fn eval(a: EvalArgs) -> Result<()> {
    let contents = shepherd::eval::read(&a.bag)?;
    for d in &contents.damage {
        eprintln!("warning: {d}; evaluating what is readable");
    }
    let e = shepherd::eval::evaluate_contents(&contents, &a.bag)?;
    let mut out = serde_json::to_value(&e)?;
    if !a.json {
        println!("{}: {} messages, game time {:.1} s", a.bag.display(), e.messages, e.sim_time_s);
        println!("  herded {}  d_sum {:.1} m  lost {}  stalled {}  collisions {}", e.herded, e.driven_distance_m, e.lost, e.stalled, e.collisions);
        let times: Vec<String> = e.herd_times.iter().map(|(id, t)| format!("robot {id} at {t:.1} s")).collect();
        println!("  herds: {}", if times.is_empty() { "none".into() } else { times.join(", ") });
        println!("  {} decisions:", e.decisions);
        for x in &e.timeline {
            println!("    {:6.1} s  robot {}  {:4}  predicted {:5.2} s  reward {:7.2}  -> {} {}", x.t, x.target, x.action, x.predicted_delay_s, x.expected_reward, x.outcome.as_deref().unwrap_or("(no outcome)"), x.end_t.map(|t| format!("at {t:.1} s")).unwrap_or_default());
        }
        if let (Some(m), Some(x), Some(p50), Some(p95)) = (e.delay_error_mean_s, e.delay_error_max_s, e.delay_error_p50_s, e.delay_error_p95_s) {
            println!("  real - predicted action delay (decision to accomplished report): mean {m:+.2} s, median {p50:+.2} s, p95 {p95:+.2} s, max {x:+.2} s");
        }
    }
    if a.policy.is_some() || a.reproduce {
        let (est, mut dec) = shepherd::eval::recorded_parameters(&a.bag)?;
        if a.reproduce {
            let replayed = shepherd::eval::replay_decisions(&contents, &est, &dec)?;
            let recorded = shepherd::eval::recorded_decisions(&contents);
            let first_difference = replayed.iter().zip(&recorded).position(|(x, y)| x != y).or_else(|| (replayed.len() != recorded.len()).then(|| replayed.len().min(recorded.len())));
            let r = serde_json::json!({"recorded": recorded.len(), "replayed": replayed.len(), "identical": first_difference.is_none(), "first_difference": first_difference});
            if !a.json {
                match first_difference {
                    None => println!("  reproduce: the estimator and decider cores make all {} recorded decisions exactly", recorded.len()),
                    Some(k) => println!("  reproduce: decision {k} differs ({} recorded, {} replayed): recorded {:?}, replayed {:?}", recorded.len(), replayed.len(), recorded.get(k), replayed.get(k)),
                }
            }
            out["reproduce"] = r;
        }
        if let Some(p) = a.policy {
            dec.policy = p.as_str().to_string();
            if let Some(l) = &a.lut {
                dec.lut_file = l.display().to_string();
            }
            let c = shepherd::eval::compare_policy(&contents, &dec)?;
            if !a.json {
                println!("  policy {} offline vs recorded {}: {} of {} idle-planner steps chose the same; {} differ", c.policy, c.recorded_policy, c.same, c.compared, c.differ.len());
                if let (Some(r), Some(o)) = (c.recorded_reward_mean, c.offline_reward_mean) {
                    println!("  mean expected reward of the choices with a target: recorded {r:.2}, offline {o:.2}");
                }
                for d in c.differ.iter().filter(|d| d.recorded.0.is_some() || d.offline.0.is_some()).take(20) {
                    println!("    {:6.1} s  recorded {:?} {} ({:.2})  offline {:?} {} ({:.2})", d.t, d.recorded.0, d.recorded.1, d.recorded.2, d.offline.0, d.offline.1, d.offline.2);
                }
            }
            out["policy_comparison"] = serde_json::to_value(&c)?;
        }
    }
    if let Some(dir) = &a.plot {
        shepherd::eval::plot(&contents, &e, dir, &a.bag.file_name().and_then(|s| s.to_str()).unwrap_or("bag").to_string())?;
        if !a.json {
            println!("  pictures: {}/trajectories.png, {}/timeline.png (and .svg)", dir.display(), dir.display());
        }
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
    }
    Ok(())
}

fn bag_recover(bag: &std::path::Path) -> Result<()> {
    let r = rosbag::recover(bag)?;
    for d in &r.damage {
        println!("  {d}");
    }
    println!("{}: recovered {} messages into a complete bag; the original file is kept as {}", bag.display(), r.messages, r.original.display());
    Ok(())
}

fn bag_info(bag: &std::path::Path) -> Result<()> {
    let c = rosbag::read_bag(bag)?;
    let (first, last) = c.messages.iter().fold((u64::MAX, 0), |(a, b), m| (a.min(m.log_time), b.max(m.log_time)));
    println!("file: {}\nmessages: {}\nduration: {:.3} s\ncomplete: {}", c.file.display(), c.messages.len(), if c.messages.is_empty() { 0.0 } else { (last - first) as f64 * 1e-9 }, c.complete);
    for t in &c.topics {
        let n = c.messages.iter().filter(|m| m.topic == t.name).count();
        println!("  {} | {} | {} msgs | {}", t.name, t.type_name, n, if t.qos.reliable { "reliable" } else { "best effort" });
    }
    for d in &c.damage {
        println!("damage: {d}");
    }
    Ok(())
}

fn play(a: PlayArgs) -> Result<()> {
    let opts = shepherd::play::PlayOptions {
        rate: a.rate,
        clock_hz: a.clock,
        topics: a.topics,
        start_offset_s: a.start_offset,
        duration_s: a.duration,
        looping: a.loop_,
        wait_for_subscribers_s: a.wait_for_subscribers,
    };
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
    let report = rt.block_on(shepherd::play::play(&a.bag, &opts))?;
    eprintln!("played {} messages on {} topics in {:.1} s{}", report.published, report.topics, report.wall_s, if report.interrupted { " (interrupted)" } else { "" });
    Ok(())
}

fn bag_bench(messages: usize, size: usize, dds_messages: usize, rates: &[f64], no_dds: bool, json: bool) -> Result<()> {
    let scratch = std::env::temp_dir().join(format!("shepherd-bag-bench-{}", std::process::id()));
    std::fs::create_dir_all(&scratch)?;
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    let st = shepherd::bag_bench::storage(messages, size, 3, &scratch)?;
    if !json {
        println!("storage, {} messages of {} bytes, best of 3, {cores} cores:", st.messages, st.message_bytes);
        println!("  rosbag writer  {:>12.0} msg/s", st.bag_writer_msgs_per_s);
        println!("  bare mcap      {:>12.0} msg/s", st.bare_mcap_msgs_per_s);
        println!("  ratio          {:>12.3}", st.ratio);
    }
    let mut runs = Vec::new();
    if !no_dds {
        let recorder = std::env::current_exe()?.parent().map(|d| d.join("bag_recorder")).filter(|p| p.exists()).ok_or_else(|| anyhow::anyhow!("bag_recorder is not beside this shepherd binary: cargo build --release --workspace"))?;
        let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
        for &rate in rates {
            let r = rt.block_on(shepherd::bag_bench::dds(&recorder, dds_messages, size, rate, &scratch))?;
            if !json {
                println!("DDS, target {:>8.0} msg/s: achieved {:>8.0} msg/s, sent {}, recorded {}, lost {}", r.target_msgs_per_s, r.achieved_msgs_per_s, r.sent, r.recorded, r.lost);
            }
            runs.push(r);
        }
    }
    let _ = std::fs::remove_dir_all(&scratch);
    if json {
        println!("{}", serde_json::to_string_pretty(&serde_json::json!({"cores": cores, "storage": st, "dds": runs}))?);
    }
    Ok(())
}
