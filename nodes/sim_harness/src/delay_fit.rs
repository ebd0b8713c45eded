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
        let d = if self.sent { Decision::wait(t) } else { Decision::act(t, self.target, self.action, 0.0, 0.0) };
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
    let world = World::from_parts(solo, t0, vec![robot], obstacles, drone);
    let distance = (drone_xy - robot_pos).norm();
    let flown = fly_one(cfg, world, action, seed ^ index.rotate_left(17))?;
    Some(DelaySample {
        distance,
        action,
        phases: flown.status.phase_durations,
        delay: flown.contact - t0,
        drone: [drone_xy.x, drone_xy.y],
        target: [robot_pos.x, robot_pos.y],
        heading,
        t: t0,
        obstacles: obstacles_at_decision,
        clearance: f64::INFINITY,
    })
}

/// A flight of [`fly_one`]: the planner's report and the plant's true contact.
#[derive(Clone, Copy, Debug)]
pub struct Flown {
    pub status: game_model::interfaces::PlannerStatus,
    /// Game time of the true contact, s.
    pub contact: f64,
    /// The plant's score at the end (its obstacle clearance, collisions).
    pub score: sim_plant::Score,
}

/// Flies `action` on robot 0 of `world` (one robot; the decision at the world's start, the
/// planner's hold off) through the node set's steppers, the sensor seeded with `sensor_seed`;
/// `None` unless the planner reports it accomplished and the plant makes the contact.
pub fn fly_one(cfg: &LoopConfig, world: World, action: Action, sensor_seed: u64) -> Option<Flown> {
    let solo = world.rules.clone();
    let t0 = world.t;
    let start_ns = world.t_ns;
    let sensor = cfg.sensor(sensor_seed, start_ns);
    let mut params = cfg.nodes.trajectory_planner.clone();
    params.planner.hold = false;
    let mut set = NodeSet::new(cfg.plant_of(world), sensor, cfg.estimator(&solo, start_ns), OneDecision { target: 0, action, sent: false, decisions: Vec::new(), bad: Vec::new() }, cfg.planner(&solo, &params));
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
                return Some(Flown { status, contact: c, score: set.plant.stepper.world().score() });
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

/// The flights of recorded games, as delay samples (`shepherd delay fit --bags`).
#[derive(Clone, Debug, Default, Serialize)]
pub struct RecordedFlights {
    pub samples: Vec<DelaySample>,
    /// Accomplished actions in the bags.
    pub accomplished: usize,
    /// Of them, those left out: no arena state recorded at the decision's stamp, its target
    /// not in it, or a non-finite or non-positive delay.
    pub unmatched: usize,
}

impl RecordedFlights {
    pub fn extend(&mut self, other: RecordedFlights) {
        self.samples.extend(other.samples);
        self.accomplished += other.accomplished;
        self.unmatched += other.unmatched;
    }
}

/// Each accomplished action of a recorded game as a flight, for the fit on a real (or
/// emulated) flight stack: the geometry from the arena state the decision answered (the
/// estimate's drone, target and obstacle robots at the decision's stamp), the phases and the
/// delay from the planner's report of it, with the hold for the due time (eq. 25) taken out
/// of both, so that it is the fastest flight the in-process fit flies. The delay ends at the
/// planner's report, not at the plant's contact (which a real vehicle's bag does not have;
/// in process the contact comes at most `CONTACT_AFTER_REPORT_S` after the report).
pub fn samples_from_bag(contents: &rosbag::BagContents) -> RecordedFlights {
    use game_model::time::to_nanos;
    let records: Vec<_> = crate::eval::actions(contents).into_iter().filter(|r| r.outcome == ActionOutcome::Accomplished).collect();
    let wanted: std::collections::BTreeSet<i64> = records.iter().map(|r| to_nanos(r.decision.t)).collect();
    let mut states: std::collections::BTreeMap<i64, sm::ArenaState> = std::collections::BTreeMap::new();
    for m in &contents.messages {
        if let Some(st) = crate::eval::on(m, &topics::ARENA_STATE) {
            let k = st.header.stamp.to_nanos();
            if wanted.contains(&k) {
                states.entry(k).or_insert(st);
            }
        }
    }
    let mut out = RecordedFlights { accomplished: records.len(), ..Default::default() };
    for r in &records {
        let state = states.get(&to_nanos(r.decision.t));
        let target = state.and_then(|st| r.decision.target.and_then(|id| st.robots.iter().find(|x| u32::from(x.id) == id)));
        let (Some(st), Some(target)) = (state, target) else {
            out.unmatched += 1;
            continue;
        };
        let hold = r.hold_s.clamp(0.0, r.phase_durations[1].max(0.0));
        let delay = r.end_t - r.decision.t - hold;
        let phases = [r.phase_durations[0], r.phase_durations[1] - hold, r.phase_durations[2]];
        let drone = [st.drone_position.x, st.drone_position.y];
        let at = [target.x, target.y];
        let finite = drone.iter().chain(&at).chain(&phases).all(|x| x.is_finite()) && target.heading.is_finite();
        if !(finite && delay.is_finite() && delay > 0.0) {
            out.unmatched += 1;
            continue;
        }
        out.samples.push(DelaySample {
            distance: (drone[0] - at[0]).hypot(drone[1] - at[1]),
            action: r.decision.action,
            phases,
            delay,
            drone,
            target: at,
            heading: target.heading,
            t: r.decision.t,
            obstacles: st.obstacles.iter().filter(|o| o.x.is_finite() && o.y.is_finite()).map(|o| [o.x, o.y]).collect(),
            clearance: f64::INFINITY,
        });
    }
    out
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

/// How `p` does on `flights`: the fraction it covers (eq. 25), and its mean of predicted
/// minus flown delay, s.
pub fn check(rules: &Rules, p: &ActionDelayPredictor, flights: &[DelaySample]) -> (f64, f64) {
    let excess = if flights.is_empty() { 0.0 } else { flights.iter().map(|s| s.predicted(rules, p) - s.delay).sum::<f64>() / flights.len() as f64 };
    (covered(rules, p, flights.iter()), excess)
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
    // The delay is the flight's: it is flown with the oracle's ids (a flight names its
    // target by the game's robot number), whatever sensing the games use.
    let cfg = &cfg.with_sensor(game_model::SensorModel::Oracle);
    let run = |base: u64| -> (Vec<DelaySample>, usize) {
        let all: Vec<Option<DelaySample>> = (0..flights as u64).into_par_iter().map(|i| measure_one(cfg, seed, base + i)).collect();
        let failures = all.iter().filter(|s| s.is_none()).count();
        (all.into_iter().flatten().collect(), failures)
    };
    let (samples, failures_fit) = run(0);
    let (fresh, failures_fresh) = run(1 << 32);
    fit_samples(&cfg.rules, samples, fresh, failures_fit + failures_fresh, options)
}

/// The fit of [`fit`] on given flights: `samples` to fit, `fresh` to check it (flown in
/// process, or read from recorded games by [`samples_from_bag`]); `failures` is only
/// reported.
pub fn fit_samples(rules: &Rules, mut samples: Vec<DelaySample>, mut fresh: Vec<DelaySample>, failures: usize, options: FitOptions) -> FitReport {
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
        failures,
        options,
        predictor: p,
        fresh_samples: fresh,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rosbag::{BagContents, StoredMessage};
    use shepherd_msgs::builtin_interfaces::msg::Time;

    fn stored<M: serde::Serialize>(topic: &str, m: &M) -> StoredMessage {
        let mut data = vec![0, 1, 0, 0];
        data.extend(node_runtime::raw::encode(m));
        StoredMessage { topic: topic.into(), type_name: String::new(), sequence: 0, log_time: 0, publish_time: 0, data }
    }

    fn state(t_ns: i64, drone: [f64; 2], robots: &[(u8, f64, f64, f64)]) -> sm::ArenaState {
        let mut s = sm::ArenaState::default();
        s.header.stamp = Time::from_nanos(t_ns);
        s.drone_position.x = drone[0];
        s.drone_position.y = drone[1];
        s.robots = robots.iter().map(|&(id, x, y, heading)| sm::RobotState { id, x, y, heading, ..Default::default() }).collect();
        s.obstacles = vec![sm::ObstacleState { id: 0, x: 15.0, y: 15.0, ..Default::default() }];
        s
    }

    fn decision(t_ns: i64, target: u8, action: u8) -> sm::Decision {
        let mut d = sm::Decision { has_target: true, target, action, predicted_delay: 4.0, ..Default::default() };
        d.header.stamp = Time::from_nanos(t_ns);
        d
    }

    fn report(t_ns: i64, decided_ns: i64, outcome: u8, phases: [f64; 3], hold: f64) -> sm::PlannerStatus {
        let mut s = sm::PlannerStatus { outcome, decision_stamp: Time::from_nanos(decided_ns), cruise_duration: phases[0], track_duration: phases[1], approach_duration: phases[2], hold_duration: hold, ..Default::default() };
        s.header.stamp = Time::from_nanos(t_ns);
        s
    }

    /// Worked by hand: a head block decided at 10 s on robot 3, 5 m from the drone (3-4-5),
    /// reported at 16 s after a 1 s hold: a 5 s flight whose track lost the hold; a top touch
    /// on robot 4 whose arena state was not recorded is left out, and a failed one is no
    /// flight.
    #[test]
    fn recorded_actions_become_flights_without_their_hold() {
        let s = |t: f64| (t * 1e9) as i64;
        let (st, dec, rep) = (&topics::ARENA_STATE.resolved("/"), &topics::DECISION.resolved("/"), &topics::PLANNER_STATUS.resolved("/"));
        let messages = vec![
            stored(st, &state(s(10.0), [2.0, 2.0], &[(3, 5.0, 6.0, 1.5), (4, 9.0, 9.0, 0.0)])),
            stored(dec, &decision(s(10.0), 3, sm::Decision::ACTION_HEAD)),
            stored(rep, &report(s(16.0), s(10.0), sm::PlannerStatus::OUTCOME_ACCOMPLISHED, [3.0, 2.5, 0.5], 1.0)),
            stored(dec, &decision(s(20.0), 4, sm::Decision::ACTION_TOP)),
            stored(rep, &report(s(24.0), s(20.0), sm::PlannerStatus::OUTCOME_ACCOMPLISHED, [2.0, 1.0, 0.4], 0.0)),
            stored(st, &state(s(30.0), [2.0, 2.0], &[(4, 9.0, 9.0, 0.0)])),
            stored(dec, &decision(s(30.0), 4, sm::Decision::ACTION_TOP)),
            stored(rep, &report(s(33.0), s(30.0), sm::PlannerStatus::OUTCOME_TARGET_GONE, [2.0, 1.0, 0.0], 0.0)),
        ];
        let f = samples_from_bag(&BagContents { messages, ..Default::default() });
        assert_eq!((f.accomplished, f.unmatched, f.samples.len()), (2, 1, 1));
        let x = &f.samples[0];
        assert_eq!((x.action, x.distance, x.delay, x.phases, x.t), (Action::Head, 5.0, 5.0, [3.0, 1.5, 0.5], 10.0));
        assert_eq!((x.drone, x.target, x.heading, x.obstacles.clone()), ([2.0, 2.0], [5.0, 6.0], 1.5, vec![[15.0, 15.0]]));
    }

    /// Flights whose phases are exactly t_cr = 0.4 s/m * d, t_tr = 1 s, t_ap = 0.8 s (head)
    /// or 0.5 s (top), with no obstacle robots: the fit gives those numbers back, with no
    /// intercept, and covers every flight.
    #[test]
    fn the_fit_on_given_flights_recovers_their_timing() {
        let mut rules = Rules::paper();
        rules.obstacles.count = 0;
        let flight = |i: usize| {
            let d = 1.0 + i as f64 * 0.25;
            let action = if i % 2 == 0 { Action::Head } else { Action::Top };
            let ap = if action == Action::Head { 0.8 } else { 0.5 };
            DelaySample { distance: d, action, phases: [0.4 * d, 1.0, ap], delay: 0.4 * d + 1.0 + ap, drone: [2.0, 10.0], target: [2.0 + d, 10.0], heading: 0.0, t: 5.0, obstacles: vec![], clearance: f64::INFINITY }
        };
        let samples: Vec<DelaySample> = (0..40).map(flight).collect();
        let fresh: Vec<DelaySample> = (0..40).map(|i| flight(i + 1)).collect();
        let r = fit_samples(&rules, samples, fresh, 0, FitOptions { quantile: 0.97, obstacle_feature: true });
        let p = &r.predictor;
        assert!((p.cruise_s_per_m - 0.4).abs() < 1e-9 && p.cruise_intercept_s.abs() < 1e-9, "{p:?}");
        assert_eq!((p.track_s, p.approach_head_s, p.approach_top_s, p.detour_s_per_m), (1.0, 0.8, 0.5, 0.0));
        assert!(r.coverage_fit >= 0.97 && r.coverage_fresh >= 0.95, "{r:?}");
        assert_eq!((r.flights_fit, r.flights_fresh), (40, 40));
    }
}
