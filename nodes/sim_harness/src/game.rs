//! The node set in one process: the plant, estimator, decider and planner steppers (the
//! very code the node executables run) wired in memory as the launch files wire the nodes
//! over DDS, in lockstep. One control step goes plant -> sensor -> estimator -> decider ->
//! planner -> plant; the same seed gives the same game bit for bit, here and over DDS.

use serde::{Deserialize, Serialize};

use game_model::Rules;
use pipeline::decider::{DeciderNodeParams, DeciderStepper, PolicySpec};
use pipeline::estimator::{EstimatorNodeParams, EstimatorStepper};
use pipeline::planner::{PlannerNodeParams, PlannerStepper};
use pipeline::plant::{PlantNodeParams, PlantStepper};
use pipeline::sensor::{SensorNodeParams, SensorStepper};
use pipeline::stepper::{Member, Routed, Stepper, Wiring, WiringError};
use pipeline::lockstep::{ControlRate, SensorRate};
use pipeline::nodes;
use pipeline::topics;
use shepherd_msgs::shepherd_msgs::msg as sm;
use sim_plant::{GameEvent, Score, World};
use trajectory_planner::PlannerParams;

use crate::actions::{ActionLog, ActionRecord, ActionStats};

/// How an in-process game carries its decisions out.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Execution {
    /// The node set: sensor, estimator, decider, planner and the drone's flight.
    #[default]
    ClosedLoop,
    /// The paper's evaluation (Sec. VII, Alg. 1): true state, each action exactly after
    /// its predicted delay (`crate::ideal`).
    Ideal,
}

impl Execution {
    pub fn as_str(self) -> &'static str {
        match self {
            Execution::ClosedLoop => "closed-loop",
            Execution::Ideal => "ideal",
        }
    }
}

impl std::fmt::Display for Execution {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for Execution {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "closed-loop" => Ok(Execution::ClosedLoop),
            "ideal" => Ok(Execution::Ideal),
            other => Err(format!("unknown execution '{other}' (expected 'closed-loop' or 'ideal')")),
        }
    }
}

/// The parameters of each node of the set, in the nodes' own parameter structs: the same
/// names, defaults and checks as the executables (a node's parameter is set in process as
/// a parameter file's `/**` sets it, on every node that has it: `crate::tune`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SetParams {
    pub sim_plant: PlantNodeParams,
    pub sim_sensor: SensorNodeParams,
    pub arena_estimator: EstimatorNodeParams,
    pub decider: DeciderNodeParams,
    pub trajectory_planner: PlannerNodeParams,
}

impl SetParams {
    /// Each node's name (the registry's, `pipeline::nodes`) and parameter tree (as
    /// `ros2 param dump` would give them).
    pub fn trees(&self) -> Vec<(&'static str, serde_json::Value)> {
        let v = |p: serde_json::Result<serde_json::Value>| p.expect("parameters serialise");
        vec![
            (nodes::SIM_PLANT.exec, v(serde_json::to_value(&self.sim_plant))),
            (nodes::SIM_SENSOR.exec, v(serde_json::to_value(&self.sim_sensor))),
            (nodes::ARENA_ESTIMATOR.exec, v(serde_json::to_value(&self.arena_estimator))),
            (nodes::DECIDER.exec, v(serde_json::to_value(&self.decider))),
            (nodes::TRAJECTORY_PLANNER.exec, v(serde_json::to_value(&self.trajectory_planner))),
        ]
    }

    /// The set back from its trees; an error names the node and why.
    pub fn from_trees(trees: &[(&'static str, serde_json::Value)]) -> Result<SetParams, String> {
        fn one<T: serde::de::DeserializeOwned>(trees: &[(&'static str, serde_json::Value)], node: &str) -> Result<T, String> {
            let (_, t) = trees.iter().find(|(n, _)| *n == node).ok_or_else(|| format!("no parameters for {node}"))?;
            serde_json::from_value(t.clone()).map_err(|e| format!("{node}: {e}"))
        }
        Ok(SetParams { sim_plant: one(trees, nodes::SIM_PLANT.exec)?, sim_sensor: one(trees, nodes::SIM_SENSOR.exec)?, arena_estimator: one(trees, nodes::ARENA_ESTIMATOR.exec)?, decider: one(trees, nodes::DECIDER.exec)?, trajectory_planner: one(trees, nodes::TRAJECTORY_PLANNER.exec)? })
    }

    /// Each node's own checks, and what the set needs of them together: one rate per clock
    /// (every node counts the plant's steps and frames), lockstep (the wiring steps them
    /// in order).
    pub fn check(&self) -> Result<(), String> {
        use node_runtime::NodeParameters;
        let named = |node: &str, r: Result<(), String>| r.map_err(|e| format!("{node}: {e}"));
        named("sim_plant", self.sim_plant.validate())?;
        named("sim_sensor", self.sim_sensor.validate())?;
        named("arena_estimator", self.arena_estimator.validate())?;
        named("decider", self.decider.validate())?;
        named("trajectory_planner", self.trajectory_planner.validate())?;
        let control = &self.sim_plant.control;
        for (node, c) in [("sim_sensor", &self.sim_sensor.control), ("arena_estimator", &self.arena_estimator.control), ("decider", &self.decider.control), ("trajectory_planner", &self.trajectory_planner.control)] {
            if c != control {
                return Err(format!("{node}'s control_rate_hz = {} differs from the plant's {}", c.control_rate_hz, control.control_rate_hz));
            }
        }
        let sensing = &self.sim_plant.sensing;
        for (node, s) in [("sim_sensor", &self.sim_sensor.sensing), ("arena_estimator", &self.arena_estimator.sensing)] {
            if s != sensing {
                return Err(format!("{node}'s sensor_rate_hz = {} differs from the plant's {}", s.sensor_rate_hz, sensing.sensor_rate_hz));
            }
        }
        let lockstep = [("sim_plant", self.sim_plant.lockstep), ("sim_sensor", self.sim_sensor.lockstep), ("arena_estimator", self.arena_estimator.lockstep), ("decider", self.decider.lockstep), ("trajectory_planner", self.trajectory_planner.lockstep)];
        if let Some((node, _)) = lockstep.iter().find(|(_, l)| !l) {
            return Err(format!("{node}: the in-process set runs in lockstep (lockstep:=false is for nodes over DDS)"));
        }
        Ok(())
    }
}

/// Everything of a game but the policy and the seed: its rules, and its nodes' parameters.
/// (In process the rules are given whole; the nodes' `preset`, `rules_file` and
/// `rules_set` are not read.)
#[derive(Clone, Debug, PartialEq)]
pub struct LoopConfig {
    pub rules: Rules,
    pub nodes: SetParams,
    pub execution: Execution,
}

impl LoopConfig {
    /// The same game with `sensor` as the sensing (on the sensor, the estimator and the
    /// decider, as `--tune sensor_model=` sets it).
    pub fn with_sensor(&self, sensor: game_model::SensorModel) -> LoopConfig {
        let mut c = self.clone();
        c.nodes.sim_sensor.sensor_model = sensor;
        c.nodes.arena_estimator.sensor_model = sensor;
        c.nodes.decider.sensor_model = sensor;
        c
    }

    /// The nodes' defaults, playing by `rules`.
    pub fn new(rules: Rules) -> LoopConfig {
        LoopConfig { rules, nodes: SetParams::default(), execution: Execution::ClosedLoop }
    }

    pub fn with_execution(self, execution: Execution) -> LoopConfig {
        LoopConfig { execution, ..self }
    }

    /// The control clock (the plant's; `SetParams::check` holds the others to it).
    pub fn control(&self) -> &ControlRate {
        &self.nodes.sim_plant.control
    }

    /// The sensor clock (the plant's).
    pub fn sensing(&self) -> &SensorRate {
        &self.nodes.sim_plant.sensing
    }

    /// The planner's gains, speeds and thresholds.
    pub fn planner_params(&self) -> &PlannerParams {
        &self.nodes.trajectory_planner.planner
    }

    /// Control steps between sensor frames.
    pub fn sensor_period(&self) -> u64 {
        self.sensing().period_steps(self.control())
    }

    /// The plant of a new game (its ground truth written on sensor steps only: in process
    /// only the sensor reads it).
    pub fn plant(&self, seed: u64) -> PlantStepper {
        // The plant node's seed is the game's (the quadrotor's gusts are drawn from it).
        let p = pipeline::plant::PlantNodeParams { seed, ..self.nodes.sim_plant.clone() };
        PlantStepper::for_world(&p, World::new(self.rules.clone(), seed)).with_truth_every(self.sensor_period())
    }

    /// The plant of a game that goes on from `world`.
    pub fn plant_of(&self, world: World) -> PlantStepper {
        PlantStepper::for_world(&self.nodes.sim_plant, world).with_truth_every(self.sensor_period())
    }

    /// The sensor of a game whose first step is stamped `start_ns`, its noise seeded with `seed`.
    pub fn sensor(&self, seed: u64, start_ns: i64) -> SensorStepper {
        SensorStepper::for_game(&self.nodes.sim_sensor, &self.rules, seed, start_ns)
    }

    /// The estimator, for a game played by `rules` whose first step is stamped `start_ns`.
    pub fn estimator(&self, rules: &Rules, start_ns: i64) -> EstimatorStepper {
        EstimatorStepper::for_game(&self.nodes.arena_estimator, rules.clone(), start_ns)
    }

    /// The planner, for a game played by `rules`, with the parameters `p` (the set's own,
    /// `&self.nodes.trajectory_planner`, or a variation of them).
    pub fn planner(&self, rules: &Rules, p: &PlannerNodeParams) -> PlannerStepper {
        PlannerStepper::for_game(p, rules.clone())
    }

    /// The decider running `spec`'s policy, seeded with the game's seed.
    pub fn decider(&self, spec: &PolicySpec, seed: u64) -> DeciderStepper {
        DeciderStepper::for_game(spec, &self.nodes.decider, &self.rules, seed)
    }

    /// The five steppers of a game.
    pub fn node_set(&self, spec: &PolicySpec, seed: u64) -> NodeSet<DeciderStepper> {
        NodeSet::new(self.plant(seed), self.sensor(seed, 0), self.estimator(&self.rules, 0), self.decider(spec, seed), self.planner(&self.rules, &self.nodes.trajectory_planner))
    }
}

/// Why an in-process game stopped early.
#[derive(Debug, thiserror::Error)]
pub enum LoopError {
    #[error("a stepper refused a message of another (a bug): {topic}: {why}")]
    BadInput { topic: &'static str, why: String },
    #[error("lockstep stalled at t = {t:.3} s: the planner flew no step (no decision for it?)")]
    Stalled { t: f64 },
}

/// What one control step published (the messages the tools look at) and what happened.
#[derive(Default)]
pub struct StepRecord {
    pub decisions: Vec<sm::Decision>,
    pub statuses: Vec<sm::PlannerStatus>,
    pub events: Vec<GameEvent>,
    /// For each decision on a robot: what the decider believed of it against the truth.
    pub checks: Vec<DecisionCheck>,
    /// Ground truth of a sensor step and the estimate of the same step.
    pub tracking: Vec<(sm::ArenaState, sm::ArenaState)>,
}

/// The robot in the arena nearest (x, y), within `within` m.
fn nearest_robot(world: &World, x: f64, y: f64, within: f64) -> Option<u8> {
    let p = nalgebra::Vector2::new(x, y);
    world
        .robots
        .iter()
        .enumerate()
        .filter(|(_, r)| r.status == game_model::RobotStatus::Active)
        .map(|(i, r)| (i, (r.pos - p).norm()))
        .filter(|(_, d)| *d < within)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(i, _)| i as u8)
}

/// The estimate a decision was made on, against the truth at that step, for its target.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct DecisionCheck {
    /// Heading as it will be once every pending rotation is done, estimate minus truth, rad.
    pub heading_after_turn_error: f64,
    /// The estimate said turning and the robot was not, or the other way round.
    pub turning_mismatch: bool,
    /// Time in period, estimate minus truth (wrapped to half a period), and the estimate's
    /// standard deviation, s.
    pub time_in_period_error: f64,
    pub time_in_period_sigma: f64,
}

impl DecisionCheck {
    fn of(rules: &Rules, est: &game_model::RobotEstimate, truth: &game_model::GroundRobot, t: f64) -> DecisionCheck {
        let rr = &rules.robots;
        let pending = |turns: f64, heading: f64| game_model::wrap_2pi(heading + turns);
        let truth_turns: f64 = truth.turns.rotations().iter().map(|r| r.remaining * r.direction * rr.turn_rate()).sum();
        let period = rr.reversal_interval;
        let dtau = (est.time_in_period - truth.time_in_period(rr, t) + 0.5 * period).rem_euclid(period) - 0.5 * period;
        DecisionCheck {
            heading_after_turn_error: game_model::wrap_pi(pending(est.turn_remaining, est.heading) - pending(truth_turns, truth.heading())),
            turning_mismatch: est.turning != truth.is_turning(),
            time_in_period_error: dtau,
            time_in_period_sigma: est.time_in_period_sigma,
        }
    }
}

/// The node set's steppers, wired in memory by their port tables (`pipeline::stepper`),
/// as the launch files wire the nodes over DDS. The plant drives: it writes step k, the
/// wiring settles (estimator, decider, planner, and the planner's setpoint back into the
/// plant), then the plant advances.
pub struct NodeSet<D: Stepper> {
    pub plant: Member<PlantStepper>,
    pub sensor: Member<SensorStepper>,
    pub estimator: Member<EstimatorStepper>,
    pub decider: Member<D>,
    pub planner: Member<PlannerStepper>,
    wiring: Wiring,
}

macro_rules! members {
    ($s:expr) => {
        [&mut $s.plant as &mut dyn Routed, &mut $s.sensor, &mut $s.estimator, &mut $s.decider, &mut $s.planner]
    };
}

impl<D: Stepper> NodeSet<D> {
    pub fn new(plant: PlantStepper, sensor: SensorStepper, estimator: EstimatorStepper, decider: D, planner: PlannerStepper) -> Self {
        let (mut plant, mut sensor, mut estimator, mut decider, mut planner) = (Member::new(plant), Member::new(sensor), Member::new(estimator), Member::new(decider), Member::new(planner));
        // What the game records of each step is read off the wiring.
        let taps = [topics::DECISION.name, topics::PLANNER_STATUS.name, topics::ARENA_STATE.name, topics::GROUND_TRUTH.name];
        let wiring = Wiring::new(&mut [&mut plant as &mut dyn Routed, &mut sensor, &mut estimator, &mut decider, &mut planner], &taps).expect("the node set's port tables agree on their topics' types");
        NodeSet { plant, sensor, estimator, decider, planner, wiring }
    }

    /// What was written on `def` in the last step (as [`Wiring::published`]).
    pub fn published<M: 'static>(&self, def: &pipeline::stepper::TopicDef<M>) -> &[M] {
        self.wiring.published(def)
    }

    /// One control step: the plant's outputs of step k through the wiring (estimator,
    /// decider, planner; the lockstep steppers do not depend on the order), then the plant
    /// advanced with the planner's setpoint. `rec` is cleared and filled with what the
    /// step published.
    pub fn step(&mut self, rec: &mut StepRecord) -> Result<(), LoopError> {
        rec.decisions.clear();
        rec.statuses.clear();
        rec.events.clear();
        rec.checks.clear();
        rec.tracking.clear();
        self.wiring.begin(&mut members!(self));
        self.plant.stepper.emit();
        self.wiring.settle(&mut members!(self)).map_err(|e| match e {
            WiringError::Refused { topic, why, .. } => LoopError::BadInput { topic, why },
            other => LoopError::BadInput { topic: "wiring", why: other.to_string() },
        })?;
        let states = self.wiring.published(&topics::ARENA_STATE);
        let world = self.plant.stepper.world();
        let anonymous = self.estimator.stepper.is_anonymous();
        for d in self.wiring.published(&topics::DECISION) {
            let s = states.iter().find(|s| s.header.stamp == d.header.stamp);
            let mut d = d.clone();
            if let (true, Some(s)) = (d.has_target, s) {
                let est = s.robots.iter().find(|r| r.id == d.target);
                // A track's id is not the robot's: the track is of the robot in the arena
                // nearest it (within a metre), and the record names that robot.
                let truth_id = if anonymous { est.and_then(|e| nearest_robot(world, e.x, e.y, 1.0)) } else { Some(d.target) };
                if let (Some(est), Some(id)) = (est, truth_id) {
                    rec.checks.push(DecisionCheck::of(&world.rules, &pipeline::convert::robot_of_checked(est), &world.robots[usize::from(id)], world.t));
                }
                if anonymous {
                    // Unmatched: a number no robot has, so that no contact counts for it.
                    d.target = truth_id.unwrap_or(u8::MAX);
                }
            }
            rec.decisions.push(d);
        }
        for truth in self.wiring.published(&topics::GROUND_TRUTH) {
            if let Some(s) = states.iter().find(|s| s.header.stamp == truth.header.stamp) {
                rec.tracking.push((truth.clone(), s.clone()));
            }
        }
        rec.statuses.extend_from_slice(self.wiring.published(&topics::PLANNER_STATUS));
        if !self.plant.stepper.has_setpoint() {
            return Err(LoopError::Stalled { t: world.t });
        }
        rec.events.extend_from_slice(self.plant.stepper.advance());
        Ok(())
    }
}

/// How long after the planner's report of an accomplished action the plant's contact may
/// come, s: the estimator reads a contact off the drone's odometry and its own estimate of
/// the robot, which may lead the plant's by a control step or two.
pub const CONTACT_AFTER_REPORT_S: f64 = 0.1;

/// Whether the plant's `events` hold a contact of `action` on `robot` from `from` to
/// `CONTACT_AFTER_REPORT_S` after `to`.
pub fn true_contact(events: &[GameEvent], robot: u32, action: game_model::Action, from: f64, to: f64) -> bool {
    use sim_plant::GameEventKind as K;
    events.iter().any(|e| {
        (from..=to + CONTACT_AFTER_REPORT_S).contains(&e.t)
            && match (e.kind, action) {
                (K::HeadTouch { robot: r }, game_model::Action::Head) | (K::TopTouch { robot: r }, game_model::Action::Top) => r as u32 == robot,
                _ => false,
            }
    })
}

/// The estimates decisions were made on, against the truth, over a game.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct EstimateStats {
    /// Decisions on a robot.
    pub decisions: u32,
    /// Mean |error| of the target's heading after its pending turns, rad.
    pub heading_error_mean: f64,
    /// Fraction of decisions whose target's turning state was wrong.
    pub turning_mismatch: f64,
    /// Mean |error| of the target's time in period, s, and the fraction within two of the
    /// estimate's standard deviations (0.5 s when it claims none).
    pub time_in_period_error_mean: f64,
    pub time_in_period_within_2_sigma: f64,
}

impl EstimateStats {
    /// The stats of several games' decisions together.
    pub fn pooled<'a>(games: impl Iterator<Item = &'a EstimateStats>) -> EstimateStats {
        let mut sum = EstimateStats::default();
        for g in games {
            let w = f64::from(g.decisions);
            sum.decisions += g.decisions;
            sum.heading_error_mean += w * g.heading_error_mean;
            sum.turning_mismatch += w * g.turning_mismatch;
            sum.time_in_period_error_mean += w * g.time_in_period_error_mean;
            sum.time_in_period_within_2_sigma += w * g.time_in_period_within_2_sigma;
        }
        let n = f64::from(sum.decisions.max(1));
        EstimateStats {
            decisions: sum.decisions,
            heading_error_mean: sum.heading_error_mean / n,
            turning_mismatch: sum.turning_mismatch / n,
            time_in_period_error_mean: sum.time_in_period_error_mean / n,
            time_in_period_within_2_sigma: sum.time_in_period_within_2_sigma / n,
        }
    }

    pub fn of(checks: &[DecisionCheck]) -> EstimateStats {
        let n = checks.len().max(1) as f64;
        let mean = |f: &dyn Fn(&DecisionCheck) -> f64| checks.iter().map(f).sum::<f64>() / n;
        EstimateStats {
            decisions: checks.len() as u32,
            heading_error_mean: mean(&|c| c.heading_after_turn_error.abs()),
            turning_mismatch: mean(&|c| f64::from(u8::from(c.turning_mismatch))),
            time_in_period_error_mean: mean(&|c| c.time_in_period_error.abs()),
            time_in_period_within_2_sigma: mean(&|c| f64::from(u8::from(c.time_in_period_error.abs() <= 2.0 * c.time_in_period_sigma.max(0.25)))),
        }
    }
}

/// Outcome of one episode.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EpisodeResult {
    pub seed: u64,
    pub score: Score,
    /// Game time at the end, s.
    pub sim_time: f64,
    /// Times the policy was asked.
    pub decisions: u32,
    pub accomplished: u32,
    pub failed: u32,
    pub head_actions: u32,
    pub top_actions: u32,
    /// Reports checked against the true contacts, holds and delays.
    pub action_stats: ActionStats,
    /// What the decider believed of its targets against the truth.
    pub estimate_stats: EstimateStats,
    /// The estimator's tracks against the robots in the arena, at every sensor step.
    pub tracking: crate::tracking::TrackerMetrics,
    /// Final true state of every robot: x, y, heading, status code.
    pub final_robots: Vec<[f64; 4]>,
}

/// Optional recording of an episode for pictures and inspection.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Trace {
    /// Sampling interval of the paths, s.
    pub interval: f64,
    /// Per robot: (x, y) samples.
    pub robots: Vec<Vec<[f64; 2]>>,
    /// Drone (x, y, z) samples.
    pub drone: Vec<[f64; 3]>,
    pub events: Vec<GameEvent>,
    pub actions: Vec<ActionRecord>,
}

/// Runs one game of `cfg.rules.arena.duration` seconds (or until no robot can move), with
/// the decisions carried out as `cfg.execution` says.
pub fn run_episode(cfg: &LoopConfig, seed: u64, spec: &PolicySpec, trace: Option<&mut Trace>) -> Result<EpisodeResult, LoopError> {
    match cfg.execution {
        Execution::ClosedLoop => run_closed_loop(cfg, seed, spec, trace),
        Execution::Ideal => Ok(crate::ideal::run_ideal_episode(cfg, seed, spec, trace)),
    }
}

/// One game of the node set's steppers in lockstep.
fn run_closed_loop(cfg: &LoopConfig, seed: u64, spec: &PolicySpec, mut trace: Option<&mut Trace>) -> Result<EpisodeResult, LoopError> {
    let mut set = cfg.node_set(spec, seed);
    let mut log = ActionLog::default();
    let dt = cfg.control().dt();
    let trace_every = (0.5 / dt).round().max(1.0) as u64;
    if let Some(tr) = trace.as_deref_mut() {
        tr.interval = trace_every as f64 * dt;
        tr.robots = vec![Vec::new(); set.plant.stepper.world().robots.len()];
    }
    let mut step: u64 = 0;
    let mut rec = StepRecord::default();
    let mut checks = Vec::new();
    let mut tracking = crate::tracking::TrackScorer::new(crate::tracking::MATCH_THRESHOLD_M);
    while !set.plant.stepper.finished() {
        set.step(&mut rec)?;
        checks.extend_from_slice(&rec.checks);
        for (truth, est) in &rec.tracking {
            tracking.frame_msgs(truth, est);
        }
        for d in &rec.decisions {
            log.decision(d);
        }
        for s in &rec.statuses {
            log.status(s);
        }
        step += 1;
        if let Some(tr) = trace.as_deref_mut() {
            if step.is_multiple_of(trace_every) {
                let world = set.plant.stepper.world();
                for (path, r) in tr.robots.iter_mut().zip(&world.robots) {
                    path.push([r.pos.x, r.pos.y]);
                }
                let p = world.drone.pos;
                tr.drone.push([p.x, p.y, p.z]);
            }
        }
    }
    let world = set.plant.stepper.world();
    let records = log.records();
    let counts = ActionLog::counts(&records);
    let action_stats = ActionStats::of(&records, |robot, action, from, to| true_contact(world.events(), robot, action, from, to));
    if let Some(tr) = trace {
        tr.events = world.events().to_vec();
        tr.actions = records;
    }
    Ok(EpisodeResult {
        seed,
        score: world.score(),
        sim_time: world.t,
        decisions: set.decider.stepper.pacer().policy_calls,
        accomplished: counts.accomplished,
        failed: counts.failed,
        head_actions: counts.head,
        top_actions: counts.top,
        action_stats,
        estimate_stats: EstimateStats::of(&checks),
        tracking: tracking.finish(),
        final_robots: world.robots.iter().map(|r| [r.pos.x, r.pos.y, r.heading(), f64::from(r.status.code())]).collect(),
    })
}
