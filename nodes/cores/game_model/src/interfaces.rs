//! The values the cores exchange: what travels on each topic once the cores become nodes.
//! Times are seconds of game time (sim time), positions metres in the arena frame
//! (ENU: x east, y north, z up; the green edge is y = 0).

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::robot::{GroundRobot, RobotStatus, TurnStack};
use crate::rules::Rules;

/// Operation j of the paper (Sec. III): 0 none, 1 head touch (land in front), 2 top touch.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Action {
    None = 0,
    Head = 1,
    Top = 2,
}

impl Action {
    pub const ALL: [Action; 3] = [Action::None, Action::Head, Action::Top];
    pub fn index(self) -> usize {
        self as usize
    }
    pub fn from_index(i: u8) -> Option<Action> {
        Some(match i {
            0 => Action::None,
            1 => Action::Head,
            2 => Action::Top,
            _ => return None,
        })
    }
    pub fn as_str(self) -> &'static str {
        match self {
            Action::None => "none",
            Action::Head => "head",
            Action::Top => "top",
        }
    }
}

/// One noisy observation of a ground robot.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobotDetection {
    pub id: u32,
    pub t: f64,
    pub pos: Vector2<f64>,
    pub heading: f64,
}

/// One observation of an obstacle robot.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObstacleDetection {
    pub id: u32,
    pub t: f64,
    pub pos: Vector2<f64>,
}

/// What the detections come from: the set's `sensor_model` parameter (the sensor, the
/// estimator and the decider read it).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SensorModel {
    /// Every robot, everywhere, with its id (the paper's sensing).
    #[default]
    Oracle,
    /// Cameras on the drone: robots inside their footprints only, anonymous.
    Camera,
}

impl SensorModel {
    pub fn as_str(self) -> &'static str {
        match self {
            SensorModel::Oracle => "oracle",
            SensorModel::Camera => "camera",
        }
    }
}

impl std::fmt::Display for SensorModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for SensorModel {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "oracle" => Ok(SensorModel::Oracle),
            "camera" => Ok(SensorModel::Camera),
            other => Err(format!("unknown sensor model '{other}' (expected 'oracle' or 'camera')")),
        }
    }
}

/// What a detection is of, as the image tells.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DetectionClass {
    /// A ground robot (a target): all look alike.
    Target,
    /// An obstacle robot (it has a pole).
    Obstacle,
}

/// One anonymous detection: where on the floor, of what class, by which camera, with the
/// standard deviation of its position noise (what a detector would report as its
/// uncertainty).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Detection {
    pub t: f64,
    pub pos: Vector2<f64>,
    pub class: DetectionClass,
    pub camera: u8,
    pub sigma: f64,
}

/// The floor a camera saw in one frame: its image corners' rays on the plane of the robots'
/// tops (a quadrilateral in the arena frame, m). A tracker counts a track it predicts inside
/// one and got no detection for as missed there.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CameraFootprint {
    pub corners: [Vector2<f64>; 4],
}

impl CameraFootprint {
    /// Whether `p` is inside the quadrilateral by at least `margin` (negative: outside by at
    /// most that), for a convex footprint with its corners in either order.
    pub fn contains(&self, p: &Vector2<f64>, margin: f64) -> bool {
        let c = &self.corners;
        let area2: f64 = (0..4).map(|i| c[i].perp(&c[(i + 1) % 4])).sum();
        let sign = if area2 >= 0.0 { 1.0 } else { -1.0 };
        (0..4).all(|i| {
            let (a, b) = (c[i], c[(i + 1) % 4]);
            let edge = b - a;
            let len = edge.norm();
            len > 0.0 && sign * edge.perp(&(p - a)) / len >= margin
        })
    }
}

/// One camera frame as the tracker takes it: the anonymous detections and the floor each
/// camera saw.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CameraFrame {
    pub t: f64,
    pub detections: Vec<Detection>,
    pub footprints: Vec<CameraFootprint>,
}

/// The drone's state (odometry).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DroneState {
    pub t: f64,
    pub pos: Vector3<f64>,
    pub vel: Vector3<f64>,
    pub yaw: f64,
}

/// A setpoint for the vehicle, in the spirit of PX4's `TrajectorySetpoint`: a missing
/// field is not controlled. Position and velocity together mean "track this position with
/// this feed-forward velocity".
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrajectorySetpoint {
    pub t: f64,
    pub position: [Option<f64>; 3],
    pub velocity: [Option<f64>; 3],
    pub yaw: Option<f64>,
}

impl TrajectorySetpoint {
    pub fn hold(t: f64, pos: Vector3<f64>) -> TrajectorySetpoint {
        TrajectorySetpoint { t, position: [Some(pos.x), Some(pos.y), Some(pos.z)], velocity: [None; 3], yaw: None }
    }
}

/// The estimator's belief about one ground robot.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobotEstimate {
    pub id: u32,
    pub pos: Vector2<f64>,
    pub heading: f64,
    /// Turning in place right now.
    pub turning: bool,
    /// Signed rotation still to go, rad (positive counter-clockwise).
    pub turn_remaining: f64,
    /// Time since the robot's last timer reversal started, s (the LUT's t): eq. 1's global
    /// phase, or the robot's own (firmware clocks) as the estimator infers it.
    pub time_in_period: f64,
    /// Standard deviation of `time_in_period`, s (0: known, as under eq. 1's global timer).
    pub time_in_period_sigma: f64,
    pub status: RobotStatus,
    /// Game time of the last detection, s.
    pub last_seen: f64,
    /// Position covariance, m^2: xx, xy, yy.
    pub position_covariance: [f64; 3],
    /// Standard deviation of the heading, rad.
    pub heading_sigma: f64,
}

impl RobotEstimate {
    /// The position's standard deviation along its worst axis, m.
    pub fn position_sigma(&self) -> f64 {
        let [xx, xy, yy] = self.position_covariance;
        let mean = (xx + yy) / 2.0;
        (mean + ((xx - yy).powi(2) / 4.0 + xy * xy).sqrt()).max(0.0).sqrt()
    }
}

impl RobotEstimate {
    /// A noise-free model robot in this state at game time `t`, for prediction.
    pub fn to_model(&self, rules: &Rules, t: f64) -> GroundRobot {
        self.to_model_with_noise(rules, t, crate::rng::stream(0, crate::rng::Stream::Scenario, 0)).noise_free()
    }

    /// A model robot in this state at game time `t` whose future heading noise comes from
    /// `rng` (for Monte-Carlo rollouts).
    pub fn to_model_with_noise(&self, rules: &Rules, t: f64, rng: crate::rng::SimRng) -> GroundRobot {
        let r = &rules.robots;
        let mut m = GroundRobot::natural(self.id as usize, self.pos, self.heading, t, r, rng);
        m.set_time_in_period(r, t, self.time_in_period);
        m.turns = TurnStack::default();
        if self.turn_remaining != 0.0 {
            m.turns.push(self.turn_remaining.abs() / r.turn_rate(), self.turn_remaining.signum());
        }
        m.status = self.status;
        m
    }
}

/// The estimator's belief about an obstacle robot.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObstacleEstimate {
    pub id: u32,
    pub pos: Vector2<f64>,
    pub vel: Vector2<f64>,
}

/// Everything the decider and the planner know: the estimator's output.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArenaEstimate {
    pub t: f64,
    pub robots: Vec<RobotEstimate>,
    pub obstacles: Vec<ObstacleEstimate>,
    pub drone: DroneState,
}

impl ArenaEstimate {
    pub fn robot(&self, id: u32) -> Option<&RobotEstimate> {
        self.robots.iter().find(|r| r.id == id)
    }
}

/// The decider's output (paper eq. 18 / 22): act on `target` with `action`, expected to
/// be accomplished `predicted_delay` after `t` (eq. 25).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Decision {
    /// Decision time t^k, s.
    pub t: f64,
    /// `None` means wait and decide again.
    pub target: Option<u32>,
    pub action: Action,
    /// t_a-hat, s.
    pub predicted_delay: f64,
    /// Expected reward of the choice (LUT value, or the rollout's estimate), m.
    pub expected_reward: f64,
    /// A search flight to this point (x, y in the arena, z the altitude, m; camera sensing,
    /// issue 20): no target, no action.
    #[serde(default)]
    pub search: Option<Vector3<f64>>,
}

impl Decision {
    pub fn wait(t: f64) -> Decision {
        Decision { t, target: None, action: Action::None, predicted_delay: 0.0, expected_reward: 0.0, search: None }
    }

    /// Act on `target` with `action`.
    pub fn act(t: f64, target: u32, action: Action, predicted_delay: f64, expected_reward: f64) -> Decision {
        Decision { t, target: Some(target), action, predicted_delay, expected_reward, search: None }
    }
    /// The time the action is due: t^k + t_a-hat.
    pub fn due_time(&self) -> f64 {
        self.t + self.predicted_delay
    }
}

/// Phases of the three-phase flight (paper Table II, Fig. 4).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FlightPhase {
    Idle = 0,
    Cruise = 1,
    Track = 2,
    Approach = 3,
}

/// How an action ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionOutcome {
    InProgress = 0,
    Accomplished = 1,
    TargetGone = 2,
    Timeout = 3,
    ObstacleTooClose = 4,
    Superseded = 5,
}

/// The planner's report each control step.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlannerStatus {
    pub t: f64,
    pub phase: FlightPhase,
    pub target: Option<u32>,
    pub action: Action,
    /// Decision time of the action in progress (or just finished).
    pub decision_t: f64,
    pub due_time: f64,
    /// Time spent in cruise, track and approach so far, s.
    pub phase_durations: [f64; 3],
    /// Of the track time, how long the drone held near the target for the action's due
    /// time (eq. 25), s.
    pub hold_duration: f64,
    /// `InProgress` while flying; set once when the action ends.
    pub outcome: ActionOutcome,
}

/// Drone-facing geometry helpers shared by plant and planner.
pub fn horizontal(v: &Vector3<f64>) -> Vector2<f64> {
    Vector2::new(v.x, v.y)
}
