//! The headless closed loop: plant -> sensor -> estimator -> decider -> planner -> drone ->
//! plant, composed in process from the same cores the nodes wrap, with no DDS.

use serde::{Deserialize, Serialize};

use arena_estimator::{ArenaEstimator, EstimatorParams};
use game_model::interfaces::{ActionOutcome, Decision};
use game_model::{Action, Rules};
use lut_decider::Policy;
use sim_plant::{GameEvent, Score, Sensor, SensorParams, World};
use trajectory_planner::{PlannerParams, ThreePhasePlanner};

/// Everything but the policy and the seed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LoopConfig {
    pub rules: Rules,
    pub sensor: SensorParams,
    pub estimator: EstimatorParams,
    pub planner: PlannerParams,
    /// After a decision to wait, decide again this much later, s.
    pub wait_s: f64,
}

impl LoopConfig {
    pub fn new(rules: Rules) -> LoopConfig {
        LoopConfig { rules, sensor: SensorParams::default(), estimator: EstimatorParams::default(), planner: PlannerParams::default(), wait_s: 0.5 }
    }
}

/// What happened to one action the decider chose.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ActionRecord {
    pub decision: Decision,
    pub outcome: ActionOutcome,
    /// Game time the planner reported the outcome, s.
    pub end_t: f64,
    /// Cruise, track, approach durations, s.
    pub phase_durations: [f64; 3],
}

/// Outcome of one episode.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EpisodeResult {
    pub seed: u64,
    pub score: Score,
    /// Game time at the end, s.
    pub sim_time: f64,
    pub decisions: u32,
    pub accomplished: u32,
    pub failed: u32,
    pub head_actions: u32,
    pub top_actions: u32,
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

/// Runs one game of `cfg.rules.arena.duration` seconds (or until no robot can move).
pub fn run_episode(cfg: &LoopConfig, seed: u64, policy: &mut dyn Policy, mut trace: Option<&mut Trace>) -> EpisodeResult {
    let rules = &cfg.rules;
    let mut world = World::new(rules.clone(), seed);
    let mut sensor = Sensor::new(cfg.sensor.clone(), seed);
    let mut estimator = ArenaEstimator::new(rules.clone(), cfg.estimator.clone());
    let mut planner = ThreePhasePlanner::new(rules.clone(), cfg.planner.clone());
    let dt = cfg.planner.dt();
    let trace_every = (0.5 / dt).round().max(1.0) as u64;
    if let Some(tr) = trace.as_deref_mut() {
        tr.interval = trace_every as f64 * dt;
        tr.robots = vec![Vec::new(); world.robots.len()];
    }
    let mut result = EpisodeResult {
        seed,
        score: Score::default(),
        sim_time: 0.0,
        decisions: 0,
        accomplished: 0,
        failed: 0,
        head_actions: 0,
        top_actions: 0,
        final_robots: Vec::new(),
    };
    let mut pending: Option<Decision> = None;
    let mut next_decision = 0.0;
    let mut step: u64 = 0;
    while !world.finished() {
        let t = world.t;
        if game_model::time::is_sensor_step(step, cfg.planner.control_rate_hz, cfg.sensor.rate_hz) {
            let frame = sensor.observe(&world);
            for d in &frame.robots {
                // Detections come from the plant, so they are always well-formed here.
                estimator.on_robot_detection(d).expect("plant detections are valid");
            }
            for d in &frame.obstacles {
                estimator.on_obstacle_detection(d).expect("plant detections are valid");
            }
        }
        estimator.on_drone_state(&world.drone.state(t)).expect("plant odometry is valid");
        let arena = estimator.estimate(t);
        if planner.is_idle() && t >= next_decision {
            let d = policy.decide(&arena);
            result.decisions += 1;
            if d.target.is_some() && d.action != Action::None {
                planner.set_decision(&d).expect("policies choose robots of the game");
                pending = Some(d);
            } else {
                next_decision = t + cfg.wait_s;
            }
        }
        let (sp, status) = planner.tick(t, &arena.drone, &arena);
        if status.outcome != ActionOutcome::InProgress {
            if let Some(d) = pending.take() {
                if status.outcome == ActionOutcome::Accomplished {
                    result.accomplished += 1;
                    match d.action {
                        Action::Head => result.head_actions += 1,
                        _ => result.top_actions += 1,
                    }
                    if let Some(target) = d.target {
                        estimator.on_action_accomplished(target, d.action, t);
                    }
                } else {
                    result.failed += 1;
                }
                if let Some(tr) = trace.as_deref_mut() {
                    tr.actions.push(ActionRecord { decision: d, outcome: status.outcome, end_t: t, phase_durations: status.phase_durations });
                }
            }
        }
        world.step(&sp, dt);
        step += 1;
        if let Some(tr) = trace.as_deref_mut() {
            if step % trace_every == 0 {
                for (path, r) in tr.robots.iter_mut().zip(&world.robots) {
                    path.push([r.pos.x, r.pos.y]);
                }
                let p = world.drone.pos;
                tr.drone.push([p.x, p.y, p.z]);
            }
        }
    }
    if let Some(tr) = trace {
        tr.events = world.events().to_vec();
    }
    result.score = world.score();
    result.sim_time = world.t;
    result.final_robots = world.robots.iter().map(|r| [r.pos.x, r.pos.y, r.heading(), f64::from(r.status.code())]).collect();
    result
}
