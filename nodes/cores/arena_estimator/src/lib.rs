//! Arena state estimator core. From noisy detections of the ground robots and obstacle
//! robots and the drone's odometry it keeps, per robot, position, heading, whether it is
//! turning and how much is left, time in period, and status (in arena / herded / lost /
//! stalled), predicting between detections with the known motion model (paper eq. 7).
//!
//! The drone's own actions enter the model at once: a contact the drone's odometry makes
//! with the robot's estimate (eqs. 5-6, the plant's geometry) or one the planner reports
//! starts that action's turn as the rules in force say, and the detections then confirm or
//! contradict it. Under the firmware's per-robot clocks each robot's reversal phase is
//! tracked: predicted by its model (which waits out noise bursts and top touches as the
//! firmware does), corrected by the reversals the detections show, and published with its
//! standard deviation.

pub mod assignment;
pub mod tracker;

use nalgebra::{Matrix3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use game_model::contact::{contact_zones, within_reach, ContactLatch};
use game_model::interfaces::{ArenaEstimate, DroneState, ObstacleDetection, ObstacleEstimate, RobotDetection, RobotEstimate};
use game_model::robot::TurnKind;
use game_model::rules::{GroundRobotRules, Timers};
use game_model::{apply_action, obstacle, wrap_pi, Action, GroundRobot, RobotStatus, Rules};

/// Estimator parameters (the node's ROS parameters).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct EstimatorParams {
    /// Weight of a position measurement against the prediction (0..1].
    pub position_gain: f64,
    /// Weight of a heading measurement against the prediction (0..1].
    pub heading_gain: f64,
    /// A heading innovation above this means the model missed a turn, rad.
    pub heading_gate: f64,
    /// A measured heading rate above this fraction of omega0 means turning in place.
    pub turn_rate_fraction: f64,
    /// A robot unseen this long is judged to have left the arena, s.
    pub missing_timeout: f64,
    /// Weight of an obstacle position measurement (0..1].
    pub obstacle_gain: f64,
    /// The robot's model takes the drone's actions at once: a contact the drone's odometry
    /// makes with its estimate, or one the planner reports. Off, a report only tells how
    /// large a turn the detections later show is (the estimator before issue 17).
    pub apply_actions: bool,
    /// Under the firmware's per-robot clocks, track each robot's reversal phase from the
    /// reversals it is seen to make. Off, every robot is read on the global schedule.
    pub own_clocks: bool,
    /// How long an action the model took explains a turn the detections show (its size), s.
    pub action_hint_window: f64,
    /// A planner's report of an action this soon after the model took the same action from
    /// the drone's odometry is that contact, not another, s.
    pub report_window: f64,
    /// The drone's odometry makes a contact with a robot's estimate (eqs. 5-6) only this
    /// far inside the pad or R1, m: about twice the estimate's position error, so that the
    /// model does not take a contact before the robot makes it.
    pub contact_margin: f64,
    /// Firmware clocks: standard deviation of a robot's reversal phase at its first
    /// sighting, s (the robots are switched on together at t = 0).
    pub phase_sigma_initial: f64,
    /// Standard deviation of a reversal's start read off the detections, s.
    pub phase_sigma_observed: f64,
    /// Growth of the phase variance between reversals, s^2 per s (waits the model did not
    /// see: bumps, contacts it missed).
    pub phase_process_noise: f64,
    /// A reversal the detections show farther than this (and 3 sigma) from the one the
    /// robot's clock expects is a bumper's, which leaves the clock alone, s.
    pub phase_gate: f64,
    /// A predicted reversal the detections contradict is late: the model makes it no
    /// sooner than this much later, so that the detections show when it begins, s.
    pub reversal_retry: f64,
    /// Standard deviations of the identified sensor's position and heading noise, m and rad:
    /// the covariance the fixed-gain filter publishes is computed with them.
    pub oracle_sigma_pos: f64,
    pub oracle_sigma_heading: f64,
    /// Growth of a track's position variance, m^2 per s (the robot's speed is known; this
    /// is what the motion model misses: slip, collisions it did not predict).
    pub position_process_noise: f64,
    /// Growth of a track's heading variance, rad^2 per s, on top of the noise bursts' (which
    /// the rules' noise schedule gives).
    pub heading_process_noise: f64,
    /// The anonymous tracker's association, birth and death (camera sensing).
    pub tracker: tracker::TrackerParams,
}

impl Default for EstimatorParams {
    fn default() -> Self {
        EstimatorParams {
            position_gain: 0.4,
            heading_gain: 0.4,
            heading_gate: 0.3,
            turn_rate_fraction: 0.5,
            missing_timeout: 1.0,
            obstacle_gain: 0.5,
            apply_actions: true,
            own_clocks: true,
            action_hint_window: 3.0,
            report_window: 1.0,
            contact_margin: 0.05,
            phase_sigma_initial: 0.05,
            phase_sigma_observed: 0.05,
            phase_process_noise: 1e-4,
            phase_gate: 1.0,
            reversal_retry: 2.0,
            oracle_sigma_pos: 0.05,
            oracle_sigma_heading: 0.03,
            position_process_noise: 0.002,
            heading_process_noise: 0.002,
            tracker: tracker::TrackerParams::default(),
        }
    }
}

impl EstimatorParams {
    pub fn validate(&self) -> Result<(), EstimatorError> {
        let unit = [("position_gain", self.position_gain), ("heading_gain", self.heading_gain), ("obstacle_gain", self.obstacle_gain)];
        for (name, v) in unit {
            if !(v > 0.0 && v <= 1.0) {
                return Err(EstimatorError::BadParameter { name: name.into(), value: v, why: "must be in (0, 1]" });
            }
        }
        let positive = [
            ("heading_gate", self.heading_gate),
            ("turn_rate_fraction", self.turn_rate_fraction),
            ("missing_timeout", self.missing_timeout),
            ("action_hint_window", self.action_hint_window),
            ("report_window", self.report_window),
            ("phase_sigma_observed", self.phase_sigma_observed),
            ("phase_gate", self.phase_gate),
            ("reversal_retry", self.reversal_retry),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(EstimatorError::BadParameter { name: name.into(), value: v, why: "must be a positive number" });
            }
        }
        for (name, v) in [
            ("phase_sigma_initial", self.phase_sigma_initial),
            ("phase_process_noise", self.phase_process_noise),
            ("contact_margin", self.contact_margin),
            ("oracle_sigma_pos", self.oracle_sigma_pos),
            ("oracle_sigma_heading", self.oracle_sigma_heading),
            ("position_process_noise", self.position_process_noise),
            ("heading_process_noise", self.heading_process_noise),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(EstimatorError::BadParameter { name: name.into(), value: v, why: "must be a number >= 0" });
            }
        }
        self.tracker.validate()
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum EstimatorError {
    #[error("detection of unknown robot id {id} (the game has robots 0..{count})")]
    UnknownRobot { id: u32, count: usize },
    #[error("detection of unknown obstacle id {id} (the game has obstacles 0..{count})")]
    UnknownObstacle { id: u32, count: usize },
    #[error("non-finite {what} in input: {value}")]
    NonFinite { what: &'static str, value: f64 },
    #[error("bad estimator parameter {name} = {value}: {why}")]
    BadParameter { name: String, value: f64, why: &'static str },
    #[error("identified detections (of robot {id}) to an estimator tracking anonymous camera frames, or the other way round: one estimator takes one kind")]
    MixedSensing { id: u32 },
    #[error("camera frame at t = {t}: {bad} of its detections or footprints had non-finite values and were dropped (the rest was taken)")]
    BadDetections { t: f64, bad: usize },
}

#[derive(Clone, Debug)]
struct Track {
    /// The id the estimate publishes: the robot's (identified sensing) or the track's own
    /// (anonymous camera frames).
    id: u32,
    model: Option<GroundRobot>,
    /// Covariance of the model's position and heading (x, y, heading), m^2, m rad, rad^2.
    cov: Matrix3<f64>,
    t_model: f64,
    last_seen: f64,
    last_measurement: Option<(f64, f64)>,
    heading_before_turn: f64,
    /// The last action the model took (from the drone's odometry or a planner's report),
    /// when, and whether the odometry showed it.
    applied: Option<(f64, Action, bool)>,
    /// The contact areas the robot's estimate is in with the drone.
    latch: ContactLatch,
    /// Firmware clocks: start of the timer reversal the model last made itself (a
    /// prediction the detections have not yet confirmed or contradicted).
    predicted_reversal: Option<f64>,
    /// Variance of the robot's reversal phase, s^2 (firmware clocks).
    phase_var: f64,
    /// Detections in a row that show no rotation while the model turns.
    still: u32,
    /// The anonymous tracker's book-keeping (none under identified sensing).
    anon: Option<tracker::TrackLife>,
}

#[derive(Clone, Copy, Debug)]
struct ObstacleTrack {
    t: f64,
    pos: Vector2<f64>,
}

#[derive(Clone)]
pub struct ArenaEstimator {
    rules: Rules,
    params: EstimatorParams,
    /// Identified sensing: one per robot, at its id (a model from its first detection on).
    /// Anonymous: the tracker's confirmed tracks.
    tracks: Vec<Track>,
    obstacles: Vec<Option<ObstacleTrack>>,
    drone: DroneState,
    /// The anonymous tracker's tentative tracks and frame clock (camera frames only).
    anon: Option<tracker::Tracker>,
}

fn finite(what: &'static str, v: f64) -> Result<(), EstimatorError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(EstimatorError::NonFinite { what, value: v })
    }
}

/// Whether each robot's reversal phase is tracked: under the firmware's per-robot clocks,
/// unless the parameters read every robot on the global schedule.
fn own_clocks(rr: &GroundRobotRules, params: &EstimatorParams) -> bool {
    rr.timers == Timers::PerRobot && params.own_clocks
}

/// How far a turn's start may be off before the detections show it (its heading inside the
/// gate), as a standard deviation (uniform over that span), s.
fn unseen_sigma(rr: &GroundRobotRules, params: &EstimatorParams) -> f64 {
    params.heading_gate / rr.turn_rate() / 3f64.sqrt()
}

impl Track {
    /// A track with no model yet.
    fn empty(id: u32) -> Track {
        Track { id, model: None, cov: Matrix3::zeros(), t_model: 0.0, last_seen: 0.0, last_measurement: None, heading_before_turn: 0.0, applied: None, latch: ContactLatch::default(), predicted_reversal: None, phase_var: 0.0, still: 0, anon: None }
    }

    /// Predicts the model forward to `t` (no-op for a time already passed), keeping the
    /// reversal clock's bookkeeping: a timer reversal the model makes is a prediction to be
    /// confirmed, one that ran its course uncontradicted is confirmed, and the phase
    /// variance grows.
    fn advance(&mut self, rules: &Rules, params: &EstimatorParams, t: f64) {
        let rr = &rules.robots;
        let Some(model) = self.model.as_mut() else { return };
        if t <= self.t_model {
            return;
        }
        let next = model.next_reversal();
        let before = model.pos;
        model.advance(rr, self.t_model, t);
        let moved = model.pos - before;
        self.propagate(rr, params, moved, t - self.t_model);
        let model = self.model.as_mut().expect("checked above");
        if own_clocks(rr, params) {
            self.phase_var += params.phase_process_noise * (t - self.t_model);
            if model.next_reversal() != next {
                self.predicted_reversal = Some(model.next_reversal() - rr.reversal_interval);
            }
            if let Some(start) = self.predicted_reversal {
                if !model.is_turning() && t > start + rr.reversal_duration {
                    // The predicted reversal came and went with the detections agreeing (within
                    // the heading gate): its start is known to the time the gate spans.
                    self.phase_var = self.phase_var.min(unseen_sigma(rr, params).powi(2));
                    self.predicted_reversal = None;
                }
            }
        }
        self.t_model = t;
        model.check_exit_past(rules.arena.size, rules.arena.removal_margin, rr.exit_rule);
    }

    /// The covariance through a prediction that moved the model by `d` in `dt`: a heading
    /// error rotates the displacement (d/d heading of d = d rotated by 90 deg), and the
    /// process noise adds, with the rules' noise bursts' heading variance spread over their
    /// interval.
    fn propagate(&mut self, rr: &GroundRobotRules, params: &EstimatorParams, d: Vector2<f64>, dt: f64) {
        let mut f = Matrix3::identity();
        f[(0, 2)] = -d.y;
        f[(1, 2)] = d.x;
        let burst = if rr.noise_interval > 0.0 { rr.noise_max_heading_change.powi(2) / 3.0 / rr.noise_interval } else { 0.0 };
        let q = Matrix3::from_diagonal(&Vector3::new(params.position_process_noise, params.position_process_noise, params.heading_process_noise + burst)) * dt;
        self.cov = f * self.cov * f.transpose() + q;
    }

    /// The covariance after the fixed-gain update of identified sensing (position gain k_p,
    /// heading gain k_h) with the measurement noise of the oracle's sensor: the exact
    /// covariance of that linear update, (I - K) P (I - K)^T + K R K^T.
    fn fixed_gain_update(&mut self, params: &EstimatorParams, heading_gain: f64) {
        let k = Matrix3::from_diagonal(&Vector3::new(params.position_gain, params.position_gain, heading_gain));
        let r = Matrix3::from_diagonal(&Vector3::new(params.oracle_sigma_pos.powi(2), params.oracle_sigma_pos.powi(2), params.oracle_sigma_heading.powi(2)));
        let i_k = Matrix3::identity() - k;
        self.cov = i_k * self.cov * i_k.transpose() + k * r * k.transpose();
    }

    /// The model takes `action` at `t` as the rules say (a rule may make the robot ignore it).
    fn apply(&mut self, rules: &Rules, params: &EstimatorParams, action: Action, t: f64, from_odometry: bool) {
        let rr = &rules.robots;
        let Some(model) = self.model.as_mut() else { return };
        if !params.apply_actions {
            self.applied = Some((t, action, from_odometry));
            return;
        }
        if model.status != RobotStatus::Active || !apply_action(model, rr, action) {
            return;
        }
        self.applied = Some((t, action, from_odometry));
        self.heading_before_turn = model.heading();
        if own_clocks(rr, params) && action == Action::Top {
            // A due reversal waits for a top touch to end, and the touch may have begun a
            // little before or after the model took it: the phase spreads by as much.
            self.phase_var += unseen_sigma(rr, params).powi(2);
        }
    }

    /// A timer reversal, or a bumper's, that the detections show began at `start`: if the
    /// robot's clock expects one near then, it is the timer's and sets the clock.
    fn observe_reversal(&mut self, rr: &GroundRobotRules, params: &EstimatorParams, start: f64, t: f64) {
        let Some(model) = self.model.as_mut() else { return };
        let next = if model.reversal_waiting() { t } else { model.next_reversal() };
        let expected = [self.predicted_reversal.unwrap_or(next - rr.reversal_interval), next];
        let error = expected.iter().map(|e| start - e).fold(f64::INFINITY, |a, b| if b.abs() < a.abs() { b } else { a });
        if error.abs() <= params.phase_gate.max(3.0 * self.phase_var.sqrt()) {
            model.set_time_in_period(rr, t, (t - start).clamp(0.0, rr.reversal_interval));
            self.phase_var = params.phase_sigma_observed * params.phase_sigma_observed;
            self.predicted_reversal = None;
        }
    }
}

impl ArenaEstimator {
    pub fn new(rules: Rules, params: EstimatorParams) -> ArenaEstimator {
        let n = rules.robots.count;
        let tracks = (0..n as u32).map(Track::empty).collect();
        let obstacles = vec![None; rules.obstacles.count];
        let start = rules.drone.start;
        let drone = DroneState { t: 0.0, pos: Vector3::new(start[0], start[1], 0.0), vel: Vector3::zeros(), yaw: 0.0 };
        ArenaEstimator { rules, params, tracks, obstacles, drone, anon: None }
    }

    /// An estimator of anonymous camera frames ([`ArenaEstimator::on_camera_frame`]). The
    /// game starts as its rules say (the robots evenly spaced on the start circle at the
    /// arena's centre, facing outward, their clocks at 0): those are its first tracks,
    /// numbered 0..n as the start order goes; later tracks are born from the detections.
    pub fn anonymous(rules: Rules, params: EstimatorParams) -> ArenaEstimator {
        let mut est = ArenaEstimator::new(rules, params);
        est.tracks.clear();
        let rr = &est.rules.robots;
        let n = rr.count;
        let c = nalgebra::Vector2::new(est.rules.arena.size / 2.0, est.rules.arena.size / 2.0);
        for i in 0..n {
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            let pos = c + nalgebra::Vector2::new(a.cos(), a.sin()) * rr.start_radius;
            let mut m = GroundRobot::natural(i, pos, a, 0.0, rr, game_model::rng::stream(0, game_model::rng::Stream::Scenario, 0)).noise_free();
            m.status = RobotStatus::Active;
            let mut track = Track::empty(i as u32);
            track.model = Some(m);
            track.heading_before_turn = a;
            track.phase_var = if own_clocks(rr, &est.params) { est.params.phase_sigma_initial.powi(2) } else { 0.0 };
            track.cov = Matrix3::from_diagonal(&Vector3::new(est.params.oracle_sigma_pos.powi(2), est.params.oracle_sigma_pos.powi(2), est.params.oracle_sigma_heading.powi(2)));
            track.anon = Some(tracker::TrackLife::default());
            est.tracks.push(track);
        }
        let mut tracker = tracker::Tracker::default();
        tracker.next_id = n as u32 % 256;
        est.anon = Some(tracker);
        est
    }

    /// Whether this estimator tracks anonymous camera frames.
    pub fn is_anonymous(&self) -> bool {
        self.anon.is_some()
    }

    pub fn rules(&self) -> &Rules {
        &self.rules
    }

    /// New gains and gates from the next detection on.
    pub fn set_params(&mut self, params: EstimatorParams) -> Result<(), EstimatorError> {
        params.validate()?;
        self.params = params;
        Ok(())
    }

    /// Fuses one robot detection. Bad input is rejected with an error and changes nothing.
    pub fn on_robot_detection(&mut self, d: &RobotDetection) -> Result<(), EstimatorError> {
        finite("detection time", d.t)?;
        finite("detection x", d.pos.x)?;
        finite("detection y", d.pos.y)?;
        finite("detection heading", d.heading)?;
        if self.anon.is_some() {
            return Err(EstimatorError::MixedSensing { id: d.id });
        }
        let count = self.tracks.len();
        let rules = &self.rules;
        let params = &self.params;
        let track = self.tracks.get_mut(d.id as usize).ok_or(EstimatorError::UnknownRobot { id: d.id, count })?;
        let rr = &rules.robots;
        if track.model.is_none() {
            let mut m = GroundRobot::natural(d.id as usize, d.pos, d.heading, d.t, rr, game_model::rng::stream(0, game_model::rng::Stream::Scenario, 0)).noise_free();
            m.status = RobotStatus::Active;
            track.model = Some(m);
            track.t_model = d.t;
            track.last_seen = d.t;
            track.last_measurement = Some((d.t, d.heading));
            track.heading_before_turn = d.heading;
            track.phase_var = if own_clocks(rr, params) { params.phase_sigma_initial * params.phase_sigma_initial } else { 0.0 };
            track.cov = Matrix3::from_diagonal(&Vector3::new(params.oracle_sigma_pos.powi(2), params.oracle_sigma_pos.powi(2), params.oracle_sigma_heading.powi(2)));
            return Ok(());
        }
        if d.t < track.t_model {
            // Older than what we already know: prediction cannot run backwards; keep only
            // the sighting.
            track.last_seen = track.last_seen.max(d.t);
            return Ok(());
        }
        track.advance(rules, params, d.t);
        let model = track.model.as_mut().expect("checked above");
        // Seen again: whatever the prediction said about leaving, it is in the arena.
        if model.status != RobotStatus::Stalled {
            model.status = RobotStatus::Active;
        }
        let h_pred = model.heading();
        let innovation = wrap_pi(d.heading - h_pred);
        let rate = match track.last_measurement {
            Some((t0, h0)) if d.t > t0 => wrap_pi(d.heading - h0) / (d.t - t0),
            _ => 0.0,
        };
        let k_p = params.position_gain;
        model.pos += (d.pos - model.pos) * k_p;
        // A turn the model makes that the detections do not show for this many frames in a
        // row did not happen (a contact that was not made, a reversal not yet begun): with
        // the heading blended, the innovation alone may stay under the gate.
        const STILL_FRAMES: u32 = 3;
        let rotating = rate.abs() > params.turn_rate_fraction * rr.turn_rate();
        track.still = if model.is_turning() && !rotating { track.still + 1 } else { 0 };
        let blended = innovation.abs() <= params.heading_gate && track.still < STILL_FRAMES;
        track.fixed_gain_update(params, if blended { params.heading_gain } else { 1.0 });
        let model = track.model.as_mut().expect("checked above");
        if blended {
            model.set_heading(h_pred + params.heading_gain * innovation);
        } else {
            // The model missed a turn (an action, a bump, the timer), a turn ended early, or a
            // turn it predicted did not come.
            let was_turning = model.is_turning();
            model.set_heading(d.heading);
            model.turns.clear();
            track.still = 0;
            let action = track.applied.filter(|(t, _, _)| d.t - t <= params.action_hint_window).map(|(_, a, _)| a);
            if rotating {
                let (total, kind) = if action == Some(Action::Top) { (rr.top_touch_angle, TurnKind::TopTouch) } else { (std::f64::consts::PI, TurnKind::Reversal) };
                let rotated = wrap_pi(d.heading - track.heading_before_turn).abs();
                let left = (total - rotated).max(0.0);
                model.turns.push_kind(left / rr.turn_rate(), rate.signum(), kind);
                if action.is_none() && own_clocks(rr, params) {
                    // No action of ours explains it: the timer's reversal, or a bumper's.
                    track.observe_reversal(rr, params, d.t - rotated / rr.turn_rate(), d.t);
                }
            } else if own_clocks(rr, params) && was_turning && track.predicted_reversal.is_some() {
                // The reversal the robot's clock predicted has not begun: the clock is early.
                let model = track.model.as_mut().expect("checked above");
                model.set_time_in_period(rr, d.t, rr.reversal_interval - params.reversal_retry);
                track.predicted_reversal = None;
                track.phase_var = track.phase_var.max(params.reversal_retry * params.reversal_retry);
            }
        }
        let model = track.model.as_mut().expect("checked above");
        if !model.is_turning() {
            track.heading_before_turn = model.heading();
        }
        model.check_exit_past(rules.arena.size, rules.arena.removal_margin, rr.exit_rule);
        track.last_seen = d.t;
        track.last_measurement = Some((d.t, d.heading));
        Ok(())
    }

    pub fn on_obstacle_detection(&mut self, d: &ObstacleDetection) -> Result<(), EstimatorError> {
        finite("obstacle time", d.t)?;
        finite("obstacle x", d.pos.x)?;
        finite("obstacle y", d.pos.y)?;
        let count = self.obstacles.len();
        let (or, ar) = (&self.rules.obstacles, &self.rules.arena);
        let slot = self.obstacles.get_mut(d.id as usize).ok_or(EstimatorError::UnknownObstacle { id: d.id, count })?;
        let pos = match slot {
            Some(o) if d.t >= o.t => {
                let pred = obstacle::predict_position(or, ar, o.pos, d.t - o.t);
                pred + (d.pos - pred) * self.params.obstacle_gain
            }
            Some(_) => return Ok(()),
            None => d.pos,
        };
        *slot = Some(ObstacleTrack { t: d.t, pos });
        Ok(())
    }

    /// The drone's odometry. Where it meets a robot's estimate as the plant's contacts do
    /// (eqs. 5-6, once per entry), the robot's model takes that action at once.
    pub fn on_drone_state(&mut self, s: &DroneState) -> Result<(), EstimatorError> {
        finite("odometry time", s.t)?;
        for v in s.pos.iter().chain(s.vel.iter()) {
            finite("odometry", *v)?;
        }
        self.drone = *s;
        let (rules, params) = (&self.rules, &self.params);
        let reach = params.apply_actions && within_reach(rules, s.pos.z);
        for track in &mut self.tracks {
            track.advance(rules, params, s.t);
            let Some(model) = track.model.as_ref().filter(|m| m.status == RobotStatus::Active && reach) else {
                track.latch.clear();
                continue;
            };
            let zones = contact_zones(rules, &s.pos, model.pos, model.heading(), params.contact_margin);
            for action in track.latch.enter(zones) {
                track.apply(rules, params, action, s.t, true);
            }
        }
        Ok(())
    }

    /// The planner reported an accomplished action: unless the drone's odometry already
    /// showed that contact, the target's model takes the action now.
    pub fn on_action_accomplished(&mut self, target: u32, action: Action, t: f64) {
        let (rules, params) = (&self.rules, &self.params);
        let Some(track) = self.tracks.iter_mut().find(|tr| tr.id == target) else { return };
        if !t.is_finite() || action == Action::None {
            return;
        }
        if let Some((ta, a, true)) = track.applied {
            if a == action && (t - ta).abs() <= params.report_window {
                return;
            }
        }
        track.advance(rules, params, t);
        track.apply(rules, params, action, t.max(track.t_model), false);
    }

    /// The estimate at game time `t` (predicted forward from the last detections).
    pub fn estimate(&mut self, t: f64) -> ArenaEstimate {
        let (rules, params) = (&self.rules, &self.params);
        let rr = &rules.robots;
        let timeout = params.missing_timeout;
        let mut robots = Vec::with_capacity(self.tracks.len());
        let anonymous = self.anon.is_some();
        for track in self.tracks.iter_mut() {
            track.advance(rules, params, t);
            let Some(model) = track.model.as_mut() else {
                continue;
            };
            // A camera does not see most of the arena: an unseen track is not gone (the
            // tracker decides that from the footprints).
            if !anonymous && model.status.in_arena() && t - track.last_seen > timeout {
                // Unseen: it left. By the edge it was closest to.
                let p = model.pos;
                let size = rules.arena.size;
                let nearest_other = p.x.min(size - p.x).min(size - p.y);
                model.status = if p.y <= nearest_other { RobotStatus::Herded } else { RobotStatus::Lost };
                model.turns.clear();
            }
            let turn_remaining: f64 = model.turns.rotations().iter().map(|r| r.remaining * r.direction * rr.turn_rate()).sum();
            let c = &track.cov;
            robots.push(RobotEstimate {
                id: track.id,
                pos: model.pos,
                heading: model.heading(),
                turning: model.is_turning(),
                turn_remaining,
                time_in_period: if own_clocks(rr, params) { model.time_in_period(rr, t) } else { rules.time_in_period(t) },
                time_in_period_sigma: track.phase_var.sqrt(),
                status: model.status,
                last_seen: track.last_seen,
                position_covariance: [c[(0, 0)], c[(0, 1)], c[(1, 1)]],
                heading_sigma: c[(2, 2)].max(0.0).sqrt(),
            });
        }
        let (or, ar) = (&rules.obstacles, &rules.arena);
        let obstacles = self
            .obstacles
            .iter()
            .enumerate()
            .filter_map(|(id, o)| {
                o.map(|o| {
                    let pos = obstacle::predict_position(or, ar, o.pos, (t - o.t).max(0.0));
                    let c = Vector2::new(ar.size / 2.0, ar.size / 2.0);
                    let rel = pos - c;
                    let vel = obstacle::velocity_at_angle(or, rel.y.atan2(rel.x));
                    ObstacleEstimate { id: id as u32, pos, vel }
                })
            })
            .collect();
        ArenaEstimate { t, robots, obstacles, drone: self.drone }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use game_model::rng::{stream, Stream};
    use std::f64::consts::PI;

    fn det(id: u32, t: f64, r: &GroundRobot) -> RobotDetection {
        RobotDetection { id, t, pos: r.pos, heading: r.heading() }
    }

    #[test]
    fn tracks_a_reversal_and_a_head_touch() {
        let rules = Rules::paper();
        let rr = rules.robots.clone();
        let mut truth = GroundRobot::natural(0, Vector2::new(10.0, 10.0), 0.3, 0.0, &rr, stream(5, Stream::GroundRobot, 0));
        let mut est = ArenaEstimator::new(rules.clone(), EstimatorParams::default());
        let mut t = 0.0;
        let mut worst: f64 = 0.0;
        let mut turning_mismatch = 0;
        for k in 1..=600 {
            let t1 = k as f64 * 0.1;
            truth.advance(&rr, t, t1);
            t = t1;
            if k == 250 {
                truth.head_touch(&rr);
            }
            est.on_robot_detection(&det(0, t, &truth)).unwrap();
            let e = est.estimate(t);
            let r = e.robot(0).unwrap();
            if k > 5 {
                worst = worst.max((r.pos - truth.pos).norm());
            }
            if k > 5 && !(250..262).contains(&k) {
                assert!(wrap_pi(r.heading - truth.heading()).abs() < 0.35, "k {k}: {} vs {}", r.heading, truth.heading());
            }
            if r.turning != truth.is_turning() {
                turning_mismatch += 1;
            }
        }
        assert!(worst < 0.2, "{worst}");
        // Three reversals and one head touch: a turn's start or end may be seen a few
        // detections late, never more.
        assert!(turning_mismatch <= 12, "{turning_mismatch} detections with the wrong turning state");
    }

    /// The drone parked far from every robot (no contact from the odometry).
    fn far_drone(t: f64) -> DroneState {
        DroneState { t, pos: Vector3::new(1.0, 1.0, 1.6), vel: Vector3::zeros(), yaw: 0.0 }
    }

    /// Rules with the heading noise off (the truth drives exactly as the model predicts).
    fn quiet(mut rules: Rules) -> Rules {
        rules.robots.noise_max_heading_change = 0.0;
        rules
    }

    /// A robot driving east from (5, 10) at t = 0, tracked with exact detections at 10 Hz up
    /// to `until`; the truth takes `actions` (time, action) and the planner reports each at
    /// once. Returns the estimator and the truth at `until`.
    fn tracked(rules: &Rules, until: f64, actions: &[(f64, Action)]) -> (ArenaEstimator, GroundRobot) {
        let rr = &rules.robots;
        let mut truth = GroundRobot::natural(0, Vector2::new(5.0, 10.0), 0.0, 0.0, rr, stream(5, Stream::GroundRobot, 0));
        let mut est = ArenaEstimator::new(rules.clone(), EstimatorParams::default());
        let mut t = 0.0;
        let mut pending = actions.to_vec();
        est.on_robot_detection(&det(0, 0.0, &truth)).unwrap();
        while t < until - 1e-9 {
            let next = (t + 0.1).min(until);
            let act = pending.iter().position(|(ta, _)| *ta <= next + 1e-9);
            let stop = act.map_or(next, |k| pending[k].0);
            truth.advance(rr, t, stop);
            t = stop;
            if let Some(k) = act {
                let (_, a) = pending.remove(k);
                game_model::apply_action(&mut truth, rr, a);
                est.on_drone_state(&far_drone(t)).unwrap();
                est.on_action_accomplished(0, a, t);
                continue;
            }
            est.on_robot_detection(&det(0, t, &truth)).unwrap();
            est.on_drone_state(&far_drone(t)).unwrap();
        }
        (est, truth)
    }

    /// The estimate's rotation still to go after `actions`, read right after the last report.
    fn turn_after(rules: &Rules, until: f64, actions: &[(f64, Action)]) -> f64 {
        let (mut est, _) = tracked(rules, until, actions);
        est.estimate(until).robot(0).unwrap().turn_remaining
    }

    /// Item 1 of issue 17, hand-worked per rule variant: a reported action starts its turn in
    /// the robot's model at once, as the rules in force say.
    #[test]
    fn a_reported_action_turns_the_model_at_once_as_the_rules_say() {
        let close = |a: f64, b: f64| (a - b).abs() < 1e-6;
        // Paper: every turn counter-clockwise with the reversal (+1), triggers stack (eq. 8).
        let paper = quiet(Rules::paper());
        assert!(close(turn_after(&paper, 5.0, &[(5.0, Action::Head)]), PI), "head block: +pi");
        assert!(close(turn_after(&paper, 5.0, &[(5.0, Action::Top)]), PI / 4.0), "top touch: +pi/4");
        // The timer reversed at t = 20 (2.456 s); 1 s in, 1.456 s of it is left: that much
        // of pi, and a top touch stacks pi/4 on it.
        let rest = PI * (2.456 - 1.0) / 2.456;
        assert!(close(turn_after(&paper, 21.0, &[]), rest), "the timer's reversal alone: {}", turn_after(&paper, 21.0, &[]));
        assert!(close(turn_after(&paper, 21.0, &[(21.0, Action::Top)]), rest + PI / 4.0));
        // Firmware: clockwise (-1); a top touch interrupts a turn, the bumper is ignored while
        // reversing and reverses a top touch. The first reversal waits out the burst of
        // 20 - 20.85 s: at 21.35 s it is 0.5 of 2.15 s in.
        let iarc = quiet(Rules::iarc());
        assert!(close(turn_after(&iarc, 5.0, &[(5.0, Action::Head)]), -PI), "head block: -pi");
        assert!(close(turn_after(&iarc, 5.0, &[(5.0, Action::Top)]), -PI / 4.0), "top touch: -pi/4");
        let rest = -PI * (2.15 - 0.5) / 2.15;
        assert!(close(turn_after(&iarc, 21.35, &[]), rest), "the timer's reversal alone: {}", turn_after(&iarc, 21.35, &[]));
        assert!(close(turn_after(&iarc, 21.35, &[(21.35, Action::Top)]), -PI / 4.0), "a top touch interrupts the reversal");
        assert!(close(turn_after(&iarc, 21.35, &[(21.35, Action::Head)]), rest), "the bumper is ignored while reversing");
        assert!(close(turn_after(&iarc, 5.3, &[(5.0, Action::Top), (5.3, Action::Head)]), -PI), "the bumper reverses a top touch");
        // The prose's reading: pi/4 to a random side.
        let mut random = paper.clone();
        random.robots.top_touch_turn = game_model::rules::TopTouchTurn::RandomSide;
        assert!(close(turn_after(&random, 5.0, &[(5.0, Action::Top)]).abs(), PI / 4.0));
        // A trigger ignored while turning.
        let mut ignore = paper.clone();
        ignore.robots.head_touch_during_turn = game_model::rules::TriggerDuringTurn::Ignore;
        assert!(close(turn_after(&ignore, 5.3, &[(5.0, Action::Top), (5.3, Action::Head)]), PI / 4.0 * (1.0 - 0.3 / (2.456 / 4.0))));
        // Off, the report only sizes a turn the detections show later (the estimator before).
        let (mut est, _) = tracked(&paper, 5.0, &[]);
        est.set_params(EstimatorParams { apply_actions: false, ..EstimatorParams::default() }).unwrap();
        est.on_action_accomplished(0, Action::Head, 5.0);
        assert!(!est.estimate(5.0).robot(0).unwrap().turning);
    }

    /// A contact the drone's odometry shows turns the model at once, and the planner's
    /// report of it a step later is the same contact, not another (which the paper's
    /// stacking rule would add); a report the detections contradict is undone.
    #[test]
    fn a_contact_is_taken_once_and_detections_confirm_or_contradict_it() {
        let rules = quiet(Rules::paper());
        let (mut est, truth) = tracked(&rules, 5.0, &[]);
        // The robot, reversed at t = 0, drives west: the drone lands with its centre 0.35 m
        // ahead of the estimate, inside R1 - margin (0.42 - 0.05).
        let r = est.estimate(5.0).robots[0];
        assert!(wrap_pi(r.heading - PI).abs() < 1e-6, "{r:?}");
        let landed = DroneState { t: 5.02, pos: Vector3::new(r.pos.x - 0.35, r.pos.y, 0.0), vel: Vector3::zeros(), yaw: 0.0 };
        est.on_drone_state(&landed).unwrap();
        let e = est.estimate(5.02);
        assert!(e.robot(0).unwrap().turning && (e.robot(0).unwrap().turn_remaining - PI).abs() < 1e-6, "{:?}", e.robot(0));
        est.on_action_accomplished(0, Action::Head, 5.04);
        assert!((est.estimate(5.04).robot(0).unwrap().turn_remaining - (PI - 0.02 * rules.robots.turn_rate())).abs() < 1e-6, "not stacked twice");
        // A report of a block the robot did not take: the truth drives on; within half a
        // second of detections the estimate drives on too.
        let mut truth = truth;
        let mut est2 = tracked(&rules, 5.0, &[]).0;
        est2.on_action_accomplished(0, Action::Head, 5.0);
        assert!(est2.estimate(5.0).robot(0).unwrap().turning);
        let mut t = 5.0;
        for _ in 0..5 {
            truth.advance(&rules.robots, t, t + 0.1);
            t += 0.1;
            est2.on_robot_detection(&det(0, t, &truth)).unwrap();
        }
        let r = est2.estimate(t).robot(0).unwrap().clone();
        assert!(!r.turning && wrap_pi(r.heading - truth.heading()).abs() < 0.05, "contradicted: {r:?}");
    }

    /// Item 4 of issue 17: under the firmware's per-robot clocks, a robot whose reversal comes
    /// 1.15 s after the one its clock predicts (its own clock started 2 s late, and the
    /// estimator's model waits out the burst of 20 - 20.85 s) is seen reversing at 22.0 s:
    /// the estimate's clock follows, with a small spread, and predicts its next reversal.
    #[test]
    fn each_robots_reversal_phase_is_inferred_from_the_reversals_it_makes() {
        let rules = quiet(Rules::iarc());
        let rr = &rules.robots;
        let mut truth = GroundRobot::natural(0, Vector2::new(5.0, 10.0), 0.0, 0.0, rr, stream(5, Stream::GroundRobot, 0));
        truth.set_time_in_period(rr, 0.0, -2.0);
        let mut est = ArenaEstimator::new(rules.clone(), EstimatorParams::default());
        let mut t = 0.0;
        est.on_robot_detection(&det(0, t, &truth)).unwrap();
        let e0 = est.estimate(0.0);
        assert!((e0.robots[0].time_in_period - 0.0).abs() < 1e-9 && (e0.robots[0].time_in_period_sigma - 0.05).abs() < 1e-9, "prior: the robots start together");
        let mut disagree = 0;
        while t < 45.0 - 1e-9 {
            truth.advance(rr, t, t + 0.1);
            t += 0.1;
            est.on_robot_detection(&det(0, t, &truth)).unwrap();
            let r = est.estimate(t).robots[0];
            if t > 25.0 && r.turning != truth.is_turning() {
                disagree += 1;
            }
        }
        let r = est.estimate(t).robots[0];
        let true_tau = truth.time_in_period(rr, t);
        assert!((r.time_in_period - true_tau).abs() < 0.2, "estimate {} s into the period, truth {true_tau} s", r.time_in_period);
        assert!(r.time_in_period_sigma < 0.2, "sigma {}", r.time_in_period_sigma);
        // The next reversal (42.0 s) came as the estimate's clock said: at most a detection
        // or two apart at its start and end.
        assert!(disagree <= 4, "{disagree} detections with the wrong turning state after 25 s");
        // The global schedule (paper, eq. 1) is known: t mod Delta, no spread.
        let paper = quiet(Rules::paper());
        let (mut est, _) = tracked(&paper, 33.0, &[]);
        let r = est.estimate(33.0).robots[0];
        assert!((r.time_in_period - 13.0).abs() < 1e-9 && r.time_in_period_sigma == 0.0);
    }

    #[test]
    fn bad_input_is_rejected_and_named() {
        let mut est = ArenaEstimator::new(Rules::paper(), EstimatorParams::default());
        let e = est.on_robot_detection(&RobotDetection { id: 42, t: 0.0, pos: Vector2::new(1.0, 1.0), heading: 0.0 }).unwrap_err();
        assert!(e.to_string().contains("unknown robot id 42"), "{e}");
        let e = est.on_robot_detection(&RobotDetection { id: 1, t: 0.0, pos: Vector2::new(f64::NAN, 1.0), heading: 0.0 }).unwrap_err();
        assert!(e.to_string().contains("non-finite detection x"), "{e}");
        // and it still works
        est.on_robot_detection(&RobotDetection { id: 1, t: 0.0, pos: Vector2::new(1.0, 1.0), heading: PI }).unwrap();
        assert_eq!(est.estimate(0.0).robots.len(), 1);
    }

    #[test]
    fn unseen_robot_near_green_edge_is_herded() {
        let rules = Rules::iarc();
        let mut est = ArenaEstimator::new(rules, EstimatorParams::default());
        est.on_robot_detection(&RobotDetection { id: 3, t: 1.0, pos: Vector2::new(5.0, 0.2), heading: 1.5 * PI }).unwrap();
        est.on_robot_detection(&RobotDetection { id: 4, t: 1.0, pos: Vector2::new(19.8, 9.0), heading: 0.0 }).unwrap();
        let e = est.estimate(5.0);
        assert_eq!(e.robot(3).unwrap().status, RobotStatus::Herded);
        assert_eq!(e.robot(4).unwrap().status, RobotStatus::Lost);
    }
}
