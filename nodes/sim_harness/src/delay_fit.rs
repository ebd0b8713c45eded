//! Fitting the action-delay predictor (paper Sec. VI, eqs. 24-25) by flying the real
//! planner, estimator, sensor and drone model at sampled distances, as fast as possible
//! (no hold), and measuring the time from decision to the true contact in the plant. Each
//! flight runs the node set's steppers in process, with one scripted decision in place of
//! the decider.

use nalgebra::{Vector2, Vector3};
use rand::Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use game_model::interfaces::{ActionOutcome, Decision, ObstacleEstimate};
use game_model::rng::{child, stream, Stream};
use game_model::{Action, ActionDelayPredictor, GroundRobot, ObstacleRobot, RobotStatus, Rules};
use pipeline::convert;
use pipeline::stepper::{Ports, Stepper};
use pipeline::topics;
use shepherd_msgs::shepherd_msgs::msg as sm;
use sim_plant::{Drone, GameEventKind, World};

use crate::game::{LoopConfig, NodeSet, StepRecord, CONTACT_AFTER_REPORT_S};

/// The delay fit's decider: one decision at the first arena state, then "wait" whenever
/// the planner is idle again (so that the loop runs on while the plant's contact comes).
struct OneDecision {
    target: u32,
    action: Action,
    sent: bool,
    decisions: Vec<sm::Decision>,
    bad: Vec<pipeline::BadInput>,
}

impl OneDecision {
    fn state(&mut self, m: &sm::ArenaState) {
        let t = convert::seconds(&m.header.stamp);
        let d = if self.sent { Decision::wait(t) } else { Decision { t, target: Some(self.target), action: self.action, predicted_delay: 0.0, expected_reward: 0.0 } };
        self.decisions.push(convert::decision_msg(&d, "delay-fit"));
        self.sent = true;
    }
}

impl Stepper for OneDecision {
    fn ports(p: &mut Ports<Self>) {
        p.input(&topics::ARENA_STATE, OneDecision::state).output(&topics::DECISION, |s| &mut s.decisions);
    }
    fn bad(&mut self) -> &mut Vec<pipeline::BadInput> {
        &mut self.bad
    }
}

/// One measured flight.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DelaySample {
    /// Horizontal drone-target distance at the decision, m.
    pub distance: f64,
    pub action: Action,
    /// Cruise, track, approach durations, s.
    pub phases: [f64; 3],
    /// Decision to true contact, s (t_a of eq. 24).
    pub delay: f64,
    /// Where the drone and the target were at the decision, and the obstacle robots, m;
    /// the target's heading, rad, and the game time of the decision, s.
    pub drone: [f64; 2],
    pub target: [f64; 2],
    pub heading: f64,
    pub t: f64,
    pub obstacles: Vec<[f64; 2]>,
    /// The path's clearance from the obstacle robots as the fitted predictor reads it, m.
    pub clearance: f64,
}

impl DelaySample {
    fn obstacle_estimates(&self) -> Vec<ObstacleEstimate> {
        self.obstacles.iter().enumerate().map(|(id, p)| ObstacleEstimate { id: id as u32, pos: Vector2::new(p[0], p[1]), vel: Vector2::zeros() }).collect()
    }

    /// The target as a decider would predict it at the decision (noise-free).
    fn target_model(&self, rules: &Rules) -> GroundRobot {
        GroundRobot::natural(0, Vector2::new(self.target[0], self.target[1]), self.heading, self.t, &rules.robots, stream(0, Stream::Scenario, 0)).noise_free()
    }

    fn drone_xy(&self) -> Vector2<f64> {
        Vector2::new(self.drone[0], self.drone[1])
    }

    /// What `p` predicts for this flight.
    pub fn predicted(&self, rules: &Rules, p: &ActionDelayPredictor) -> f64 {
        p.predict_flight(rules, self.drone_xy(), &self.target_model(rules), self.t, &self.obstacle_estimates(), self.action)
    }
}

/// How the predictor is fitted.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FitOptions {
    /// Fraction of the fitting flights the prediction must cover (eq. 25).
    pub quantile: f64,
    /// Fit a detour term on the path's clearance from the obstacle robots' predicted
    /// positions, so that a clear path is predicted short; without it, one quantile of all
    /// flights lifts every prediction.
    pub obstacle_feature: bool,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions { quantile: 0.97, obstacle_feature: true }
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct FitReport {
    pub predictor: ActionDelayPredictor,
    pub options: FitOptions,
    /// Fraction of fitting flights whose delay the prediction covers.
    pub coverage_fit: f64,
    /// Same on fresh flights never used for fitting (eq. 25 asks it of every flight; the
    /// project asks >= 0.95).
    pub coverage_fresh: f64,
    /// Of the fresh flights: those whose path the predictor reads as clear (no detour
    /// predicted), and the others; their coverage.
    pub flights_fresh_clear: usize,
    pub coverage_fresh_clear: f64,
    pub coverage_fresh_obstructed: f64,
    /// Mean of predicted minus flown delay over the fresh flights, and over the clear ones, s.
    pub excess_fresh_s: f64,
    pub excess_fresh_clear_s: f64,
    pub flights_fit: usize,
    pub flights_fresh: usize,
    /// Flights that ended without a true contact (excluded from the fit).
    pub failures: usize,
    pub fresh_samples: Vec<DelaySample>,
}

/// Flies one random scenario; `None` if no true contact happened.
pub fn measure_one(cfg: &LoopConfig, seed: u64, index: u64) -> Option<DelaySample> {
    let rules = &cfg.rules;
    let rr = &rules.robots;
    let mut rng = stream(seed, Stream::DelayFit, index);
    let action = if index.is_multiple_of(2) { Action::Head } else { Action::Top };
    let size = rules.arena.size;
    let robot_pos = Vector2::new(rng.gen_range(3.0..size - 3.0), rng.gen_range(3.0..size - 3.0));
    let heading = rng.gen_range(0.0..std::f64::consts::TAU);
    let t0 = rr.reversal_interval * rng.gen_range(1..10) as f64 + rng.gen_range(0.0..rr.reversal_interval);
    let robot = GroundRobot::natural(0, robot_pos, heading, t0, rr, child(&mut rng));
    let drone_xy = Vector2::new(rng.gen_range(0.5..size - 0.5), rng.gen_range(0.5..size - 0.5));
    let mut drone = Drone::landed_at(drone_xy);
    drone.pos = Vector3::new(drone_xy.x, drone_xy.y, cfg.planner_params().cruise_altitude);
    let mut obstacles = ObstacleRobot::start_all(&rules.obstacles);
    let phase = rng.gen_range(0.0..std::f64::consts::TAU);
    for o in &mut obstacles {
        o.angle += phase;
    }
    let obstacles_at_decision = obstacles.iter().map(|o| o.position(&rules.obstacles, &rules.arena)).map(|p| [p.x, p.y]).collect();
    let mut solo = rules.clone();
    solo.robots.count = 1;
    let world = World::from_parts(solo.clone(), t0, vec![robot], obstacles, drone);
    let start_ns = world.t_ns;
    let sensor = cfg.sensor(seed ^ index.rotate_left(17), start_ns);
    let mut params = cfg.nodes.trajectory_planner.clone();
    params.planner.hold = false;
    let mut set = NodeSet::new(cfg.plant_of(world), sensor, cfg.estimator(&solo, start_ns), OneDecision { target: 0, action, sent: false, decisions: Vec::new(), bad: Vec::new() }, cfg.planner(&solo, &params));
    let distance = (drone_xy - robot_pos).norm();
    let mut contact: Option<f64> = None;
    let mut reported: Option<game_model::interfaces::PlannerStatus> = None;
    let mut rec = StepRecord::default();
    while set.plant.stepper.world().t < t0 + 90.0 {
        set.step(&mut rec).ok()?;
        // A step's outcome is decided before its own contacts, and the estimator may read a
        // contact off the odometry a step before the plant makes it: the contact may come
        // up to `CONTACT_AFTER_REPORT_S` after the report.
        if reported.is_none() {
            if let Some(status) = rec.statuses.iter().find(|s| s.outcome != sm::PlannerStatus::OUTCOME_IN_PROGRESS) {
                let status = convert::status_from(status).ok()?;
                if status.outcome != ActionOutcome::Accomplished {
                    return None;
                }
                reported = Some(status);
            }
        }
        for e in &rec.events {
            let hit = matches!((e.kind, action), (GameEventKind::HeadTouch { .. }, Action::Head) | (GameEventKind::TopTouch { .. }, Action::Top));
            if hit && contact.is_none() {
                contact = Some(e.t);
            }
        }
        if let Some(status) = reported {
            if let Some(c) = contact {
                return Some(DelaySample {
                    distance,
                    action,
                    phases: status.phase_durations,
                    delay: c - t0,
                    drone: [drone_xy.x, drone_xy.y],
                    target: [robot_pos.x, robot_pos.y],
                    heading,
                    t: t0,
                    obstacles: obstacles_at_decision,
                    clearance: f64::INFINITY,
                });
            }
            if set.plant.stepper.world().t > status.t + CONTACT_AFTER_REPORT_S {
                return None;
            }
        }
        if set.plant.stepper.world().robots[0].status != RobotStatus::Active {
            return None;
        }
    }
    None
}

fn quantile(mut v: Vec<f64>, q: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let i = ((v.len() as f64 - 1.0) * q).ceil() as usize;
    v[i.min(v.len() - 1)]
}

/// Fraction of `s` whose delay `p` covers (eq. 25).
fn covered<'a>(rules: &Rules, p: &ActionDelayPredictor, s: impl Iterator<Item = &'a DelaySample>) -> f64 {
    let (n, ok) = s.fold((0usize, 0usize), |(n, ok), x| (n + 1, ok + usize::from(x.predicted(rules, p) >= x.delay)));
    if n == 0 {
        0.0
    } else {
        ok as f64 / n as f64
    }
}

/// The pinball (quantile) loss of predicting `r` by `a` at quantile `q`.
fn pinball(r: &[f64], a: f64, q: f64) -> f64 {
    r.iter().map(|&x| if x >= a { q * (x - a) } else { (1.0 - q) * (a - x) }).sum()
}

/// Clearances the detour term's knee is tried at, m, and detour slopes, s/m.
const KNEES_M: [f64; 7] = [1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0];
const DETOUR_SLOPE_STEP: f64 = 0.1;
const DETOUR_SLOPE_MAX: f64 = 10.0;

/// Fits the predictor: t_cr linear in d by least squares on cruise times, t_tr and t_ap
/// as the medians of track and approach times (Table II: about constant); then, on the
/// residuals of the flights, the intercept and (with `obstacle_feature`) the detour term
/// max(0, c0 - clearance) * k by quantile regression at `quantile` (the pinball loss over a
/// grid of knees c0 and slopes k), so that the prediction covers that fraction of the
/// fitting flights (eq. 25: the prediction must not be shorter than the real delay) and a
/// clear path is not charged for the obstacle robots' detours.
pub fn fit(cfg: &LoopConfig, flights: usize, seed: u64, options: FitOptions) -> FitReport {
    let rules = &cfg.rules;
    let run = |base: u64| -> (Vec<DelaySample>, usize) {
        let all: Vec<Option<DelaySample>> = (0..flights as u64).into_par_iter().map(|i| measure_one(cfg, seed, base + i)).collect();
        let failures = all.iter().filter(|s| s.is_none()).count();
        (all.into_iter().flatten().collect(), failures)
    };
    let (mut samples, failures_fit) = run(0);
    let (mut fresh, failures_fresh) = run(1 << 32);
    let n = samples.len().max(1) as f64;
    let (sx, sy) = samples.iter().fold((0.0, 0.0), |(a, b), s| (a + s.distance, b + s.phases[0]));
    let (mx, my) = (sx / n, sy / n);
    let (sxy, sxx) = samples.iter().fold((0.0, 0.0), |(a, b), s| (a + (s.distance - mx) * (s.phases[0] - my), b + (s.distance - mx).powi(2)));
    let slope = if sxx > 0.0 { (sxy / sxx).max(0.0) } else { 0.0 };
    let track = quantile(samples.iter().map(|s| s.phases[1]).collect(), 0.5);
    let ap = |a: Action| quantile(samples.iter().filter(|s| s.action == a).map(|s| s.phases[2]).collect(), 0.5);
    let mut p = ActionDelayPredictor { cruise_intercept_s: 0.0, cruise_s_per_m: slope, track_s: track, approach_head_s: ap(Action::Head), approach_top_s: ap(Action::Top), detour_clearance_m: 0.0, detour_s_per_m: 0.0 };
    // The clearance depends only on the timing fitted so far (not on what is fitted next).
    for s in samples.iter_mut().chain(fresh.iter_mut()) {
        s.clearance = p.path_clearance(rules, s.drone_xy(), &s.target_model(rules), s.t, &s.obstacle_estimates(), s.action);
    }
    let residual: Vec<f64> = samples.iter().map(|s| s.delay - p.predict(s.distance, s.action)).collect();
    let q = options.quantile;
    let (mut knee, mut k, mut a) = (0.0, 0.0, quantile(residual.clone(), q));
    if options.obstacle_feature && rules.obstacles.count > 0 {
        let mut best = pinball(&residual, a, q);
        for &c0 in &KNEES_M {
            let h: Vec<f64> = samples.iter().map(|s| (c0 - s.clearance).max(0.0)).collect();
            for step in 1..=(DETOUR_SLOPE_MAX / DETOUR_SLOPE_STEP) as usize {
                let slope = step as f64 * DETOUR_SLOPE_STEP;
                let r: Vec<f64> = residual.iter().zip(&h).map(|(r, h)| r - slope * h).collect();
                let intercept = quantile(r.clone(), q);
                let loss = pinball(&r, intercept, q);
                if loss < best {
                    (best, knee, k, a) = (loss, c0, slope, intercept);
                }
            }
        }
    }
    p.cruise_intercept_s = a.max(0.0);
    p.detour_clearance_m = knee;
    p.detour_s_per_m = k;
    let clear = |s: &&DelaySample| p.detour_s(s.clearance) == 0.0;
    let excess = |v: Vec<&DelaySample>| if v.is_empty() { 0.0 } else { v.iter().map(|s| s.predicted(rules, &p) - s.delay).sum::<f64>() / v.len() as f64 };
    FitReport {
        coverage_fit: covered(rules, &p, samples.iter()),
        coverage_fresh: covered(rules, &p, fresh.iter()),
        flights_fresh_clear: fresh.iter().filter(clear).count(),
        coverage_fresh_clear: covered(rules, &p, fresh.iter().filter(clear)),
        coverage_fresh_obstructed: covered(rules, &p, fresh.iter().filter(|s| !clear(s))),
        excess_fresh_s: excess(fresh.iter().collect()),
        excess_fresh_clear_s: excess(fresh.iter().filter(clear).collect()),
        flights_fit: samples.len(),
        flights_fresh: fresh.len(),
        failures: failures_fit + failures_fresh,
        options,
        predictor: p,
        fresh_samples: fresh,
    }
}
