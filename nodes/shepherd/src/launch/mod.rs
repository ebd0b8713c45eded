//! `shepherd launch FILE`: starts each node of a launch file as its own process (the
//! recorder first, unless `--no-record`), gives the decider the asset file its policy
//! needs (built or taken from the cache), watches the game through `/sim/score` and
//! `/sim/ground_truth`, stops every node as launch does (SIGINT, then SIGTERM and SIGKILL on
//! each node's timeouts) at the end of the game, when a node marked `on_exit: shutdown`
//! exits, or on Ctrl-C, and reports the score, the speed and each node's peak memory. A node
//! that exits without `on_exit: shutdown` is reported and the others go on, as under
//! `ros2 launch`; one that died makes the launch exit non-zero at its end.

pub use launcher::saved;
pub use launcher::{plan, supervisor};

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use futures::StreamExt;
use serde::Serialize;

use node_runtime::RosNode;
use pipeline::decider::DeciderNodeParams;
use pipeline::{convert, nodes, topics};
use shepherd_msgs::shepherd_msgs::msg as sm;

use crate::cli::LaunchArgs;
pub use plan::{LaunchError, LaunchPlan, NodeSpec};
use launcher::ProcessSupervisor;

/// The parameters a node started as `spec` resolves (its `--ros-args` and parameter files,
/// as the node itself reads them).
pub fn node_parameters<P: node_runtime::NodeParameters>(spec: &NodeSpec) -> Result<P, node_runtime::RuntimeError> {
    node_runtime::params::of_command_line(&spec.ros_args, &spec.name, &spec.namespace)
}

/// Gives each decider of the plan the asset file its policy needs, when its parameters
/// name none (made once and cached; the first launch of a preset takes a few seconds).
pub fn provide_assets(plan: &mut LaunchPlan, quiet: bool) -> Result<()> {
    // The set's simulated plant and planner, where it has them: the predictor is fitted on
    // that vehicle model flown by that planner.
    fn of<P: node_runtime::NodeParameters>(plan: &LaunchPlan, exec: &str) -> Result<Option<P>> {
        match plan.nodes.iter().find(|n| n.exec == exec) {
            Some(n) => Ok(Some(node_parameters(n).with_context(|| format!("node '{}'", n.name))?)),
            None => Ok(None),
        }
    }
    let peers = sim_harness::assets::DeciderPeers { plant: of(plan, nodes::SIM_PLANT.exec)?, planner: of(plan, nodes::TRAJECTORY_PLANNER.exec)? };
    for n in plan.nodes.iter_mut().filter(|n| n.exec == nodes::DECIDER.exec) {
        let given: DeciderNodeParams = node_parameters(n).with_context(|| format!("node '{}'", n.name))?;
        let mut p = given.clone();
        sim_harness::assets::provide_decider_assets(&mut p, &peers).with_context(|| format!("node '{}': preparing its {} policy", n.name, p.policy))?;
        for (name, before, after) in [("delay_file", &given.delay_file, &p.delay_file), ("lut_file", &given.lut_file, &p.lut_file)] {
            if before != after {
                if !quiet {
                    eprintln!("[shepherd launch] {}: {name}:={after}", n.name);
                }
                n.ros_args.extend(["-p".into(), format!("{name}:={after}")]);
            }
        }
    }
    Ok(())
}

/// Gives every game node of the plan the rules file and single rules of `--rules` and
/// `--set` (after what the launch file gives them, so they win).
pub fn apply_rules(plan: &mut LaunchPlan, file: Option<&Path>, sets: &[String]) -> Result<()> {
    let file = match file {
        Some(f) => Some(std::fs::canonicalize(f).with_context(|| format!("rules file {}", f.display()))?),
        None => None,
    };
    for n in plan.nodes.iter_mut().filter(|n| nodes::plays_by_rules(&n.exec)) {
        if let Some(f) = &file {
            n.ros_args.extend(["-p".into(), format!("rules_file:={}", f.display())]);
        }
        if !sets.is_empty() {
            n.ros_args.extend(["-p".into(), format!("rules_set:={}", serde_json::to_string(sets)?)]);
        }
    }
    Ok(())
}

/// The rules each game node of the plan will play by; an error names a node whose rules
/// cannot be put together, or two nodes that would play by different rules.
pub fn check_rules(plan: &LaunchPlan) -> Result<()> {
    use pipeline::rules::GameRules;
    let mut seen: Vec<(String, game_model::Rules)> = Vec::new();
    for n in plan.nodes.iter().filter(|n| nodes::plays_by_rules(&n.exec)) {
        // Each node's whole parameter struct, so a bad parameter is refused before anything starts.
        let rules = match nodes::by_exec(&n.exec).copied() {
            Some(nodes::SIM_PLANT) => node_parameters::<pipeline::plant::PlantNodeParams>(n)?.rules(),
            Some(nodes::ARENA_ESTIMATOR) => node_parameters::<pipeline::estimator::EstimatorNodeParams>(n)?.rules(),
            Some(nodes::DECIDER) => node_parameters::<DeciderNodeParams>(n)?.rules(),
            Some(nodes::TRAJECTORY_PLANNER) => node_parameters::<pipeline::planner::PlannerNodeParams>(n)?.rules(),
            Some(nodes::PX4_BRIDGE) => node_parameters::<px4_bridge::Px4BridgeNodeParams>(n)?.rules(),
            Some(nodes::MAVLINK_BRIDGE) => node_parameters::<mavlink_bridge::MavlinkBridgeNodeParams>(n)?.rules(),
            other => anyhow::bail!("node '{}': the registry says {} plays by the rules, but the launcher does not know its parameters", n.name, other.map_or(n.exec.as_str(), |o| o.exec)),
        }
        .with_context(|| format!("node '{}'", n.name))?;
        if let Some((other, r)) = seen.first() {
            if r.fingerprint() != rules.fingerprint() {
                anyhow::bail!("nodes '{other}' and '{}' would play by different rules ({} / {}); give them the same preset, rules_file and rules_set", n.name, r.describe(), rules.describe());
            }
        }
        seen.push((n.name.clone(), rules));
    }
    Ok(())
}

/// One game as the launcher saw it end (one per sim_plant of the launch file).
#[derive(Clone, Debug, Serialize)]
pub struct GameOutcome {
    /// The plant's namespace (`/` for a single node set).
    pub namespace: String,
    pub herded: u8,
    pub driven_distance_m: f64,
    pub lost: u8,
    pub stalled: u8,
    pub collisions: u32,
    pub finished: bool,
    pub sim_time_s: f64,
    /// Final true state of every robot: x, y, heading, status code (as `shepherd sim --json`).
    pub final_robots: Vec<[f64; 4]>,
}

/// The launch as the launcher saw it end: the first game's figures at the top level (the
/// only game of a single node set), every game in `games`.
#[derive(Clone, Debug, Serialize)]
pub struct LaunchOutcome {
    pub herded: u8,
    pub driven_distance_m: f64,
    pub lost: u8,
    pub stalled: u8,
    pub collisions: u32,
    pub finished: bool,
    pub sim_time_s: f64,
    pub wall_s: f64,
    pub times_real_time: f64,
    /// Final true state of every robot: x, y, heading, status code (as `shepherd sim --json`).
    pub final_robots: Vec<[f64; 4]>,
    pub games: Vec<GameOutcome>,
    /// Nodes that died (exited on their own with a failure) or failed to stop cleanly.
    pub failed_nodes: Vec<String>,
    /// Nodes restarted after exiting (`respawn: true`), and how often.
    pub respawned: BTreeMap<String, u32>,
    /// Peak resident memory of each node (VmHWM), KiB, read just before stopping it.
    pub peak_rss_kib: BTreeMap<String, u64>,
    /// The bag the game was recorded into.
    pub bag: Option<String>,
    /// Where node output marked `output: log` (or own_log, both, full) was written.
    pub log_dir: Option<String>,
    pub interrupted: bool,
    /// With `--sample-every`: what each node held (RSS, descriptors, sockets, threads) at
    /// each sample, wall seconds from the launch's start.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub samples: Vec<ResourceSample>,
}

/// One node's resources at one moment of a launch.
#[derive(Clone, Debug, Serialize)]
pub struct ResourceSample {
    pub t_s: f64,
    pub node: String,
    #[serde(flatten)]
    pub resources: launcher::supervisor::Resources,
}

/// The bag recorder's node: it starts first and stops last. With one game it records on
/// that game's time (`use_sim_time`, following the plant's clock, as `ros2 bag record
/// --use-sim-time`), so log times, stamps and the recorded clock are one time base and
/// `ros2 bag play --clock` publishes no second, conflicting clock; several games have no
/// one time, and their bag is on the system clock.
fn recorder(bag: &Path, plan: &LaunchPlan, topics: &[String]) -> NodeSpec {
    let mut ros_args = vec!["--ros-args".into(), "-r".into(), "__node:=bag_recorder".into(), "-p".into(), format!("output:={}", bag.display())];
    if !topics.is_empty() {
        ros_args.extend(["-p".into(), format!("topics:=[{}]", topics.join(", "))]);
    }
    let plants: Vec<&NodeSpec> = plan.nodes.iter().filter(|n| n.exec == nodes::SIM_PLANT.exec).collect();
    if let [plant] = plants.as_slice() {
        let clock = node_runtime::RosArgs::parse(plant.ros_args.iter().cloned(), &plant.name).map(|a| a.remap(node_runtime::CLOCK_TOPIC, &plant.namespace)).unwrap_or_else(|_| node_runtime::CLOCK_TOPIC.to_string());
        ros_args.extend(["-p".into(), "use_sim_time:=true".into()]);
        if clock != node_runtime::CLOCK_TOPIC {
            ros_args.extend(["-r".into(), format!("{}:={clock}", node_runtime::CLOCK_TOPIC)]);
        }
    }
    // It may take a while to close the bag: 20 s before SIGTERM.
    let stop = launcher::StopTimeouts { sigterm_timeout_s: 20.0, ..launcher::StopTimeouts::default() };
    NodeSpec { exec: "bag_recorder".into(), name: "bag_recorder".into(), namespace: "/".into(), ros_args, stop, output: launcher::output::Output::Screen, ..NodeSpec::default() }
}

/// What the launcher follows of one game.
struct Watched {
    namespace: String,
    score: Option<sm::GameScore>,
    truth: Option<sm::ArenaState>,
}

impl Watched {
    fn done(&self) -> bool {
        self.score.as_ref().is_some_and(|s| s.finished)
    }

    fn outcome(&self) -> Option<GameOutcome> {
        let s = self.score.as_ref()?;
        Some(GameOutcome {
            namespace: self.namespace.clone(),
            herded: s.herded,
            driven_distance_m: s.driven_distance,
            lost: s.lost,
            stalled: s.stalled,
            collisions: s.collisions,
            finished: s.finished,
            sim_time_s: convert::seconds(&s.header.stamp),
            final_robots: self.truth.as_ref().map(|t| t.robots.iter().map(|r| [r.x, r.y, r.heading, f64::from(r.status)]).collect()).unwrap_or_default(),
        })
    }
}

/// Runs the plan until every game ends, Ctrl-C, or `timeout`; records the games into `bag`
/// when given. Each sim_plant of the plan is a game, watched through the score and ground
/// truth in its namespace.
pub async fn run_plan(plan: &LaunchPlan, timeout: Option<Duration>, quiet_nodes: bool, bag: Option<&Path>, sample_every: Option<Duration>, record_topics: &[String]) -> Result<LaunchOutcome> {
    let mut namespaces: Vec<String> = plan.nodes.iter().filter(|n| n.exec == nodes::SIM_PLANT.exec).map(|n| n.namespace.clone()).collect();
    // Without a plant of its own (the vehicle's side of a split set), the launcher follows
    // the game by its score only: the ground truth is the heaviest stream of the set, and
    // pulling it across a thin link starves the control loop.
    let follow_truth = !namespaces.is_empty();
    if namespaces.is_empty() {
        if timeout.is_none() {
            eprintln!("[shepherd launch] no sim_plant in the launch file: nothing will end the game; running until Ctrl-C (or --timeout)");
        }
        namespaces.push("/".into());
    }
    for (k, v) in &plan.env {
        std::env::set_var(k, v);
    }
    let mut ros = RosNode::plain("shepherd_launch")?;
    let mut score_subs = Vec::new();
    let mut truth_subs = Vec::new();
    for ns in &namespaces {
        score_subs.push(ros.subscription_in(&topics::SCORE, ns)?);
        if follow_truth {
            truth_subs.push(ros.subscription_in(&topics::GROUND_TRUTH, ns)?);
        }
    }
    let mut games: Vec<Watched> = namespaces.iter().map(|ns| Watched { namespace: ns.clone(), score: None, truth: None }).collect();
    let start = Instant::now();
    let mut nodes = ProcessSupervisor::new(quiet_nodes);
    if let Some(b) = bag {
        nodes.start(&recorder(b, plan, record_topics))?;
        // Let the recorder come up before the game starts.
        tokio::time::sleep(Duration::from_millis(300)).await;
    }
    for n in &plan.nodes {
        nodes.start(n)?;
    }
    let mut scores = futures::stream::select_all(score_subs.iter().enumerate().map(|(k, s)| s.async_stream().map(move |m| (k, m)).boxed()));
    // With a flight-stack bridge, the game's end is not the flight's: the supervisor lands
    // and disarms the vehicle, and each plant exits once its vehicle is disarmed. Wait for
    // the plants (at most `FLIGHT_END`) before stopping the nodes.
    const FLIGHT_END: Duration = Duration::from_secs(60);
    let bridged = plan.nodes.iter().any(|n| [nodes::PX4_BRIDGE.exec, nodes::MAVLINK_BRIDGE.exec].contains(&n.exec.as_str()));
    let mut plants_left = plan.nodes.iter().filter(|n| n.exec == nodes::SIM_PLANT.exec).count();
    let mut games_over: Option<Instant> = None;
    let mut truths = futures::stream::select_all(truth_subs.iter().enumerate().map(|(k, s)| s.async_stream().map(move |m| (k, m)).boxed()));
    let mut failed = Vec::new();
    let mut interrupted = false;
    let deadline = timeout.map(|t| start + t);
    let mut sigint = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::interrupt())?;
    let mut sigterm = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())?;
    let mut poll = tokio::time::interval(Duration::from_millis(100));
    let mut samples: Vec<ResourceSample> = Vec::new();
    let mut next_sample = sample_every.map(|_| start);
    loop {
        tokio::select! {
            _ = sigint.recv() => { interrupted = true; break; }
            _ = sigterm.recv() => { interrupted = true; break; }
            m = scores.next() => if let Some((k, Ok((m, _)))) = m {
                games[k].score = Some(m);
                if games.iter().all(Watched::done) {
                    if !bridged || plants_left == 0 { break; }
                    games_over.get_or_insert_with(Instant::now);
                }
            },
            m = truths.next(), if follow_truth => if let Some((k, Ok((m, _)))) = m { games[k].truth = Some(m); },
            _ = poll.tick() => {
                if let (Some(at), Some(every)) = (next_sample.as_mut(), sample_every) {
                    if Instant::now() >= *at {
                        *at += every;
                        let t_s = start.elapsed().as_secs_f64();
                        samples.extend(nodes.resources().into_iter().map(|(node, resources)| ResourceSample { t_s, node, resources }));
                    }
                }
                let mut shutdown = false;
                for e in nodes.exited() {
                    // A plant ends by itself once its game is over.
                    if e.exec == nodes::SIM_PLANT.exec && e.status.success() && games.iter().any(|g| g.namespace == e.namespace && g.done()) {
                        plants_left = plants_left.saturating_sub(1);
                    }
                    if !e.status.success() {
                        failed.push(format!("{} died ({})", e.name, e.status));
                    }
                    if e.name == "bag_recorder" {
                        if let Some(b) = bag {
                            eprintln!("[shepherd launch] the recording stopped early: {} holds what bag_recorder wrote before it ended (its error is above; `shepherd bag info` reads it); the game goes on", b.display());
                        }
                    }
                    if e.shutdown {
                        eprintln!("[shepherd launch] {} exited and is marked on_exit: shutdown: stopping the launch", e.name);
                        shutdown = true;
                    } else if !e.status.success() {
                        eprintln!("[shepherd launch] {} died; the others go on (mark it on_exit: shutdown to end the launch with it)", e.name);
                    }
                }
                if shutdown { break; }
                if games_over.is_some_and(|t| plants_left == 0 || t.elapsed() > FLIGHT_END) { break; }
                if deadline.is_some_and(|d| Instant::now() > d) {
                    failed.push("timeout: the game did not end in time".into());
                    break;
                }
            }
        }
    }
    // Give the final ground truth a moment to arrive after the final score.
    let settle = Instant::now() + Duration::from_millis(300);
    while Instant::now() < settle {
        tokio::select! {
            m = truths.next(), if follow_truth => if let Some((k, Ok((m, _)))) = m { games[k].truth = Some(m); },
            _ = tokio::time::sleep_until(settle.into()) => break,
        }
    }
    let wall = start.elapsed().as_secs_f64();
    let peak_rss_kib = nodes.peak_rss_kib();
    let respawned = nodes.respawns();
    // The nodes first, then the recorder, so that it stores their last words.
    failed.extend(nodes.stop(|name| name != "bag_recorder").await);
    if let Some(b) = bag {
        tokio::time::sleep(Duration::from_millis(300)).await;
        failed.extend(nodes.stop(|name| name == "bag_recorder").await);
        if let Err(e) = saved::save_launch(b, plan) {
            failed.push(format!("bag {}: {e}", b.display()));
        }
    }
    failed.dedup();
    let outcomes: Vec<GameOutcome> = games.iter().filter_map(Watched::outcome).collect();
    let Some(first) = outcomes.first().cloned() else {
        if !failed.is_empty() {
            anyhow::bail!("node failure before the game reported a score: {}", failed.join("; "));
        }
        if interrupted {
            anyhow::bail!("stopped before the game reported a score");
        }
        anyhow::bail!("no score was received from the plant (is sim_plant in the launch file?)");
    };
    if outcomes.len() < games.len() {
        let silent: Vec<&str> = games.iter().filter(|g| g.score.is_none()).map(|g| g.namespace.as_str()).collect();
        failed.push(format!("no score from the plant in {}", silent.join(", ")));
    }
    let sim_time = outcomes.iter().map(|g| g.sim_time_s).fold(0.0, f64::max);
    Ok(LaunchOutcome {
        herded: first.herded,
        driven_distance_m: first.driven_distance_m,
        lost: first.lost,
        stalled: first.stalled,
        collisions: first.collisions,
        finished: outcomes.iter().all(|g| g.finished),
        sim_time_s: first.sim_time_s,
        wall_s: wall,
        times_real_time: sim_time / wall,
        final_robots: first.final_robots.clone(),
        games: outcomes,
        failed_nodes: failed,
        respawned,
        peak_rss_kib,
        bag: bag.map(|b| b.display().to_string()),
        log_dir: nodes.log_dir().map(|d| d.display().to_string()),
        interrupted,
        samples,
    })
}

/// `shepherd launch`.
/// What the launcher process itself holds after a game: a soak's check that the launcher
/// leaks nothing from game to game.
#[derive(Clone, Debug, Serialize)]
pub struct LauncherAfterGame {
    pub game: usize,
    pub seed: Option<String>,
    #[serde(flatten)]
    pub resources: launcher::supervisor::Resources,
}

/// The report of `--games N`.
#[derive(Clone, Debug, Serialize)]
pub struct SeriesOutcome {
    pub games: Vec<LaunchOutcome>,
    pub launcher: Vec<LauncherAfterGame>,
    pub herded_mean: f64,
    pub failed_games: usize,
}

pub fn run(a: LaunchArgs) -> Result<()> {
    let overrides = plan::parse_overrides(&a.args)?;
    let first = LaunchPlan::load(&a.file, &overrides)?;
    let seed0: Option<i64> = match first.args.get("seed") {
        Some(s) => Some(s.trim().parse().with_context(|| format!("the launch argument seed is '{s}', not an integer"))?),
        None if a.games > 1 => anyhow::bail!("--games {} gives game k the seed argument plus k: {} declares no seed argument", a.games, a.file.display()),
        None => None,
    };
    let timeout = a.timeout.map(Duration::from_secs_f64);
    let sample_every = a.sample_every.map(Duration::from_secs_f64);
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
    let mut outcomes = Vec::new();
    let mut after = Vec::new();
    for k in 0..a.games {
        let mut o = overrides.clone();
        let seed = seed0.map(|s| (s + k as i64).to_string());
        if let (Some(seed), true) = (&seed, a.games > 1) {
            o.retain(|(n, _)| n != "seed");
            o.push(("seed".into(), seed.clone()));
        }
        let mut plan = LaunchPlan::load(&a.file, &o)?;
        apply_rules(&mut plan, a.rules_file.as_deref(), &a.set)?;
        check_rules(&plan)?;
        provide_assets(&mut plan, a.json || a.quiet_nodes || k > 0)?;
        let bag: Option<PathBuf> = (!a.no_record).then(|| {
            let stem = a.file.file_stem().and_then(|s| s.to_str()).unwrap_or("game").to_string();
            let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
            let game = if a.games > 1 { format!("-g{k}") } else { String::new() };
            a.bag_dir.join(format!("{stem}-{secs}-{}{game}", std::process::id()))
        });
        let outcome = rt.block_on(run_plan(&plan, timeout, a.quiet_nodes || a.json, bag.as_deref(), sample_every, &a.record_topics))?;
        let me = launcher::supervisor::resources_of(std::process::id()).context("reading the launcher's own /proc entry")?;
        if a.games > 1 && !a.json {
            println!("game {k} (seed {}): herded {}  d_sum {:.1} m  collisions {}  {:.1} s wall; launcher: {} descriptors, {} threads, {:.1} MiB", seed.as_deref().unwrap_or("-"), outcome.herded, outcome.driven_distance_m, outcome.collisions, outcome.wall_s, me.fds, me.threads, me.rss_kib as f64 / 1024.0);
        }
        after.push(LauncherAfterGame { game: k, seed, resources: me });
        let stop = outcome.interrupted;
        outcomes.push(outcome);
        if stop {
            break;
        }
    }
    if a.games > 1 {
        let failed_games = outcomes.iter().filter(|o| !o.failed_nodes.is_empty() || !o.finished).count();
        let herded_mean = outcomes.iter().map(|o| f64::from(o.herded)).sum::<f64>() / outcomes.len() as f64;
        let interrupted = outcomes.last().is_some_and(|o| o.interrupted);
        let series = SeriesOutcome { games: outcomes, launcher: after, herded_mean, failed_games };
        if a.json {
            println!("{}", serde_json::to_string_pretty(&series)?);
        } else {
            println!("\n{} games: herded {:.2} on average; {} with a failed node or unfinished", series.games.len(), series.herded_mean, series.failed_games);
        }
        if interrupted {
            std::process::exit(130);
        }
        if series.failed_games > 0 {
            anyhow::bail!("{} of {} games had a failed node or did not finish", series.failed_games, series.games.len());
        }
        return Ok(());
    }
    let outcome = outcomes.pop().expect("one game was played");
    report_one(&a, &outcome)?;
    if !outcome.failed_nodes.is_empty() {
        anyhow::bail!("node failure: {}", outcome.failed_nodes.join("; "));
    }
    if outcome.interrupted {
        std::process::exit(130);
    }
    Ok(())
}

fn report_one(a: &LaunchArgs, outcome: &LaunchOutcome) -> Result<()> {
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
        if outcome.games.len() > 1 {
            for g in &outcome.games {
                println!("  {}: herded {}  d_sum {:.1} m  lost {}  stalled {}  collisions {}  ({:.1} s of game)", g.namespace, g.herded, g.driven_distance_m, g.lost, g.stalled, g.collisions, g.sim_time_s);
            }
        }
        let rss: Vec<String> = outcome.peak_rss_kib.iter().map(|(n, k)| format!("{n} {:.1} MiB", *k as f64 / 1024.0)).collect();
        println!("  peak RSS: {}", rss.join(", "));
        if let Some(b) = &outcome.bag {
            println!("  recorded to {b}");
        }
        if let Some(d) = &outcome.log_dir {
            println!("  node logs in {d}");
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(text: &str, name: &str) -> (LaunchPlan, PathBuf) {
        let dir = std::env::temp_dir().join(format!("launch-rules-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        (LaunchPlan::parse(text, &dir.join("x.yaml"), &[]).unwrap(), dir)
    }

    const TWO: &str = "launch:\n  - arg: {name: rules_file, default: ''}\n  - node:\n      exec: sim_plant\n      param:\n        - {name: preset, value: paper}\n        - {name: rules_file, value: $(var rules_file)}\n  - node:\n      exec: arena_estimator\n      param:\n        - {name: preset, value: PRESET}\n";

    #[test]
    fn nodes_that_would_play_by_different_rules_are_refused() {
        let (p, dir) = plan(&TWO.replace("PRESET", "iarc"), "differ");
        let e = format!("{:#}", check_rules(&p).unwrap_err());
        assert!(e.contains("different rules") && e.contains("sim_plant") && e.contains("arena_estimator"), "{e}");
        let (p, _) = plan(&TWO.replace("PRESET", "paper"), "same");
        check_rules(&p).unwrap();
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn rules_and_sets_reach_every_game_node() {
        let (mut p, dir) = plan(&TWO.replace("PRESET", "paper"), "apply");
        let f = dir.join("r.yaml");
        std::fs::write(&f, "robots: {count: 4}\n").unwrap();
        apply_rules(&mut p, Some(&f), &["robots.top_touch_turn=clockwise".into()]).unwrap();
        use pipeline::rules::GameRules;
        let plant = node_parameters::<pipeline::plant::PlantNodeParams>(&p.nodes[0]).unwrap().rules().unwrap();
        let est = node_parameters::<pipeline::estimator::EstimatorNodeParams>(&p.nodes[1]).unwrap().rules().unwrap();
        assert_eq!(plant, est);
        assert_eq!(plant.robots.count, 4);
        assert_eq!(plant.robots.top_touch_turn, game_model::rules::TopTouchTurn::Clockwise);
        check_rules(&p).unwrap();
        // The launch file's empty rules_file is an empty text, not a null.
        let (p, _) = plan(&TWO.replace("PRESET", "paper"), "empty");
        assert_eq!(node_parameters::<pipeline::plant::PlantNodeParams>(&p.nodes[0]).unwrap().game.rules_file, "");
        // A missing file is named.
        let (mut p, _) = plan(&TWO.replace("PRESET", "paper"), "missing");
        assert!(apply_rules(&mut p, Some(&dir.join("nope.yaml")), &[]).is_err());
        std::fs::remove_dir_all(&dir).ok();
    }
}
