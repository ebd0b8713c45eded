//! Between the cores' values and the messages. Outgoing is total; incoming checks what came
//! from outside the process (finite numbers, known enum codes) and names the bad field.

use nalgebra::{Quaternion as NQuaternion, UnitQuaternion, Vector2, Vector3};

use game_model::interfaces::{ActionOutcome, ArenaEstimate, CameraFootprint, CameraFrame, Decision, Detection, DetectionClass, DroneState, FlightPhase, ObstacleDetection, ObstacleEstimate, PlannerStatus, RobotDetection, RobotEstimate, TrajectorySetpoint};
use game_model::time::{from_nanos, to_nanos};
use game_model::{Action, RobotStatus};
use shepherd_msgs::builtin_interfaces::msg::Time;
use shepherd_msgs::geometry_msgs::msg::{Point, Quaternion, Vector3 as MVector3};
use shepherd_msgs::nav_msgs::msg::Odometry;
use shepherd_msgs::shepherd_msgs::msg as sm;
use shepherd_msgs::std_msgs::msg::Header;

pub use crate::frames::{BASE_FRAME, FRAME, MAP_FRAMES, ODOM_FRAME};

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ConvertError {
    #[error("{msg}: field {field} is not finite ({value})")]
    NonFinite { msg: &'static str, field: String, value: f64 },
    #[error("{msg}: {field} is not a unit quaternion (norm {norm})")]
    NotUnit { msg: &'static str, field: &'static str, norm: f64 },
    #[error("{msg}: field {field} = {value} is beyond what a vehicle can report (|{field}| <= {limit})")]
    Implausible { msg: &'static str, field: String, value: f64, limit: f64 },
    #[error("{msg}: stamp {stamp_ns} ns is not a time (it must be from 0 to the year 2096)")]
    BadStamp { msg: &'static str, stamp_ns: i64 },
    #[error("{msg}: field {field} has unknown code {code}")]
    BadCode { msg: &'static str, field: &'static str, code: u8 },
    #[error("{msg}: {field} '{frame}' is not a frame this node can transform from (it takes {accepted}); samples in it are dropped")]
    Frame { msg: &'static str, field: &'static str, frame: String, accepted: String },
}

/// Whether `frame` (the message's `field`) is one of `accepted`.
pub fn check_frame(msg: &'static str, field: &'static str, frame: &str, accepted: &[&str]) -> Result<(), ConvertError> {
    if accepted.contains(&frame) {
        Ok(())
    } else {
        Err(ConvertError::Frame { msg, field, frame: frame.to_string(), accepted: accepted.iter().map(|f| format!("'{f}'")).collect::<Vec<_>>().join(" or ") })
    }
}

/// Remembers which (topic, frame) pairs were reported, so a stream of samples in a wrong
/// frame is logged once, not at every sample (each is still dropped).
#[derive(Default)]
pub struct FrameGate {
    reported: std::collections::BTreeSet<(&'static str, String)>,
}

impl FrameGate {
    /// Checks `frame` of a sample on `topic`: Ok to use it; Err(Some(bad input)) the first
    /// time a frame is refused on the topic, Err(None) after (drop it quietly).
    pub fn admit(&mut self, topic: &'static str, msg: &'static str, field: &'static str, frame: &str, accepted: &[&str]) -> Result<(), Option<(&'static str, String)>> {
        match check_frame(msg, field, frame, accepted) {
            Ok(()) => Ok(()),
            Err(e) => Err(self.reported.insert((topic, frame.to_string())).then(|| (topic, e.to_string()))),
        }
    }

    /// `admit` for an arena state on `/arena/state`, which is in `map`.
    pub fn admit_arena_state(&mut self, m: &sm::ArenaState) -> Result<(), Option<(&'static str, String)>> {
        self.admit(crate::topics::ARENA_STATE.name, "shepherd_msgs/ArenaState", "header.frame_id", &m.header.frame_id, &[FRAME])
    }
}

/// `map` -> `odom` (the identity), for `/tf_static` (stamped 0: it holds for all time).
pub fn static_transforms() -> shepherd_msgs::tf2_msgs::msg::TFMessage {
    use shepherd_msgs::geometry_msgs::msg::{Transform, TransformStamped};
    let identity = Transform { translation: MVector3 { x: 0.0, y: 0.0, z: 0.0 }, rotation: Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 } };
    shepherd_msgs::tf2_msgs::msg::TFMessage {
        transforms: vec![TransformStamped { header: Header { stamp: Time::from_nanos(0), frame_id: FRAME.into() }, child_frame_id: ODOM_FRAME.into(), transform: identity }],
    }
}

/// `odom` -> `base_link` from an odometry sample (its pose, at its stamp), for `/tf`.
pub fn odometry_transform(m: &Odometry) -> shepherd_msgs::tf2_msgs::msg::TFMessage {
    use shepherd_msgs::geometry_msgs::msg::{Transform, TransformStamped};
    let p = &m.pose.pose.position;
    let t = Transform { translation: MVector3 { x: p.x, y: p.y, z: p.z }, rotation: m.pose.pose.orientation.clone() };
    shepherd_msgs::tf2_msgs::msg::TFMessage { transforms: vec![TransformStamped { header: Header { stamp: m.header.stamp.clone(), frame_id: ODOM_FRAME.into() }, child_frame_id: BASE_FRAME.into(), transform: t }] }
}

fn finite(msg: &'static str, field: &str, v: f64) -> Result<f64, ConvertError> {
    finite_at(msg, || field.to_string(), v)
}

/// As `finite`, naming the field only when it is wrong (the name is built per element).
fn finite_at(msg: &'static str, field: impl FnOnce() -> String, v: f64) -> Result<f64, ConvertError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(ConvertError::NonFinite { msg, field: field(), value: v })
    }
}

pub fn time_of(t: f64) -> Time {
    Time::from_nanos(to_nanos(t))
}

pub fn seconds(t: &Time) -> f64 {
    from_nanos(t.to_nanos())
}

pub fn header(t: f64) -> Header {
    Header { stamp: time_of(t), frame_id: FRAME.into() }
}

pub fn detections_msg(t: f64, robots: &[RobotDetection], obstacles: &[ObstacleDetection]) -> sm::Detections {
    sm::Detections {
        header: header(t),
        robots: robots.iter().map(|d| sm::RobotDetection { id: d.id as u8, x: d.pos.x, y: d.pos.y, heading: d.heading }).collect(),
        obstacles: obstacles.iter().map(|d| sm::ObstacleDetection { id: d.id as u8, x: d.pos.x, y: d.pos.y }).collect(),
        ..sm::Detections::default()
    }
}

/// Detections as the estimator takes them. Values are checked by the estimator itself.
pub fn detections_from(m: &sm::Detections) -> (f64, Vec<RobotDetection>, Vec<ObstacleDetection>) {
    let t = seconds(&m.header.stamp);
    let robots = m.robots.iter().map(|d| RobotDetection { id: u32::from(d.id), t, pos: Vector2::new(d.x, d.y), heading: d.heading }).collect();
    let obstacles = m.obstacles.iter().map(|d| ObstacleDetection { id: u32::from(d.id), t, pos: Vector2::new(d.x, d.y) }).collect();
    (t, robots, obstacles)
}

pub fn odometry_msg(s: &DroneState) -> Odometry {
    let (sz, cz) = (s.yaw / 2.0).sin_cos();
    // REP 105: odometry in `odom`, of `base_link`.
    let mut m = Odometry { header: Header { stamp: time_of(s.t), frame_id: ODOM_FRAME.into() }, child_frame_id: BASE_FRAME.into(), ..Odometry::default() };
    m.pose.pose.position = Point { x: s.pos.x, y: s.pos.y, z: s.pos.z };
    m.pose.pose.orientation = Quaternion { x: 0.0, y: 0.0, z: sz, w: cz };
    // REP-105: twist in the child frame; the drone does not rotate its body in this model
    // beyond yaw, so express the world-frame velocity rotated by -yaw.
    let (sy, cy) = s.yaw.sin_cos();
    m.twist.twist.linear = MVector3 { x: cy * s.vel.x + sy * s.vel.y, y: -sy * s.vel.x + cy * s.vel.y, z: s.vel.z };
    m
}

/// Odometry of a body with a full attitude (body FLU to `odom`, z up) and body rates: the
/// orientation is the attitude, and the twist (REP 105: in the child frame) the velocity
/// rotated into the body, with the body rates as its angular part.
pub fn odometry_msg_with_attitude(s: &DroneState, attitude: &UnitQuaternion<f64>, rates: &Vector3<f64>) -> Odometry {
    let mut m = Odometry { header: Header { stamp: time_of(s.t), frame_id: ODOM_FRAME.into() }, child_frame_id: BASE_FRAME.into(), ..Odometry::default() };
    m.pose.pose.position = Point { x: s.pos.x, y: s.pos.y, z: s.pos.z };
    m.pose.pose.orientation = quaternion_msg(attitude);
    let v = attitude.inverse_transform_vector(&s.vel);
    m.twist.twist.linear = MVector3 { x: v.x, y: v.y, z: v.z };
    m.twist.twist.angular = MVector3 { x: rates.x, y: rates.y, z: rates.z };
    m
}

/// The drone's state from odometry with any attitude: yaw is the heading of the body's x
/// axis, and the twist (REP 105: in the child frame) is rotated into the world by the full
/// quaternion, so a rolled or pitched body (a real flight stack's) reads right.
pub fn drone_from_odometry(m: &Odometry) -> Result<DroneState, ConvertError> {
    const M: &str = "nav_msgs/Odometry";
    let p = &m.pose.pose.position;
    let q = &m.pose.pose.orientation;
    let v = &m.twist.twist.linear;
    for (f, x) in [("pose.position.x", p.x), ("pose.position.y", p.y), ("pose.position.z", p.z), ("twist.linear.x", v.x), ("twist.linear.y", v.y), ("twist.linear.z", v.z), ("pose.orientation.x", q.x), ("pose.orientation.y", q.y), ("pose.orientation.z", q.z), ("pose.orientation.w", q.w)] {
        finite(M, f, x)?;
    }
    let norm = (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt();
    if !(0.5..=1.5).contains(&norm) {
        return Err(ConvertError::NotUnit { msg: M, field: "pose.orientation", norm });
    }
    let att = UnitQuaternion::from_quaternion(NQuaternion::new(q.w, q.x, q.y, q.z));
    let nose = att * Vector3::x();
    let vel = att * Vector3::new(v.x, v.y, v.z);
    Ok(DroneState { t: seconds(&m.header.stamp), pos: Vector3::new(p.x, p.y, p.z), vel, yaw: nose.y.atan2(nose.x) })
}

/// The world-frame velocity carried in an estimator's or plant's arena state (no rotation
/// round trip, so the value crosses processes exactly).
pub fn arena_msg(a: &ArenaEstimate) -> sm::ArenaState {
    sm::ArenaState {
        header: header(a.t),
        robots: a
            .robots
            .iter()
            .map(|r| sm::RobotState {
                id: r.id as u8,
                x: r.pos.x,
                y: r.pos.y,
                heading: r.heading,
                turning: r.turning,
                turn_remaining: r.turn_remaining,
                time_in_period: r.time_in_period,
                time_in_period_sigma: r.time_in_period_sigma,
                status: r.status.code(),
                last_seen: time_of(r.last_seen),
                position_covariance: [r.position_covariance[0], r.position_covariance[1], r.position_covariance[1], r.position_covariance[2]],
                heading_sigma: r.heading_sigma,
            })
            .collect(),
        obstacles: a.obstacles.iter().map(|o| sm::ObstacleState { id: o.id as u8, x: o.pos.x, y: o.pos.y, vx: o.vel.x, vy: o.vel.y }).collect(),
        drone_position: Point { x: a.drone.pos.x, y: a.drone.pos.y, z: a.drone.pos.z },
        drone_velocity: MVector3 { x: a.drone.vel.x, y: a.drone.vel.y, z: a.drone.vel.z },
        drone_yaw: a.drone.yaw,
        drone_orientation: yaw_quaternion(a.drone.yaw),
    }
}

/// A rotation as a message's quaternion.
pub fn quaternion_msg(attitude: &UnitQuaternion<f64>) -> Quaternion {
    let q = attitude.coords;
    Quaternion { x: q.x, y: q.y, z: q.z, w: q.w }
}

/// The attitude of a level body with `yaw`.
pub fn yaw_quaternion(yaw: f64) -> Quaternion {
    let (sz, cz) = (yaw / 2.0).sin_cos();
    Quaternion { x: 0.0, y: 0.0, z: sz, w: cz }
}

/// A quaternion of a message as a rotation: none when it is not about unit length (all
/// zeros: not known) or not finite.
pub fn attitude_of(q: &Quaternion) -> Option<UnitQuaternion<f64>> {
    let norm = (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt();
    (norm.is_finite() && (0.5..=1.5).contains(&norm)).then(|| UnitQuaternion::from_quaternion(NQuaternion::new(q.w, q.x, q.y, q.z)))
}

/// A camera frame as `/arena/detections` carries it (robots and obstacles empty).
pub fn camera_frame_msg(f: &CameraFrame) -> sm::Detections {
    sm::Detections {
        header: header(f.t),
        anonymous: f
            .detections
            .iter()
            .map(|d| sm::CameraDetection { kind: match d.class { DetectionClass::Target => 0, DetectionClass::Obstacle => 1 }, x: d.pos.x, y: d.pos.y, sigma: d.sigma, camera: d.camera })
            .collect(),
        footprints: f.footprints.iter().map(|fp| sm::CameraFootprint { x: fp.corners.map(|c| c.x), y: fp.corners.map(|c| c.y) }).collect(),
        ..sm::Detections::default()
    }
}

/// A camera frame from `/arena/detections`; an unknown kind is refused, naming it. Values
/// are checked by the estimator itself.
pub fn camera_frame_from(m: &sm::Detections) -> Result<CameraFrame, ConvertError> {
    let t = seconds(&m.header.stamp);
    let detections = m
        .anonymous
        .iter()
        .map(|d| {
            let class = match d.kind {
                0 => DetectionClass::Target,
                1 => DetectionClass::Obstacle,
                code => return Err(ConvertError::BadCode { msg: "shepherd_msgs/Detections", field: "anonymous[].kind", code }),
            };
            Ok(Detection { t, pos: Vector2::new(d.x, d.y), class, camera: d.camera, sigma: d.sigma })
        })
        .collect::<Result<_, _>>()?;
    let footprints = m.footprints.iter().map(|f| CameraFootprint { corners: std::array::from_fn(|i| Vector2::new(f.x[i], f.y[i])) }).collect();
    Ok(CameraFrame { t, detections, footprints })
}

/// Checks an arena state from outside the process (finite numbers, known status codes),
/// naming the bad field; allocates nothing.
pub fn check_arena(m: &sm::ArenaState) -> Result<(), ConvertError> {
    const M: &str = "shepherd_msgs/ArenaState";
    // Fast path: a NaN or an infinity anywhere makes the sum non-finite (an overflow to
    // infinity only sends a good state down the slow path, which finds nothing).
    let (p, v) = (&m.drone_position, &m.drone_velocity);
    let sum = m.robots.iter().map(|r| r.x + r.y + r.heading + r.turn_remaining + r.time_in_period + r.time_in_period_sigma + r.heading_sigma + r.position_covariance.iter().sum::<f64>()).sum::<f64>() + m.obstacles.iter().map(|o| o.x + o.y + o.vx + o.vy).sum::<f64>() + p.x + p.y + p.z + v.x + v.y + v.z;
    if !sum.is_finite() {
        for (i, r) in m.robots.iter().enumerate() {
            let c = &r.position_covariance;
            for (f, x) in [("x", r.x), ("y", r.y), ("heading", r.heading), ("turn_remaining", r.turn_remaining), ("time_in_period", r.time_in_period), ("time_in_period_sigma", r.time_in_period_sigma), ("heading_sigma", r.heading_sigma), ("position_covariance[0]", c[0]), ("position_covariance[1]", c[1]), ("position_covariance[2]", c[2]), ("position_covariance[3]", c[3])] {
                finite_at(M, || format!("robots[{i}].{f}"), x)?;
            }
        }
        for (i, o) in m.obstacles.iter().enumerate() {
            for (f, x) in [("x", o.x), ("y", o.y), ("vx", o.vx), ("vy", o.vy)] {
                finite_at(M, || format!("obstacles[{i}].{f}"), x)?;
            }
        }
        for (f, x) in [("drone_position.x", p.x), ("drone_position.y", p.y), ("drone_position.z", p.z), ("drone_velocity.x", v.x), ("drone_velocity.y", v.y), ("drone_velocity.z", v.z)] {
            finite(M, f, x)?;
        }
    }
    match m.robots.iter().find(|r| RobotStatus::from_code(r.status).is_none()) {
        Some(r) => Err(ConvertError::BadCode { msg: M, field: "robots[].status", code: r.status }),
        None => Ok(()),
    }
}

pub fn arena_from(m: &sm::ArenaState) -> Result<ArenaEstimate, ConvertError> {
    check_arena(m)?;
    Ok(arena_of_checked(m))
}

/// A robot of an arena state that [`check_arena`] accepted, as the cores take it.
pub fn robot_of_checked(r: &sm::RobotState) -> RobotEstimate {
    RobotEstimate {
        id: u32::from(r.id),
        pos: Vector2::new(r.x, r.y),
        heading: r.heading,
        turning: r.turning,
        turn_remaining: r.turn_remaining,
        time_in_period: r.time_in_period,
        // A negative spread is no spread.
        time_in_period_sigma: r.time_in_period_sigma.max(0.0),
        // Checked: every code is known.
        status: RobotStatus::from_code(r.status).unwrap_or(RobotStatus::Active),
        last_seen: seconds(&r.last_seen),
        // A negative variance is none.
        position_covariance: [r.position_covariance[0].max(0.0), r.position_covariance[1], r.position_covariance[3].max(0.0)],
        heading_sigma: r.heading_sigma.max(0.0),
    }
}

/// An arena state that [`check_arena`] accepted, as the cores take it.
pub fn arena_of_checked(m: &sm::ArenaState) -> ArenaEstimate {
    let t = seconds(&m.header.stamp);
    let robots = m.robots.iter().map(robot_of_checked).collect();
    let obstacles = m.obstacles.iter().map(|o| ObstacleEstimate { id: u32::from(o.id), pos: Vector2::new(o.x, o.y), vel: Vector2::new(o.vx, o.vy) }).collect();
    let (p, v) = (&m.drone_position, &m.drone_velocity);
    let drone = DroneState { t, pos: Vector3::new(p.x, p.y, p.z), vel: Vector3::new(v.x, v.y, v.z), yaw: if m.drone_yaw.is_finite() { m.drone_yaw } else { 0.0 } };
    ArenaEstimate { t, robots, obstacles, drone }
}

pub fn decision_msg(d: &Decision, policy: &str) -> sm::Decision {
    sm::Decision {
        header: header(d.t),
        has_target: d.target.is_some(),
        target: d.target.unwrap_or(0) as u8,
        action: if d.search.is_some() { sm::Decision::ACTION_SEARCH } else { d.action.index() as u8 },
        predicted_delay: d.predicted_delay,
        expected_reward: d.expected_reward,
        policy: policy.into(),
        search_point: d.search.map_or_else(Point::default, |p| Point { x: p.x, y: p.y, z: p.z }),
    }
}

pub fn decision_from(m: &sm::Decision) -> Result<Decision, ConvertError> {
    const M: &str = "shepherd_msgs/Decision";
    let search = if m.action == sm::Decision::ACTION_SEARCH {
        if m.has_target {
            return Err(ConvertError::BadCode { msg: M, field: "action (a search has no target)", code: m.action });
        }
        Some(Vector3::new(finite(M, "search_point.x", m.search_point.x)?, finite(M, "search_point.y", m.search_point.y)?, finite(M, "search_point.z", m.search_point.z)?))
    } else {
        None
    };
    let action = if search.is_some() { Action::None } else { Action::from_index(m.action).ok_or(ConvertError::BadCode { msg: M, field: "action", code: m.action })? };
    Ok(Decision {
        search,
        t: seconds(&m.header.stamp),
        target: m.has_target.then_some(u32::from(m.target)),
        action,
        predicted_delay: finite(M, "predicted_delay", m.predicted_delay)?,
        expected_reward: if m.expected_reward.is_finite() { m.expected_reward } else { 0.0 },
    })
}

pub fn status_msg(s: &PlannerStatus) -> sm::PlannerStatus {
    sm::PlannerStatus {
        header: header(s.t),
        phase: s.phase as u8,
        has_target: s.target.is_some(),
        target: s.target.unwrap_or(0) as u8,
        action: s.action.index() as u8,
        decision_stamp: time_of(s.decision_t),
        due_stamp: time_of(s.due_time),
        cruise_duration: s.phase_durations[0],
        track_duration: s.phase_durations[1],
        approach_duration: s.phase_durations[2],
        hold_duration: s.hold_duration,
        outcome: s.outcome as u8,
    }
}

pub fn status_from(m: &sm::PlannerStatus) -> Result<PlannerStatus, ConvertError> {
    const M: &str = "shepherd_msgs/PlannerStatus";
    let phase = match m.phase {
        0 => FlightPhase::Idle,
        1 => FlightPhase::Cruise,
        2 => FlightPhase::Track,
        3 => FlightPhase::Approach,
        c => return Err(ConvertError::BadCode { msg: M, field: "phase", code: c }),
    };
    let outcome = match m.outcome {
        0 => ActionOutcome::InProgress,
        1 => ActionOutcome::Accomplished,
        2 => ActionOutcome::TargetGone,
        3 => ActionOutcome::Timeout,
        4 => ActionOutcome::ObstacleTooClose,
        5 => ActionOutcome::Superseded,
        c => return Err(ConvertError::BadCode { msg: M, field: "outcome", code: c }),
    };
    let action = Action::from_index(m.action).ok_or(ConvertError::BadCode { msg: M, field: "action", code: m.action })?;
    Ok(PlannerStatus {
        t: seconds(&m.header.stamp),
        phase,
        target: m.has_target.then_some(u32::from(m.target)),
        action,
        decision_t: seconds(&m.decision_stamp),
        due_time: seconds(&m.due_stamp),
        phase_durations: [m.cruise_duration, m.track_duration, m.approach_duration],
        hold_duration: if m.hold_duration.is_finite() { m.hold_duration } else { 0.0 },
        outcome,
    })
}

pub fn setpoint_msg(s: &TrajectorySetpoint) -> sm::TrajectorySetpoint {
    sm::TrajectorySetpoint {
        header: header(s.t),
        position: s.position.map(|v| v.unwrap_or(f64::NAN)),
        velocity: s.velocity.map(|v| v.unwrap_or(f64::NAN)),
        yaw: s.yaw.unwrap_or(f64::NAN),
    }
}

/// NaN means "not controlled" (PX4 convention); infinities are refused.
pub fn setpoint_from(m: &sm::TrajectorySetpoint) -> Result<TrajectorySetpoint, ConvertError> {
    const M: &str = "shepherd_msgs/TrajectorySetpoint";
    let field = |name: &'static str, i: usize, v: f64| -> Result<Option<f64>, ConvertError> {
        if v.is_nan() {
            Ok(None)
        } else if v.is_infinite() {
            Err(ConvertError::NonFinite { msg: M, field: format!("{name}[{i}]"), value: v })
        } else {
            Ok(Some(v))
        }
    };
    let mut position = [None; 3];
    let mut velocity = [None; 3];
    for i in 0..3 {
        position[i] = field("position", i, m.position[i])?;
        velocity[i] = field("velocity", i, m.velocity[i])?;
    }
    let yaw = if m.yaw.is_finite() { Some(m.yaw) } else { None };
    Ok(TrajectorySetpoint { t: seconds(&m.header.stamp), position, velocity, yaw })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The decider's and the planner's arena-state check: `map` only; another frame is
    /// refused, reported the first time, and quietly after.
    #[test]
    fn arena_states_outside_map_are_refused_and_reported_once() {
        let mut gate = FrameGate::default();
        let mut m = sm::ArenaState { header: header(1.0), ..Default::default() };
        assert_eq!(gate.admit_arena_state(&m), Ok(()));
        m.header.frame_id = "odom".into();
        let first = gate.admit_arena_state(&m).unwrap_err().expect("reported the first time");
        assert!(first.0.ends_with("arena/state") && first.1.contains("'odom'") && first.1.contains("'map'"), "{first:?}");
        assert_eq!(gate.admit_arena_state(&m), Err(None), "refused, not reported again");
        m.header.frame_id = String::new();
        assert!(matches!(gate.admit_arena_state(&m), Err(Some(_))), "an empty frame is another frame, reported once");
    }

    /// REP 105 and tf2: the transform `odom` -> `base_link` is the pose of base_link in
    /// odom, so it maps a point of the body into odom. The drone at (1, 2, 3) yawed 90 deg
    /// (nose to +y): its nose, 1 m along the body's x, is at (1, 3, 3) in odom.
    #[test]
    fn the_odom_to_base_link_transform_is_the_bodys_pose_in_odom() {
        let h = std::f64::consts::FRAC_PI_4;
        let mut m = Odometry::default();
        m.header.stamp = Time { sec: 7, nanosec: 250_000_000 };
        m.pose.pose.position = Point { x: 1.0, y: 2.0, z: 3.0 };
        m.pose.pose.orientation = Quaternion { x: 0.0, y: 0.0, z: h.sin(), w: h.cos() };
        let tf = odometry_transform(&m);
        let t = &tf.transforms[0];
        assert_eq!((t.header.frame_id.as_str(), t.child_frame_id.as_str()), (ODOM_FRAME, BASE_FRAME));
        assert_eq!((t.header.stamp.sec, t.header.stamp.nanosec), (7, 250_000_000));
        let r = &t.transform.rotation;
        let q = UnitQuaternion::from_quaternion(NQuaternion::new(r.w, r.x, r.y, r.z));
        let tr = &t.transform.translation;
        let nose = q * Vector3::new(1.0, 0.0, 0.0) + Vector3::new(tr.x, tr.y, tr.z);
        assert!((nose - Vector3::new(1.0, 3.0, 3.0)).norm() < 1e-9, "{nose:?}");
    }

    #[test]
    fn setpoint_nan_means_not_controlled_and_infinity_is_refused() {
        let s = TrajectorySetpoint { t: 1.25, position: [Some(1.0), None, Some(1.5)], velocity: [None, Some(-0.5), None], yaw: None };
        let m = setpoint_msg(&s);
        assert!(m.position[1].is_nan());
        assert_eq!(setpoint_from(&m).unwrap(), s);
        let mut bad = m.clone();
        bad.velocity[2] = f64::INFINITY;
        assert!(setpoint_from(&bad).unwrap_err().to_string().contains("velocity[2]"));
    }

    /// Worked by hand: upside down (roll 180 deg, q = x) the nose still points along x (yaw
    /// 0) and a body-left velocity is world -y; pitched 30 deg nose up at yaw 90 deg, a
    /// forward velocity of 1 m/s is (0, cos 30, sin 30) in the world.
    #[test]
    fn odometry_with_roll_and_pitch_uses_the_full_attitude() {
        let mut m = odometry_msg(&DroneState { t: 1.0, pos: Vector3::new(1.0, 2.0, 1.0), vel: Vector3::zeros(), yaw: 0.0 });
        m.pose.pose.orientation = Quaternion { x: 1.0, y: 0.0, z: 0.0, w: 0.0 };
        m.twist.twist.linear = MVector3 { x: 0.0, y: 1.0, z: 0.0 };
        let s = drone_from_odometry(&m).unwrap();
        assert!(s.yaw.abs() < 1e-12 && (s.vel - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-12, "{s:?}");
        let (h, p) = (std::f64::consts::FRAC_PI_4, (-15f64).to_radians());
        // Rz(90) * Ry(-30), multiplied out by hand.
        m.pose.pose.orientation = Quaternion { w: h.cos() * p.cos(), x: -h.sin() * p.sin(), y: h.cos() * p.sin(), z: h.sin() * p.cos() };
        m.twist.twist.linear = MVector3 { x: 1.0, y: 0.0, z: 0.0 };
        let s = drone_from_odometry(&m).unwrap();
        let c30 = 30f64.to_radians();
        assert!((s.yaw - std::f64::consts::FRAC_PI_2).abs() < 1e-12, "{s:?}");
        assert!((s.vel - Vector3::new(0.0, c30.cos(), c30.sin())).norm() < 1e-12, "{s:?}");
        // Upside down, nose along +y (Rz(90) * Rx(180) = (w 0, x cos 45, y sin 45, z 0)):
        // yaw 90 deg, which no formula in qz and qw alone can see.
        let c45 = std::f64::consts::FRAC_PI_4.cos();
        m.pose.pose.orientation = Quaternion { w: 0.0, x: c45, y: c45, z: 0.0 };
        let s = drone_from_odometry(&m).unwrap();
        assert!((s.yaw - std::f64::consts::FRAC_PI_2).abs() < 1e-12, "{s:?}");
        m.pose.pose.orientation = Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 0.0 };
        assert!(drone_from_odometry(&m).unwrap_err().to_string().contains("not a unit quaternion"));
    }

    /// A rolled, pitched and yawed body's odometry reads back as its position, world
    /// velocity and heading (the body x axis's), with its rates.
    #[test]
    fn odometry_with_an_attitude_round_trips() {
        let att = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1);
        let s = DroneState { t: 4.0, pos: Vector3::new(3.0, 4.0, 1.5), vel: Vector3::new(1.0, -2.0, 0.5), yaw: 0.0 };
        let m = odometry_msg_with_attitude(&s, &att, &Vector3::new(0.1, 0.2, 0.3));
        let back = drone_from_odometry(&m).unwrap();
        assert!((back.vel - s.vel).norm() < 1e-12, "{:?}", back.vel);
        let x = att * Vector3::x();
        assert!((back.yaw - x.y.atan2(x.x)).abs() < 1e-12);
        assert_eq!((m.twist.twist.angular.x, m.twist.twist.angular.z), (0.1, 0.3));
    }

    #[test]
    fn odometry_round_trip_and_nan_rejected() {
        let s = DroneState { t: 3.0, pos: Vector3::new(1.0, 2.0, 1.6), vel: Vector3::new(0.5, -0.25, 0.1), yaw: 0.7 };
        let back = drone_from_odometry(&odometry_msg(&s)).unwrap();
        assert!((back.pos - s.pos).norm() < 1e-12 && (back.vel - s.vel).norm() < 1e-12 && (back.yaw - s.yaw).abs() < 1e-12);
        let mut m = odometry_msg(&s);
        m.pose.pose.position.y = f64::NAN;
        assert!(drone_from_odometry(&m).unwrap_err().to_string().contains("pose.position.y"));
    }

    #[test]
    fn a_bad_arena_state_names_its_field_and_a_huge_good_one_passes() {
        let mut m = sm::ArenaState {
            robots: (0..3u8).map(|id| sm::RobotState { id, x: 1.0, y: 2.0, ..Default::default() }).collect(),
            obstacles: vec![sm::ObstacleState::default(); 2],
            ..Default::default()
        };
        assert!(check_arena(&m).is_ok());
        m.robots[2].heading = f64::NAN;
        assert!(check_arena(&m).unwrap_err().to_string().contains("robots[2].heading"));
        m.robots[2].heading = 0.0;
        m.obstacles[1].vy = f64::NEG_INFINITY;
        assert!(check_arena(&m).unwrap_err().to_string().contains("obstacles[1].vy"));
        m.obstacles[1].vy = 0.0;
        m.drone_velocity.z = f64::INFINITY;
        assert!(check_arena(&m).unwrap_err().to_string().contains("drone_velocity.z"));
        m.drone_velocity.z = 0.0;
        // Finite values whose sum overflows are still accepted.
        m.robots[0].x = f64::MAX;
        m.robots[1].x = f64::MAX;
        assert!(check_arena(&m).is_ok());
        m.robots[1].status = 42;
        assert!(check_arena(&m).unwrap_err().to_string().contains("unknown code 42"));
    }

    #[test]
    fn arena_state_round_trips_exactly() {
        let a = ArenaEstimate {
            t: 12.34,
            robots: vec![RobotEstimate { id: 3, pos: Vector2::new(1.1, 2.2), heading: 0.3, turning: true, turn_remaining: -0.7, time_in_period: 12.34, time_in_period_sigma: 0.25, status: RobotStatus::Active, last_seen: 12.3, position_covariance: [0.0; 3], heading_sigma: 0.0 }],
            obstacles: vec![ObstacleEstimate { id: 1, pos: Vector2::new(5.0, 6.0), vel: Vector2::new(0.1, 0.2) }],
            drone: DroneState { t: 12.34, pos: Vector3::new(1.0, 2.0, 3.0), vel: Vector3::new(0.1, 0.2, 0.3), yaw: 0.0 },
        };
        assert_eq!(arena_from(&arena_msg(&a)).unwrap(), a);
        let mut m = arena_msg(&a);
        m.robots[0].status = 9;
        assert!(arena_from(&m).unwrap_err().to_string().contains("unknown code 9"));
    }
}
