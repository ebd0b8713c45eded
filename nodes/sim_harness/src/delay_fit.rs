//! Fitting the action-delay predictor (paper Sec. VI, eqs. 24-25) by flying the real
//! planner, estimator, sensor and drone model at sampled distances, as fast as possible
//! (no hold), and measuring the time from decision to the true contact in the plant. Each
//! flight runs the node set's steppers in process, with one scripted decision in place of
//! the decider.

use nalgebra::{Vector2, Vector3};
use rand::Rng;
use rayon::prelude::*;
use serde::Serialize;

use game_model::interfaces::{ActionOutcome, Decision};
use game_model::rng::{child, stream, Stream};
use game_model::{Action, ActionDelayPredictor, GroundRobot, ObstacleRobot, RobotStatus};
use pipeline::convert;
use pipeline::decider::DeciderOutput;
use pipeline::plant::PlantStepper;
use shepherd_msgs::shepherd_msgs::msg as sm;
use sim_plant::{Drone, GameEventKind, Sensor, World};

use crate::game::{DecisionSource, LoopConfig, NodeSet, StepRecord};

/// The delay fit's decider: one decision at the first arena state, then none.
struct OneDecision {
    target: u32,
    action: Action,
    sent: bool,
}

impl DecisionSource for OneDecision {
    fn state(&mut self, m: &sm::ArenaState, out: &mut DeciderOutput) {
        if !self.sent {
            let t = convert::seconds(&m.header.stamp);
            out.decisions.push(convert::decision_msg(&Decision { t, target: Some(self.target), action: self.action, predicted_delay: 0.0, expected_reward: 0.0 }, "delay-fit"));
            self.sent = true;
        }
    }
    fn status(&mut self, _: &sm::PlannerStatus, _: &mut DeciderOutput) {}
}

/// One measured flight.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct DelaySample {
    /// Horizontal drone-target distance at the decision, m.
    pub distance: f64,
    pub action: Action,
    /// Cruise, track, approach durations, s.
    pub phases: [f64; 3],
    /// Decision to true contact, s (t_a of eq. 24).
    pub delay: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct FitReport {
    pub predictor: ActionDelayPredictor,
    /// Fraction of fitting flights whose delay the prediction covers.
    pub coverage_fit: f64,
    /// Same on fresh flights never used for fitting (the issue asks >= 0.95).
    pub coverage_fresh: f64,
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
    drone.pos = Vector3::new(drone_xy.x, drone_xy.y, cfg.planner.cruise_altitude);
    let mut obstacles = ObstacleRobot::start_all(&rules.obstacles);
    let phase = rng.gen_range(0.0..std::f64::consts::TAU);
    for o in &mut obstacles {
        o.angle += phase;
    }
    let mut solo = rules.clone();
    solo.robots.count = 1;
    let world = World::from_parts(solo.clone(), t0, vec![robot], obstacles, drone);
    let start_ns = world.t_ns;
    let sensor = Sensor::new(cfg.sensor.clone(), seed ^ index.rotate_left(17));
    let mut params = cfg.planner.clone();
    params.hold = false;
    let mut set = NodeSet::new(PlantStepper::new(world, sensor, params.control_rate_hz, true), cfg.estimator(&solo, start_ns), OneDecision { target: 0, action, sent: false }, cfg.planner(&solo, params));
    let distance = (drone_xy - robot_pos).norm();
    let mut contact: Option<f64> = None;
    let mut rec = StepRecord::default();
    while set.plant.world().t < t0 + 90.0 {
        set.step(&mut rec).ok()?;
        // The outcome of this step was decided before its own contacts (the planner sees
        // a contact one step later).
        if let Some(status) = rec.statuses.iter().find(|s| s.outcome != sm::PlannerStatus::OUTCOME_IN_PROGRESS) {
            let status = convert::status_from(status).ok()?;
            let delay = contact? - t0;
            return (status.outcome == ActionOutcome::Accomplished).then_some(DelaySample { distance, action, phases: status.phase_durations, delay });
        }
        for e in &rec.events {
            let hit = matches!((e.kind, action), (GameEventKind::HeadTouch { .. }, Action::Head) | (GameEventKind::TopTouch { .. }, Action::Top));
            if hit && contact.is_none() {
                contact = Some(e.t);
            }
        }
        if set.plant.world().robots[0].status != RobotStatus::Active {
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

fn covered(p: &ActionDelayPredictor, s: &[DelaySample]) -> f64 {
    if s.is_empty() {
        return 0.0;
    }
    s.iter().filter(|x| p.predict(x.distance, x.action) >= x.delay).count() as f64 / s.len() as f64
}

/// Fits the predictor: t_cr linear in d by least squares on cruise times, t_tr and t_ap
/// as the medians of track and approach times (Table II: about constant), then the
/// intercept raised so that the whole prediction covers a fraction `q` of the fitting
/// flights (eq. 25: the prediction must not be shorter than the real delay).
pub fn fit(cfg: &LoopConfig, flights: usize, seed: u64, q: f64) -> FitReport {
    let run = |base: u64| -> (Vec<DelaySample>, usize) {
        let all: Vec<Option<DelaySample>> = (0..flights as u64).into_par_iter().map(|i| measure_one(cfg, seed, base + i)).collect();
        let failures = all.iter().filter(|s| s.is_none()).count();
        (all.into_iter().flatten().collect(), failures)
    };
    let (samples, failures_fit) = run(0);
    let (fresh, failures_fresh) = run(1 << 32);
    let n = samples.len().max(1) as f64;
    let (sx, sy) = samples.iter().fold((0.0, 0.0), |(a, b), s| (a + s.distance, b + s.phases[0]));
    let (mx, my) = (sx / n, sy / n);
    let (sxy, sxx) = samples.iter().fold((0.0, 0.0), |(a, b), s| (a + (s.distance - mx) * (s.phases[0] - my), b + (s.distance - mx).powi(2)));
    let slope = if sxx > 0.0 { (sxy / sxx).max(0.0) } else { 0.0 };
    let intercept = (my - slope * mx).max(0.0);
    let track = quantile(samples.iter().map(|s| s.phases[1]).collect(), 0.5);
    let ap = |a: Action| quantile(samples.iter().filter(|s| s.action == a).map(|s| s.phases[2]).collect(), 0.5);
    let mut p = ActionDelayPredictor { cruise_intercept_s: intercept, cruise_s_per_m: slope, track_s: track, approach_head_s: ap(Action::Head), approach_top_s: ap(Action::Top) };
    let residual = quantile(samples.iter().map(|s| s.delay - p.predict(s.distance, s.action)).collect(), q);
    p.cruise_intercept_s = (p.cruise_intercept_s + residual).max(0.0);
    FitReport {
        coverage_fit: covered(&p, &samples),
        coverage_fresh: covered(&p, &fresh),
        flights_fit: samples.len(),
        flights_fresh: fresh.len(),
        failures: failures_fit + failures_fresh,
        predictor: p,
        fresh_samples: fresh,
    }
}
