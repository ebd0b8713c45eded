//! The anonymous multi-target tracker (issue 20, item 2): camera frames of detections with
//! no id, associated to tracks by global nearest neighbour (the Hungarian method,
//! [`crate::assignment`]), each confirmed track a robot's motion model with its own clock
//! (the identified estimator's [`Track`](crate::Track)) and an extended Kalman filter over
//! its position and heading.
//!
//! Why GNN and not JPDA: the targets drive at 0.33 m/s and a frame comes every 0.1 s, so a
//! robot moves 3 cm between frames against a gate of a few tenths of a metre; two robots
//! inside one gate are rare (they bump and reverse when they meet), and GNN's hard
//! decisions keep each track's model (turns, clock, the actions it took) one robot's.
//! JPDA's blended updates would mix two robots' turns into one model exactly when they
//! meet.
//!
//! Heading from motion: the camera gives positions only. The EKF's heading is observable
//! through the motion (a heading error rotates the predicted displacement), and a
//! least-squares velocity over the last second of detections catches what the model
//! missed: a robot that drives another way than predicted (a reversal the clock did not
//! expect, a bump) has its heading set from the fit; one that stands while the model drives
//! is turning in place.
//!
//! Life: an unassigned target detection starts a tentative track; `confirm_hits`
//! detections within `confirm_window_s` confirm it (with its heading from their motion);
//! a tentative track missed `tentative_misses` times inside a footprint, or unseen for
//! `confirm_window_s`, is dropped. A confirmed track missed `miss_limit` frames in a row
//! while predicted inside a footprint is gone: within `edge_band` of an edge it left by
//! that edge (herded or lost, kept in the estimate), elsewhere it is dropped (the robot is
//! somewhere unseen). A track whose position is too uncertain to find again is dropped.

use std::collections::VecDeque;

use nalgebra::{Matrix2, Matrix3, Matrix3x2, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use game_model::interfaces::{CameraFrame, DetectionClass};
use game_model::robot::TurnKind;
use game_model::{obstacle, wrap_pi, GroundRobot, RobotStatus};

use crate::assignment::assign;
use crate::{own_clocks, ArenaEstimator, EstimatorError, ObstacleTrack, Track};

/// The tracker's association, birth and death.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackerParams {
    /// Association gate on the squared Mahalanobis distance (2 degrees of freedom: 13.8 is
    /// the 99.9 % quantile).
    pub gate: f64,
    /// Added to every innovation's covariance, m: what a model's small misses (a turn a
    /// frame early) put between a robot and its track, on top of the filter's covariance.
    pub association_floor: f64,
    /// A tentative track is confirmed by this many detections...
    pub confirm_hits: u32,
    /// ...within this long of its first, s; unseen this long it is dropped.
    pub confirm_window_s: f64,
    /// A tentative track missed this many times inside a footprint is dropped.
    pub tentative_misses: u32,
    /// Detections of a tentative track are at most this far from its last, m.
    pub tentative_gate: f64,
    /// A confirmed track missed this many frames in a row inside a footprint is gone.
    pub miss_limit: u32,
    /// A track counts as inside a footprint only this far inside it, m (its uncertainty and
    /// the image's edge, where the detector is least sure).
    pub footprint_margin: f64,
    /// A track gone within this distance of an edge left by that edge, m.
    pub edge_band: f64,
    /// A track whose position standard deviation exceeds this is dropped, m.
    pub max_position_sigma: f64,
    /// The velocity fit spans this much of a track's latest detections, s.
    pub fit_window_s: f64,
    /// The fit's velocity this far from the model's, in this many frames in a row, means
    /// the model missed a turn, m/s.
    pub maneuver_speed: f64,
    pub maneuver_frames: u32,
    /// Standard deviation of a track's reversal phase when it is born after the start
    /// (what the robot's clock did while no track followed it), s.
    pub phase_sigma_reacquired: f64,
    /// Obstacle robots: a detection at most this far from an obstacle track's prediction
    /// is that obstacle robot's, m.
    pub obstacle_gate: f64,
    /// A new track this near a confirmed track that lost its robot continues that track
    /// (its id), m.
    pub continuation_gate: f64,
    /// An obstacle track not seen this long may be re-taken by a pole seen away from every
    /// prediction, s.
    pub obstacle_stale_s: f64,
    /// A pole seen this near an obstacle track's prediction (not seen this frame) is that
    /// obstacle robot, its estimate reset to it, m.
    pub obstacle_reacquire: f64,
    /// A frame's target detections nearer than this are one robot (seen by two cameras),
    /// m; obstacle robots' nearer than two of their body radii.
    pub merge_distance: f64,
}

impl Default for TrackerParams {
    fn default() -> Self {
        TrackerParams {
            gate: 13.8,
            association_floor: 0.05,
            confirm_hits: 3,
            confirm_window_s: 0.6,
            tentative_misses: 2,
            tentative_gate: 0.3,
            miss_limit: 4,
            footprint_margin: 0.25,
            edge_band: 1.0,
            max_position_sigma: 3.0,
            fit_window_s: 1.0,
            maneuver_speed: 0.15,
            maneuver_frames: 3,
            phase_sigma_reacquired: 1.0,
            obstacle_gate: 1.0,
            continuation_gate: 2.0,
            obstacle_stale_s: 2.0,
            obstacle_reacquire: 3.0,
            merge_distance: 0.3,
        }
    }
}

impl TrackerParams {
    pub fn validate(&self) -> Result<(), EstimatorError> {
        let positive = [
            ("tracker.gate", self.gate),
            ("tracker.confirm_window_s", self.confirm_window_s),
            ("tracker.tentative_gate", self.tentative_gate),
            ("tracker.edge_band", self.edge_band),
            ("tracker.max_position_sigma", self.max_position_sigma),
            ("tracker.fit_window_s", self.fit_window_s),
            ("tracker.maneuver_speed", self.maneuver_speed),
            ("tracker.obstacle_gate", self.obstacle_gate),
            ("tracker.continuation_gate", self.continuation_gate),
            ("tracker.obstacle_stale_s", self.obstacle_stale_s),
            ("tracker.obstacle_reacquire", self.obstacle_reacquire),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(EstimatorError::BadParameter { name: name.into(), value: v, why: "must be a positive number" });
            }
        }
        for (name, v) in [("tracker.merge_distance", self.merge_distance), ("tracker.association_floor", self.association_floor), ("tracker.footprint_margin", self.footprint_margin), ("tracker.phase_sigma_reacquired", self.phase_sigma_reacquired)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(EstimatorError::BadParameter { name: name.into(), value: v, why: "must be a number >= 0" });
            }
        }
        for (name, v) in [("tracker.confirm_hits", self.confirm_hits), ("tracker.tentative_misses", self.tentative_misses), ("tracker.miss_limit", self.miss_limit), ("tracker.maneuver_frames", self.maneuver_frames)] {
            if v == 0 {
                return Err(EstimatorError::BadParameter { name: name.into(), value: 0.0, why: "must be at least 1" });
            }
        }
        Ok(())
    }
}

/// A confirmed track's book-keeping.
#[derive(Clone, Debug, Default)]
pub(crate) struct TrackLife {
    /// Frames in a row it was predicted inside a footprint and not detected.
    misses: u32,
    /// Its latest detections (time, position), for the velocity fit.
    history: VecDeque<(f64, Vector2<f64>)>,
    /// Frames in a row the fit disagreed with the model.
    disagree: u32,
}

/// A track not yet confirmed.
#[derive(Clone, Debug)]
struct Tentative {
    hits: Vec<(f64, Vector2<f64>, f64)>,
    misses: u32,
}

/// The anonymous tracker's state beside the confirmed tracks.
#[derive(Clone, Debug, Default)]
pub(crate) struct Tracker {
    tentative: Vec<Tentative>,
    /// The time of the newest frame taken.
    t: Option<f64>,
    /// The next id to try (ids are the wire's u8: they wrap, skipping those in use).
    pub(crate) next_id: u32,
}

/// Least-squares velocity of `points` and its standard deviation per axis (from the
/// detections' noise `sigma`), with the time they span; none for fewer than three points.
fn fit_velocity(points: impl Iterator<Item = (f64, Vector2<f64>)> + Clone, sigma: f64) -> Option<(Vector2<f64>, f64, f64)> {
    let n = points.clone().count();
    if n < 3 {
        return None;
    }
    let t_mean = points.clone().map(|(t, _)| t).sum::<f64>() / n as f64;
    let p_mean = points.clone().map(|(_, p)| p).sum::<Vector2<f64>>() / n as f64;
    let (mut stt, mut stp) = (0.0, Vector2::zeros());
    let (mut t0, mut t1) = (f64::INFINITY, f64::NEG_INFINITY);
    for (t, p) in points {
        stt += (t - t_mean).powi(2);
        stp += (p - p_mean) * (t - t_mean);
        t0 = t0.min(t);
        t1 = t1.max(t);
    }
    (stt > 0.0).then(|| (stp / stt, sigma / stt.sqrt(), t1 - t0))
}

/// A frame's detections with those of one class nearer than its merge distance (targets
/// `target_m`, obstacle robots `obstacle_m`) fused, inverse-variance weighted.
fn merge_detections<'a>(detections: impl Iterator<Item = &'a game_model::Detection>, target_m: f64, obstacle_m: f64) -> Vec<game_model::Detection> {
    let mut out: Vec<game_model::Detection> = Vec::new();
    for d in detections {
        let within = if d.class == DetectionClass::Target { target_m } else { obstacle_m };
        match out.iter_mut().find(|m| m.class == d.class && (m.pos - d.pos).norm() < within) {
            Some(m) => {
                let (w1, w2) = (1.0 / m.sigma.max(1e-3).powi(2), 1.0 / d.sigma.max(1e-3).powi(2));
                m.pos = (m.pos * w1 + d.pos * w2) / (w1 + w2);
                m.sigma = (1.0 / (w1 + w2)).sqrt();
            }
            None => out.push(*d),
        }
    }
    out
}

impl ArenaEstimator {
    /// Takes one anonymous camera frame: associates its target detections with the tracks,
    /// updates, confirms, starts and ends tracks, and its obstacle detections with the
    /// obstacle tracks. Non-finite detections are dropped with an error that counts them
    /// (the rest of the frame is taken); a frame older than the last is ignored.
    pub fn on_camera_frame(&mut self, frame: &CameraFrame) -> Result<(), EstimatorError> {
        if self.anon.is_none() {
            return Err(EstimatorError::MixedSensing { id: u32::MAX });
        }
        if !frame.t.is_finite() {
            return Err(EstimatorError::NonFinite { what: "camera frame time", value: frame.t });
        }
        let good = |d: &&game_model::Detection| d.pos.x.is_finite() && d.pos.y.is_finite() && d.sigma.is_finite() && d.sigma >= 0.0;
        let footprints: Vec<_> = frame.footprints.iter().filter(|f| f.corners.iter().all(|c| c.x.is_finite() && c.y.is_finite())).copied().collect();
        let bad = frame.detections.iter().filter(|d| !good(d)).count() + frame.footprints.len() - footprints.len();
        let t = frame.t;
        let tracker = self.anon.as_mut().expect("checked above");
        if tracker.t.is_some_and(|t0| t < t0) {
            return Ok(());
        }
        tracker.t = Some(t);
        let (rules, params) = (&self.rules, &self.params);
        let tp = &params.tracker;
        for track in &mut self.tracks {
            track.advance(rules, params, t);
        }
        let in_view = |p: &Vector2<f64>| footprints.iter().any(|f| f.contains(p, tp.footprint_margin));

        // Obstacle robots: nearest neighbour to their predicted positions on the circle.
        // The cameras' images overlap: a robot seen by two is one robot. Detections of a
        // class nearer than its merge distance are fused first (targets `merge_distance`,
        // obstacle robots two body radii: no two can be nearer).
        let merged = merge_detections(frame.detections.iter().filter(good), tp.merge_distance, 2.0 * rules.obstacles.body_radius);
        let obstacles: Vec<_> = merged.iter().filter(|d| d.class == DetectionClass::Obstacle).collect();
        let (or, ar) = (&rules.obstacles, &rules.arena);
        let predicted: Vec<Option<Vector2<f64>>> = self.obstacles.iter().map(|o| o.map(|o| obstacle::predict_position(or, ar, o.pos, (t - o.t).max(0.0)))).collect();
        // A detection's gate: the obstacle gate, or three of its sigmas where it is noisier
        // (far from the camera); in units of that gate, so one assignment gate serves all.
        let gate_of = |d: &game_model::Detection| tp.obstacle_gate.max(3.0 * d.sigma);
        let cost: Vec<Vec<f64>> = predicted.iter().map(|p| obstacles.iter().map(|d| p.map_or(f64::INFINITY, |p| ((d.pos - p).norm() / gate_of(d)).powi(2))).collect()).collect();
        let pairs = assign(&cost, 1.0).expect("finite costs and a positive gate");
        let mut used = vec![false; obstacles.len()];
        for (slot, pair) in pairs.iter().enumerate() {
            if let (Some(j), Some(pred)) = (pair, predicted[slot]) {
                used[*j] = true;
                // A noisy detection moves the estimate less (the gain is for a 10 cm one).
                let d = obstacles[*j];
                let gain = params.obstacle_gain * (0.1 / d.sigma.max(0.1)).powi(2);
                self.obstacles[slot] = Some(ObstacleTrack { t, pos: pred + (d.pos - pred) * gain });
            }
        }
        // A pole seen away from every prediction: another camera's view of a pole already
        // taken this frame (the cameras' images overlap: within its gate of it), or an
        // obstacle robot whose estimate has gone wrong (it stopped against a robot, or was
        // not seen for long). The latter takes the nearest obstacle track not seen this
        // frame if it predicts within `obstacle_reacquire` of it, else an empty slot, else
        // the stale track (not seen for `obstacle_stale_s`) nearest.
        for (_, d) in obstacles.iter().enumerate().filter(|(j, _)| !used[*j]) {
            if self.obstacles.iter().flatten().any(|o| o.t == t && (o.pos - d.pos).norm() <= gate_of(d)) {
                continue;
            }
            let dist = |k: usize| predicted[k].map_or(f64::INFINITY, |p| (p - d.pos).norm());
            let unseen: Vec<usize> = (0..self.obstacles.len()).filter(|&k| self.obstacles[k].is_some_and(|o| o.t < t)).collect();
            let nearest = unseen.iter().copied().min_by(|&a, &b| dist(a).total_cmp(&dist(b))).filter(|&k| dist(k) <= tp.obstacle_reacquire);
            let slot = nearest
                .or_else(|| self.obstacles.iter().position(|o| o.is_none()))
                .or_else(|| unseen.iter().copied().filter(|&k| self.obstacles[k].is_some_and(|o| o.t < t - tp.obstacle_stale_s)).min_by(|&a, &b| dist(a).total_cmp(&dist(b))));
            if let Some(k) = slot {
                self.obstacles[k] = Some(ObstacleTrack { t, pos: d.pos });
            }
        }
        // Two obstacle tracks on one pole: the one seen less lately goes (its slot is free
        // for the obstacle robot it lost).
        for a in 0..self.obstacles.len() {
            for b in a + 1..self.obstacles.len() {
                if let (Some(x), Some(y)) = (self.obstacles[a], self.obstacles[b]) {
                    let (px, py) = (obstacle::predict_position(or, ar, x.pos, (t - x.t).max(0.0)), obstacle::predict_position(or, ar, y.pos, (t - y.t).max(0.0)));
                    // Nearer than two bodies' radii: no two obstacle robots can be.
                    if (px - py).norm() < 2.0 * or.body_radius {
                        self.obstacles[if x.t < y.t { a } else { b }] = None;
                    }
                }
            }
        }

        // Targets: confirmed tracks (still in the arena) by GNN on the Mahalanobis distance.
        let targets: Vec<_> = merged.iter().filter(|d| d.class == DetectionClass::Target).collect();
        let live: Vec<usize> = (0..self.tracks.len()).filter(|&i| self.tracks[i].model.as_ref().is_some_and(|m| m.status.in_arena())).collect();
        let floor = Matrix2::identity() * tp.association_floor.powi(2);
        let innovation_cov = |tr: &Track, sigma: f64| tr.cov.fixed_view::<2, 2>(0, 0).into_owned() + Matrix2::identity() * sigma * sigma + floor;
        let cost: Vec<Vec<f64>> = live
            .iter()
            .map(|&i| {
                let tr = &self.tracks[i];
                let pos = tr.model.as_ref().expect("live").pos;
                targets.iter().map(|d| innovation_cov(tr, d.sigma).try_inverse().map_or(f64::INFINITY, |si| { let v = d.pos - pos; (v.transpose() * si * v)[0] })).collect()
            })
            .collect();
        let pairs = assign(&cost, tp.gate).expect("finite costs and a positive gate");
        let mut used = vec![false; targets.len()];
        for (k, &i) in live.iter().enumerate() {
            let track = &mut self.tracks[i];
            match pairs[k] {
                Some(j) => {
                    used[j] = true;
                    let d = targets[j];
                    let s = innovation_cov(track, d.sigma) - floor;
                    track.ekf_update(rules, params, d.pos, s, d.sigma, t);
                }
                None => {
                    let life = track.anon.as_mut().expect("anonymous tracks have a life");
                    let pos = track.model.as_ref().expect("live").pos;
                    if in_view(&pos) {
                        life.misses += 1;
                    }
                }
            }
        }

        // Another camera's view of a robot a track took this frame is no new robot.
        let updated: Vec<usize> = live.iter().enumerate().filter(|(k, _)| pairs[*k].is_some()).map(|(_, &i)| i).collect();
        for j in 0..targets.len() {
            if used[j] {
                continue;
            }
            let d = targets[j];
            let dup = updated.iter().any(|&i| {
                let tr = &self.tracks[i];
                let pos = tr.model.as_ref().expect("live").pos;
                innovation_cov(tr, d.sigma).try_inverse().is_some_and(|si| {
                    let v = d.pos - pos;
                    (v.transpose() * si * v)[0] < tp.gate
                })
            });
            if dup {
                used[j] = true;
            }
        }

        // Tentative tracks take what is left, nearest first; the rest start tentative tracks.
        let rest: Vec<_> = (0..targets.len()).filter(|&j| !used[j]).collect();
        let tracker = self.anon.as_mut().expect("checked above");
        let cost: Vec<Vec<f64>> = tracker.tentative.iter().map(|tt| { let (_, last, _) = tt.hits[tt.hits.len() - 1]; rest.iter().map(|&j| (targets[j].pos - last).norm_squared()).collect() }).collect();
        let pairs = assign(&cost, tp.tentative_gate.powi(2)).expect("finite costs and a positive gate");
        let mut taken = vec![false; rest.len()];
        for (tt, pair) in tracker.tentative.iter_mut().zip(&pairs) {
            match pair {
                Some(k) => {
                    taken[*k] = true;
                    let d = targets[rest[*k]];
                    tt.hits.push((t, d.pos, d.sigma));
                }
                None if in_view(&tt.hits[tt.hits.len() - 1].1) => tt.misses += 1,
                None => {}
            }
        }
        for (k, &j) in rest.iter().enumerate().filter(|(k, _)| !taken[*k]) {
            let _ = k;
            let d = targets[j];
            // The same robot in two cameras: one tentative track (its hit this frame near).
            let dup = tracker.tentative.iter().any(|tt| tt.hits.last().is_some_and(|h| h.0 == t && (h.1 - d.pos).norm() <= tp.tentative_gate));
            if !dup {
                tracker.tentative.push(Tentative { hits: vec![(t, d.pos, d.sigma)], misses: 0 });
            }
        }
        let mut confirmed = Vec::new();
        tracker.tentative.retain(|tt| {
            let first = tt.hits[0].0;
            if tt.hits.len() as u32 >= tp.confirm_hits && t - first <= tp.confirm_window_s + 1e-9 {
                confirmed.push(tt.clone());
                return false;
            }
            tt.misses < tp.tentative_misses && t - first <= tp.confirm_window_s + 1e-9
        });
        for tt in confirmed {
            self.confirm(&tt, t);
        }
        self.end_tracks(t);
        if bad > 0 {
            return Err(EstimatorError::BadDetections { t, bad });
        }
        Ok(())
    }

    /// A tentative track confirmed at `t`: a robot model at its last detection, heading
    /// from its detections' motion (unknown when they show none: the robot turns in place).
    fn confirm(&mut self, tt: &Tentative, t: f64) {
        let (rules, params) = (&self.rules, &self.params);
        let rr = &rules.robots;
        let sigma = tt.hits.iter().map(|h| h.2).fold(0.0, f64::max);
        let (_, pos, _) = tt.hits[tt.hits.len() - 1];
        let fit = fit_velocity(tt.hits.iter().map(|h| (h.0, h.1)), sigma);
        let (heading, heading_var) = match fit {
            Some((v, sv, _)) if v.norm() > 0.5 * rr.speed => (v.y.atan2(v.x), (sv / v.norm()).powi(2).min(1.0)),
            _ => (0.0, std::f64::consts::PI.powi(2) / 3.0),
        };
        // The same robot as a confirmed track that lost it (missed in view, or not seen
        // lately) and predicts it near: that track goes on, with its id, from these
        // detections (a new id would read as another robot: the planner's target gone).
        let lost = self
            .tracks
            .iter()
            .enumerate()
            .filter(|(_, tr)| tr.model.as_ref().is_some_and(|m| m.status.in_arena()) && (tr.anon.as_ref().is_some_and(|l| l.misses > 0) || tr.last_seen < tt.hits[0].0 - 1e-9))
            .map(|(k, tr)| (k, (tr.model.as_ref().expect("live").pos - pos).norm()))
            .filter(|(_, d)| *d <= params.tracker.continuation_gate)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(k, _)| k);
        let tracker = self.anon.as_mut().expect("anonymous");
        let continued = lost.map(|k| self.tracks.remove(k));
        let id = continued.as_ref().map(|tr| tr.id).unwrap_or_else(|| {
            let id = (0..256)
            .map(|k| (tracker.next_id + k) % 256)
            .find(|id| self.tracks.iter().all(|tr| tr.id != *id))
            .unwrap_or(tracker.next_id % 256);
            tracker.next_id = (id + 1) % 256;
            id
        });
        let mut m = GroundRobot::natural(id as usize, pos, heading, t, rr, game_model::rng::stream(0, game_model::rng::Stream::Scenario, 0)).noise_free();
        m.status = RobotStatus::Active;
        if fit.is_some_and(|(v, _, _)| v.norm() > 0.5 * rr.speed) {
            // It drives: whatever reversal the schedule has it in, it is not turning.
            m.turns.clear();
        }
        let mut track = Track::empty(id);
        track.model = Some(m);
        track.t_model = t;
        track.last_seen = t;
        track.heading_before_turn = heading;
        track.cov = Matrix3::from_diagonal(&Vector3::new(sigma * sigma, sigma * sigma, heading_var));
        let start = tt.hits[0].0;
        track.phase_var = if own_clocks(rr, params) { params.phase_sigma_initial.powi(2) + if start > 1.0 { params.tracker.phase_sigma_reacquired.powi(2) } else { 0.0 } } else { 0.0 };
        track.anon = Some(TrackLife { history: tt.hits.iter().map(|h| (h.0, h.1)).collect(), ..TrackLife::default() });
        self.tracks.push(track);
    }

    /// Tracks missed in view too often end (by an edge, or dropped), as do tracks too
    /// uncertain to find again.
    fn end_tracks(&mut self, t: f64) {
        let (rules, tp) = (&self.rules, &self.params.tracker);
        let size = rules.arena.size;
        self.tracks.retain_mut(|tr| {
            let Some(model) = tr.model.as_mut() else { return false };
            if !model.status.in_arena() {
                return true;
            }
            let sigma = (tr.cov[(0, 0)].max(tr.cov[(1, 1)])).sqrt();
            if sigma > tp.max_position_sigma {
                return false;
            }
            let misses = tr.anon.as_ref().map_or(0, |l| l.misses);
            if misses < tp.miss_limit {
                return true;
            }
            let p = model.pos;
            let nearest_other = p.x.min(size - p.x).min(size - p.y);
            if p.y.min(nearest_other) > tp.edge_band {
                return false;
            }
            model.status = if p.y <= nearest_other { RobotStatus::Herded } else { RobotStatus::Lost };
            model.turns.clear();
            tr.last_seen = tr.last_seen.min(t);
            true
        });
    }
}

impl Track {
    /// The EKF's update with a detection at `z` (innovation covariance `s`, without the
    /// association floor), then the velocity fit's check for a turn the model missed.
    fn ekf_update(&mut self, rules: &game_model::Rules, params: &crate::EstimatorParams, z: Vector2<f64>, s: Matrix2<f64>, sigma: f64, t: f64) {
        let rr = &rules.robots;
        let tp = &params.tracker;
        let Some(model) = self.model.as_mut() else { return };
        let Some(si) = s.try_inverse() else { return };
        let ph: Matrix3x2<f64> = self.cov.fixed_view::<3, 2>(0, 0).into_owned();
        let k = ph * si;
        let dx = k * (z - model.pos);
        model.pos += dx.xy();
        if !model.is_turning() {
            model.set_heading(model.heading() + dx.z);
        }
        let mut h = nalgebra::Matrix2x3::zeros();
        h[(0, 0)] = 1.0;
        h[(1, 1)] = 1.0;
        let i_kh = Matrix3::identity() - k * h;
        let r = Matrix2::identity() * sigma * sigma;
        self.cov = i_kh * self.cov * i_kh.transpose() + k * r * k.transpose();
        if model.status != RobotStatus::Stalled {
            model.status = RobotStatus::Active;
        }
        self.last_seen = t;
        let life = self.anon.as_mut().expect("anonymous tracks have a life");
        life.misses = 0;
        life.history.push_back((t, z));
        while life.history.front().is_some_and(|(t0, _)| t - t0 > tp.fit_window_s + 1e-9) {
            life.history.pop_front();
        }
        let Some((v, sv, span)) = fit_velocity(life.history.iter().copied(), sigma) else { return };
        if span < 0.6 * tp.fit_window_s {
            return;
        }
        let v_model = model.velocity(rr);
        life.disagree = if (v - v_model).norm() > tp.maneuver_speed.max(3.0 * sv) { life.disagree + 1 } else { 0 };
        if life.disagree < tp.maneuver_frames {
            return;
        }
        // The model missed a turn: what the detections show replaces it.
        life.disagree = 0;
        life.history.clear();
        let action = self.applied.filter(|(ta, _, _)| t - ta <= params.action_hint_window).map(|(_, a, _)| a);
        if v.norm() > 0.5 * rr.speed {
            let heading = v.y.atan2(v.x);
            let turned = wrap_pi(heading - model.heading()).abs();
            model.turns.clear();
            model.set_heading(heading);
            self.heading_before_turn = heading;
            self.cov[(2, 2)] = (sv / v.norm()).powi(2).max(self.cov[(2, 2)].min(0.25));
            if action.is_none() && own_clocks(rr, params) && turned > 2.5 {
                // Driving back the way it came, with no action of ours to explain it: a timer
                // reversal (or a bumper's) ended about half a fit window ago.
                let start = t - 0.5 * tp.fit_window_s - rr.reversal_duration;
                self.observe_reversal(rr, params, start, t);
            }
        } else if !model.is_turning() {
            // Standing while the model drives: turning in place, for how long is unknown.
            model.turns.push_kind(rr.reversal_duration / 2.0, rr.reversal_direction, TurnKind::Reversal);
            self.heading_before_turn = model.heading();
            self.cov[(2, 2)] = std::f64::consts::PI.powi(2) / 3.0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::EstimatorParams;
    use game_model::interfaces::{CameraFootprint, Detection};
    use game_model::rng::{stream, Stream};
    use game_model::Rules;

    fn square(c: Vector2<f64>, half: f64) -> CameraFootprint {
        CameraFootprint { corners: [c + Vector2::new(-half, -half), c + Vector2::new(half, -half), c + Vector2::new(half, half), c + Vector2::new(-half, half)] }
    }

    fn frame(t: f64, points: &[Vector2<f64>], view: CameraFootprint) -> CameraFrame {
        CameraFrame { t, detections: points.iter().map(|p| Detection { t, pos: *p, class: DetectionClass::Target, camera: 0, sigma: 0.03 }).collect(), footprints: vec![view] }
    }

    /// Two robots driving past each other within a metre, seen in every frame: two tracks,
    /// each keeping its robot (no swap), with the heading each drives.
    #[test]
    fn two_robots_crossing_keep_their_tracks_and_headings() {
        let mut rules = Rules::paper();
        rules.robots.noise_max_heading_change = 0.0;
        let rr = rules.robots.clone();
        let mut a = GroundRobot::natural(0, Vector2::new(8.0, 10.0), 0.0, 3.0, &rr, stream(1, Stream::GroundRobot, 0)).noise_free();
        let mut b = GroundRobot::natural(1, Vector2::new(12.0, 10.5), std::f64::consts::PI, 3.0, &rr, stream(1, Stream::GroundRobot, 1)).noise_free();
        a.turns.clear();
        b.turns.clear();
        let mut est = ArenaEstimator::anonymous(rules.clone(), EstimatorParams::default());
        let view = square(Vector2::new(10.0, 10.0), 5.0);
        let mut t = 3.0;
        let mut ids: Option<(u32, u32)> = None;
        for _ in 0..100 {
            est.on_camera_frame(&frame(t, &[a.pos, b.pos], view)).unwrap();
            let e = est.estimate(t);
            if e.robots.len() == 2 {
                let near = |p: Vector2<f64>| e.robots.iter().min_by(|x, y| (x.pos - p).norm().total_cmp(&(y.pos - p).norm())).unwrap().id;
                let now = (near(a.pos), near(b.pos));
                assert_ne!(now.0, now.1);
                assert_eq!(*ids.get_or_insert(now), now, "t {t}: the tracks swapped robots");
            }
            a.advance(&rr, t, t + 0.1);
            b.advance(&rr, t, t + 0.1);
            t += 0.1;
        }
        let e = est.estimate(t - 0.1);
        assert_eq!(e.robots.len(), 2);
        let (ia, ib) = ids.expect("confirmed");
        let ra = e.robots.iter().find(|r| r.id == ia).unwrap();
        let rb = e.robots.iter().find(|r| r.id == ib).unwrap();
        assert!(wrap_pi(ra.heading - 0.0).abs() < 0.1 && wrap_pi(rb.heading - std::f64::consts::PI).abs() < 0.1, "{ra:?} {rb:?}");
        assert!(ra.heading_sigma < 0.1 && ra.position_sigma() < 0.05, "{ra:?}");
    }

    /// A false positive seen once is never confirmed; a robot seen three frames is, with
    /// its heading from the motion; missed in view, it is gone (dropped in the middle of
    /// the arena, herded by the green edge).
    #[test]
    fn birth_needs_repeated_detections_and_death_needs_misses_in_view() {
        let mut rules = Rules::iarc();
        rules.robots.noise_max_heading_change = 0.0;
        let mut est = ArenaEstimator::anonymous(rules.clone(), EstimatorParams::default());
        let view = square(Vector2::new(10.0, 10.0), 3.0);
        est.on_camera_frame(&frame(5.0, &[Vector2::new(9.0, 9.0)], view)).unwrap();
        for k in 1..6 {
            est.on_camera_frame(&frame(5.0 + 0.1 * f64::from(k), &[], view)).unwrap();
        }
        assert!(est.estimate(5.5).robots.is_empty(), "a single false positive makes no track");
        let p = |k: u32| Vector2::new(10.0, 10.0) + Vector2::new(0.0, 0.033 * f64::from(k));
        for k in 0..3 {
            est.on_camera_frame(&frame(6.0 + 0.1 * f64::from(k), &[p(k)], view)).unwrap();
        }
        let e = est.estimate(6.2);
        assert_eq!(e.robots.len(), 1);
        assert!(wrap_pi(e.robots[0].heading - std::f64::consts::FRAC_PI_2).abs() < 0.5, "heading from motion: {:?}", e.robots[0]);
        // Out of view, it is kept however long it is not seen (its covariance grows).
        let far = square(Vector2::new(2.0, 18.0), 1.0);
        for k in 0..20 {
            est.on_camera_frame(&frame(6.3 + 0.1 * f64::from(k), &[], far)).unwrap();
        }
        let e = est.estimate(8.2);
        assert_eq!(e.robots.len(), 1);
        assert!(e.robots[0].position_sigma() > 0.05 && (8.2 - e.robots[0].last_seen) > 1.9, "{:?}", e.robots[0]);
        // In view and missed: gone.
        for k in 0..4 {
            est.on_camera_frame(&frame(8.3 + 0.1 * f64::from(k), &[], view)).unwrap();
        }
        assert!(est.estimate(8.6).robots.is_empty());
        // Near the green edge, a track that is missed in view left by it.
        let edge = square(Vector2::new(5.0, 1.0), 2.0);
        let q = |k: u32| Vector2::new(5.0, 0.6 - 0.033 * f64::from(k));
        for k in 0..3 {
            est.on_camera_frame(&frame(9.0 + 0.1 * f64::from(k), &[q(k)], edge)).unwrap();
        }
        for k in 0..4 {
            est.on_camera_frame(&frame(9.3 + 0.1 * f64::from(k), &[], edge)).unwrap();
        }
        let e = est.estimate(9.6);
        assert_eq!(e.robots.len(), 1);
        assert_eq!(e.robots[0].status, RobotStatus::Herded);
    }

    /// A robot that reverses when its track's model does not expect it (the model drives
    /// on): the velocity fit turns the track round within a second or so, and the track
    /// keeps the robot.
    #[test]
    fn a_turn_the_model_missed_is_caught_from_the_motion() {
        let mut rules = Rules::paper();
        rules.robots.noise_max_heading_change = 0.0;
        let rr = rules.robots.clone();
        let mut r = GroundRobot::natural(0, Vector2::new(10.0, 10.0), 0.0, 3.0, &rr, stream(1, Stream::GroundRobot, 0)).noise_free();
        r.turns.clear();
        let mut est = ArenaEstimator::anonymous(rules.clone(), EstimatorParams::default());
        let view = square(Vector2::new(10.0, 10.0), 5.0);
        let mut t = 3.0;
        for k in 0..80 {
            if k == 20 {
                r.head_touch(&rr);
            }
            est.on_camera_frame(&frame(t, &[r.pos], view)).unwrap();
            r.advance(&rr, t, t + 0.1);
            t += 0.1;
        }
        let e = est.estimate(t - 0.1);
        assert_eq!(e.robots.len(), 1, "{:?}", e.robots);
        let got = &e.robots[0];
        assert!(wrap_pi(got.heading - r.heading()).abs() < 0.3 && (got.pos - r.pos).norm() < 0.15, "{got:?} vs {:?} {}", r.pos, r.heading());
    }

    /// The game starts as its rules say: the anonymous estimator's first tracks are the
    /// start circle's robots, and they follow the world's robots unseen for the first
    /// seconds (their motion is the rules', no detection needed).
    #[test]
    fn the_start_layout_is_the_first_tracks() {
        let rules = Rules::iarc();
        let rr = &rules.robots;
        let mut est = ArenaEstimator::anonymous(rules.clone(), EstimatorParams::default());
        // One second in: each robot has driven straight out from its start (no noise burst
        // before 5 s, no reversal before 20 s).
        let e = est.estimate(1.0);
        assert_eq!(e.robots.len(), rr.count);
        let c = Vector2::new(rules.arena.size / 2.0, rules.arena.size / 2.0);
        for i in 0..rr.count {
            let a = std::f64::consts::TAU * i as f64 / rr.count as f64;
            let truth = c + Vector2::new(a.cos(), a.sin()) * (rr.start_radius + rr.speed * 1.0);
            let nearest = e.robots.iter().map(|t| (t.pos - truth).norm()).fold(f64::INFINITY, f64::min);
            assert!(nearest < 0.02, "robot {i} at {truth:?}: nearest track {nearest} m off");
        }
    }

    /// Overlapping cameras: a robot and an obstacle robot each seen twice a frame (a few
    /// centimetres apart) make one track each, not two.
    #[test]
    fn a_robot_in_two_cameras_is_one_track() {
        let rules = Rules::iarc();
        let mut est = ArenaEstimator::anonymous(rules.clone(), EstimatorParams::default());
        let view = square(Vector2::new(3.0, 3.0), 3.0);
        let pole = |t: f64| obstacle::predict_position(&rules.obstacles, &rules.arena, est_obstacle_start(&rules), t);
        for k in 0..10 {
            let t = 1.0 + 0.2 * f64::from(k);
            let p = Vector2::new(2.0 + rules.robots.speed * (t - 1.0), 3.0);
            let mut f = frame(t, &[p, p + Vector2::new(0.04, -0.03)], view);
            for (cam, off) in [(0u8, 0.0), (1, 0.05)] {
                f.detections.push(Detection { t, pos: pole(t) + Vector2::new(off, 0.0), class: DetectionClass::Obstacle, camera: cam, sigma: 0.05 });
            }
            f.detections[1].camera = 1;
            est.on_camera_frame(&f).unwrap();
        }
        let e = est.estimate(2.8);
        let near: Vec<_> = e.robots.iter().filter(|r| (r.pos - Vector2::new(2.0 + rules.robots.speed * 1.8, 3.0)).norm() < 0.5).collect();
        assert_eq!(near.len(), 1, "one track for the robot: {near:?}");
        let poles = e.obstacles.iter().filter(|o| (o.pos - pole(2.8)).norm() < 0.5).count();
        assert_eq!(poles, 1, "one obstacle track for the pole: {:?}", e.obstacles);
    }

    /// Where obstacle robot 0 starts.
    fn est_obstacle_start(rules: &Rules) -> Vector2<f64> {
        game_model::ObstacleRobot::start_all(&rules.obstacles)[0].position(&rules.obstacles, &rules.arena)
    }

    #[test]
    fn bad_detections_are_dropped_and_counted_and_the_rest_taken() {
        let mut est = ArenaEstimator::anonymous(Rules::paper(), EstimatorParams::default());
        // Away from the start circle (whose tracks the game starts with).
        let view = square(Vector2::new(3.0, 3.0), 3.0);
        for k in 0..3 {
            let mut f = frame(1.0 + 0.1 * f64::from(k), &[Vector2::new(3.0, 3.0 + 0.03 * f64::from(k))], view);
            f.detections.push(Detection { t: f.t, pos: Vector2::new(f64::NAN, 1.0), class: DetectionClass::Target, camera: 0, sigma: 0.03 });
            let e = est.on_camera_frame(&f).unwrap_err();
            assert!(e.to_string().contains("1 of its detections"), "{e}");
        }
        let near = est.estimate(1.2).robots.iter().filter(|r| (r.pos - Vector2::new(3.0, 3.0)).norm() < 0.5).count();
        assert_eq!(near, 1, "the good detections made a track");
        let e = est.on_robot_detection(&game_model::RobotDetection { id: 0, t: 1.3, pos: Vector2::new(1.0, 1.0), heading: 0.0 }).unwrap_err();
        assert!(matches!(e, EstimatorError::MixedSensing { .. }), "{e}");
    }
}
