//! Arena state estimator core. From noisy detections of the ground robots and obstacle
//! robots and the drone's odometry it keeps, per robot, position, heading, whether it is
//! turning and how much is left, time in period, and status (in arena / herded / lost /
//! stalled), predicting between detections with the known motion model (paper eq. 7, with
//! the global reversal timer of eq. 1). Decider and planner see only this output.

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use game_model::interfaces::{ArenaEstimate, DroneState, ObstacleDetection, ObstacleEstimate, RobotDetection, RobotEstimate};
use game_model::{obstacle, wrap_pi, Action, GroundRobot, RobotStatus, Rules};

/// Estimator parameters (the node's ROS parameters).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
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
    /// How long a planner's report of an accomplished action informs turn inference, s.
    pub action_hint_window: f64,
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
            action_hint_window: 3.0,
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
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(EstimatorError::BadParameter { name: name.into(), value: v, why: "must be a positive number" });
            }
        }
        Ok(())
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
}

#[derive(Clone, Debug)]
struct Track {
    model: Option<GroundRobot>,
    t_model: f64,
    last_seen: f64,
    last_measurement: Option<(f64, f64)>,
    heading_before_turn: f64,
    hint: Option<(f64, Action)>,
}

#[derive(Clone, Copy, Debug)]
struct ObstacleTrack {
    t: f64,
    pos: Vector2<f64>,
}

pub struct ArenaEstimator {
    rules: Rules,
    params: EstimatorParams,
    tracks: Vec<Track>,
    obstacles: Vec<Option<ObstacleTrack>>,
    drone: DroneState,
}

fn finite(what: &'static str, v: f64) -> Result<(), EstimatorError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(EstimatorError::NonFinite { what, value: v })
    }
}

impl ArenaEstimator {
    pub fn new(rules: Rules, params: EstimatorParams) -> ArenaEstimator {
        let n = rules.robots.count;
        let tracks = vec![Track { model: None, t_model: 0.0, last_seen: 0.0, last_measurement: None, heading_before_turn: 0.0, hint: None }; n];
        let obstacles = vec![None; rules.obstacles.count];
        let start = rules.drone.start;
        let drone = DroneState { t: 0.0, pos: Vector3::new(start[0], start[1], 0.0), vel: Vector3::zeros(), yaw: 0.0 };
        ArenaEstimator { rules, params, tracks, obstacles, drone }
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
        let count = self.tracks.len();
        let rules = &self.rules;
        let params = &self.params;
        let track = self.tracks.get_mut(d.id as usize).ok_or(EstimatorError::UnknownRobot { id: d.id, count })?;
        let rr = &rules.robots;
        let model = match track.model.as_mut() {
            None => {
                let mut m = GroundRobot::natural(d.id as usize, d.pos, d.heading, d.t, rr, game_model::rng::stream(0, game_model::rng::Stream::Scenario, 0)).noise_free();
                m.status = RobotStatus::Active;
                track.model = Some(m);
                track.t_model = d.t;
                track.last_seen = d.t;
                track.last_measurement = Some((d.t, d.heading));
                track.heading_before_turn = d.heading;
                return Ok(());
            }
            Some(m) => m,
        };
        if d.t < track.t_model {
            // Older than what we already know: prediction cannot run backwards; keep only
            // the sighting.
            track.last_seen = track.last_seen.max(d.t);
            return Ok(());
        }
        model.advance(rr, track.t_model, d.t);
        track.t_model = d.t;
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
        if innovation.abs() <= params.heading_gate {
            model.set_heading(h_pred + params.heading_gain * innovation);
        } else {
            // The model missed a turn (an action, a bump) or a turn ended early.
            model.set_heading(d.heading);
            model.turns.clear();
            if rate.abs() > params.turn_rate_fraction * rr.turn_rate() {
                let recent_top = matches!(track.hint, Some((t, Action::Top)) if d.t - t <= params.action_hint_window);
                let total = if recent_top { rr.top_touch_angle } else { std::f64::consts::PI };
                let rotated = wrap_pi(d.heading - track.heading_before_turn).abs();
                let left = (total - rotated).max(0.0);
                model.turns.push(left / rr.turn_rate(), rate.signum());
            }
        }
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

    pub fn on_drone_state(&mut self, s: &DroneState) -> Result<(), EstimatorError> {
        finite("odometry time", s.t)?;
        for v in s.pos.iter().chain(s.vel.iter()) {
            finite("odometry", *v)?;
        }
        self.drone = *s;
        Ok(())
    }

    /// The planner reported an accomplished action: it tells how large the turn to expect is.
    pub fn on_action_accomplished(&mut self, target: u32, action: Action, t: f64) {
        if let Some(track) = self.tracks.get_mut(target as usize) {
            track.hint = Some((t, action));
        }
    }

    /// The estimate at game time `t` (predicted forward from the last detections).
    pub fn estimate(&mut self, t: f64) -> ArenaEstimate {
        let rules = &self.rules;
        let rr = &rules.robots;
        let timeout = self.params.missing_timeout;
        let mut robots = Vec::with_capacity(self.tracks.len());
        for (id, track) in self.tracks.iter_mut().enumerate() {
            let Some(model) = track.model.as_mut() else {
                continue;
            };
            if t > track.t_model {
                model.advance(rr, track.t_model, t);
                track.t_model = t;
                model.check_exit_past(rules.arena.size, rules.arena.removal_margin, rr.exit_rule);
            }
            if model.status.in_arena() && t - track.last_seen > timeout {
                // Unseen: it left. By the edge it was closest to.
                let p = model.pos;
                let size = rules.arena.size;
                let nearest_other = p.x.min(size - p.x).min(size - p.y);
                model.status = if p.y <= nearest_other { RobotStatus::Herded } else { RobotStatus::Lost };
                model.turns.clear();
            }
            let turn_remaining: f64 = model.turns.rotations().iter().map(|r| r.remaining * r.direction * rr.turn_rate()).sum();
            robots.push(RobotEstimate {
                id: id as u32,
                pos: model.pos,
                heading: model.heading(),
                turning: model.is_turning(),
                turn_remaining,
                time_in_period: rules.time_in_period(t),
                status: model.status,
                last_seen: track.last_seen,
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
