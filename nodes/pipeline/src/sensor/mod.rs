//! The `sim_sensor` node: the detection sensor on `/sim/ground_truth` (the world and the
//! drone as they are), publishing `/arena/detections` on sensor steps (every
//! `control_rate_hz / sensor_rate_hz` control steps, counted from the first). This is the
//! seam a camera model or a real detector takes: the plant is the world only.
//!
//! Two sensor models (`sensor_model`): `oracle`, every robot with its id and heading (the
//! paper's sensing), and `camera`, the cameras on the drone (`camera` group,
//! `sim_plant::camera`): anonymous detections inside each camera's footprint, which tilts
//! with the drone's attitude (ground truth's `drone_orientation`), and the footprints, so
//! the estimator knows where it looked and saw nothing.
//!
//! Lockstep: the frame of step k is drawn once, when its ground truth first comes; a
//! re-sent step gets the same frame again (no new noise is drawn). Free-running: each
//! ground truth of a sensor step gives a frame.

use node_runtime::node_parameters;
use node_runtime::params::in_ranges;
use shepherd_msgs::shepherd_msgs::msg as sm;
use game_model::{DetectionClass, RobotStatus, Rules, SensorModel};
use sim_plant::camera::{CameraParams, CameraSensor, Seen};
use sim_plant::{Sensor, SensorParams};

use crate::convert;
use crate::host::Node;
use crate::rules::{GameParams, GameRules};
use crate::lockstep::{BadInput, ControlRate, SensorRate, StepClock};
use crate::stepper::{Ports, Stepper};
use crate::topics;

node_parameters! {
    /// Parameters of the sim_sensor node.
    pub struct SensorNodeParams {
        #[common] pub game: GameParams,
        #[common] pub control: ControlRate,
        #[common] pub sensing: SensorRate,
        /// Seed of the sensor's noise (the game's seed: the plant takes the same).
        pub seed: u64 = 1,
        /// Answer a re-sent step with the frame already drawn for it.
        pub lockstep: bool = true,
        /// The sensor model: `oracle` (every robot, with its id) or `camera` (the cameras
        /// of the `camera` group: robots in view only, anonymous).
        pub sensor_model: SensorModel = SensorModel::Oracle,
        /// The oracle's detection noise.
        pub sensor: SensorParams = SensorParams::default(),
        /// The camera model: mounts, fields of view, detection probability, noise, false
        /// positives, range.
        pub camera: CameraParams = CameraParams::default(),
    }
}

crate::rules::game_rules!(SensorNodeParams);

impl node_runtime::NodeParameters for SensorNodeParams {
    fn validate(&self) -> Result<(), String> {
        self.control.check()?;
        self.sensing.check(&self.control)?;
        self.camera.validate()?;
        in_ranges(&[
            ("sensor.sigma_pos", self.sensor.sigma_pos, 0.0, 10.0),
            ("sensor.sigma_heading", self.sensor.sigma_heading, 0.0, 10.0),
        ])
    }
}

/// The sensor model a stepper draws frames with.
pub enum SensorCore {
    Oracle(Sensor),
    /// The cameras, and the rules they see the robots by.
    Camera(CameraSensor, Box<Rules>),
}

impl SensorCore {
    /// The frame of the world as `truth` has it, as `/arena/detections` carries it (its
    /// stamp is the caller's).
    fn frame(&mut self, truth: &game_model::ArenaEstimate, orientation: &shepherd_msgs::geometry_msgs::msg::Quaternion) -> sm::Detections {
        match self {
            SensorCore::Oracle(sensor) => {
                let f = sensor.observe(truth);
                convert::detections_msg(truth.t, &f.robots, &f.obstacles)
            }
            SensorCore::Camera(cam, rules) => {
                // The rigid body's attitude where ground truth has one; a level body at
                // its yaw otherwise.
                let attitude = convert::attitude_of(orientation).unwrap_or_else(|| nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, truth.drone.yaw));
                let seen: Vec<Seen> = truth
                    .robots
                    .iter()
                    .filter(|r| r.status == RobotStatus::Active)
                    .map(|r| Seen { pos: r.pos, class: DetectionClass::Target })
                    .chain(truth.obstacles.iter().map(|o| Seen { pos: o.pos, class: DetectionClass::Obstacle }))
                    .collect();
                convert::camera_frame_msg(&cam.frame(rules, truth.t, &truth.drone.pos, &attitude, &seen))
            }
        }
    }
}

/// The sensor core in its node's sequencing.
pub struct SensorStepper {
    sensor: SensorCore,
    clock: StepClock,
    period: u64,
    lockstep: bool,
    /// Lockstep: the newest frame drawn, by its step.
    last: Option<sm::Detections>,
    detections: Vec<sm::Detections>,
    bad: Vec<BadInput>,
    gate: convert::FrameGate,
}

impl SensorStepper {
    /// `clock`: the game's control steps; a frame every `period` of them, counted from
    /// its start.
    pub fn new(sensor: SensorCore, clock: StepClock, period: u64, lockstep: bool) -> Self {
        let period = period.max(1);
        SensorStepper { sensor, clock, period, lockstep, last: None, detections: Vec::new(), bad: Vec::new(), gate: convert::FrameGate::default() }
    }

    /// The stepper the node's parameters make, its noise seeded with `seed`, for a game
    /// played by `rules` whose first step is stamped `start_ns`.
    pub fn for_game(p: &SensorNodeParams, rules: &Rules, seed: u64, start_ns: i64) -> Self {
        let core = match p.sensor_model {
            SensorModel::Oracle => SensorCore::Oracle(Sensor::new(p.sensor.clone(), seed)),
            SensorModel::Camera => SensorCore::Camera(CameraSensor::new(p.camera.clone(), seed), Box::new(rules.clone())),
        };
        SensorStepper::new(core, p.control.clock().starting_at(start_ns), p.sensing.period_steps(&p.control), p.lockstep)
    }

    pub fn from_params(p: &SensorNodeParams) -> Result<Self, crate::rules::RulesLoadError> {
        Ok(SensorStepper::for_game(p, &p.rules()?, p.seed, 0))
    }

    /// A ground-truth sample (`/sim/ground_truth`, in `map`).
    pub fn truth(&mut self, m: &sm::ArenaState) {
        if let Err(bad) = self.gate.admit(topics::GROUND_TRUTH.name, "shepherd_msgs/ArenaState", "header.frame_id", &m.header.frame_id, &[convert::FRAME]) {
            self.bad.extend(bad);
            return;
        }
        let t_ns = m.header.stamp.to_nanos();
        if t_ns < self.clock.start_ns || !self.clock.index(t_ns).is_multiple_of(self.period) {
            return;
        }
        if self.lockstep {
            if let Some(last) = self.last.as_ref().filter(|d| d.header.stamp.to_nanos() >= t_ns) {
                // A re-sent step gets its frame again; an older one nothing.
                if last.header.stamp.to_nanos() == t_ns {
                    self.detections.push(last.clone());
                }
                return;
            }
        }
        let truth = match convert::arena_from(m) {
            Ok(a) => a,
            Err(e) => {
                self.bad.push((topics::GROUND_TRUTH.name, e.to_string()));
                return;
            }
        };
        let mut d = self.sensor.frame(&truth, &m.drone_orientation);
        d.header.stamp = m.header.stamp.clone();
        if self.lockstep {
            self.last = Some(d.clone());
        }
        self.detections.push(d);
    }
}

impl Stepper for SensorStepper {
    fn ports(p: &mut Ports<Self>) {
        p.input(&topics::GROUND_TRUTH, SensorStepper::truth).output(&topics::DETECTIONS, |s| &mut s.detections);
    }
    fn bad(&mut self) -> &mut Vec<BadInput> {
        &mut self.bad
    }
}

impl Node for SensorStepper {
    type Params = SensorNodeParams;
    const NAME: &'static str = crate::nodes::SIM_SENSOR.exec;
    fn from_params(p: &SensorNodeParams) -> anyhow::Result<Self> {
        Ok(SensorStepper::from_params(p)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use game_model::PresetName;
    use sim_plant::World;

    fn truth_at(world: &World) -> sm::ArenaState {
        convert::arena_msg(&world.truth())
    }

    /// Frames on sensor steps only (50 Hz control, 10 Hz sensor: steps 0, 5, 10, ...), the
    /// same noise as the core sensor drawing at those steps, and a re-sent step answered
    /// with its frame, not a new draw.
    #[test]
    fn frames_come_on_sensor_steps_and_a_re_sent_step_gets_the_same_frame() {
        let mut world = World::new(PresetName::Paper.rules(), 3);
        let params = SensorParams::default();
        let mut s = SensorStepper::new(SensorCore::Oracle(Sensor::new(params.clone(), 3)), StepClock::new(50.0), 5, true);
        let mut reference = Sensor::new(params, 3);
        let hold = game_model::TrajectorySetpoint::hold(0.0, world.drone.pos);
        let mut frames = Vec::new();
        for step in 0..12 {
            let m = truth_at(&world);
            s.truth(&m);
            s.truth(&m); // re-sent
            assert!(s.bad.is_empty(), "{:?}", s.bad);
            if step % 5 == 0 {
                assert_eq!(s.detections.len(), 2, "step {step}: a frame, and the same frame again");
                assert_eq!(s.detections[0], s.detections[1]);
                let f = reference.observe(&world.truth());
                let want = convert::detections_msg(world.t, &f.robots, &f.obstacles);
                assert_eq!(s.detections[0].robots, want.robots, "step {step}: the core sensor's draw at this step");
                assert_eq!(s.detections[0].header.stamp, m.header.stamp);
                frames.push(s.detections.remove(0));
            } else {
                assert!(s.detections.is_empty(), "step {step} is no sensor step");
            }
            s.detections.clear();
            world.step(&hold, 0.02);
        }
        assert_eq!(frames.len(), 3);
    }

    #[test]
    fn ground_truth_in_another_frame_is_refused_and_named() {
        let world = World::new(PresetName::Paper.rules(), 3);
        let mut s = SensorStepper::from_params(&SensorNodeParams::default()).unwrap();
        let mut m = truth_at(&world);
        m.header.frame_id = "camera".into();
        s.truth(&m);
        assert!(s.detections.is_empty());
        assert_eq!(s.bad.len(), 1);
        assert!(s.bad[0].0 == topics::GROUND_TRUTH.name && s.bad[0].1.contains("'camera'"), "{:?}", s.bad);
    }
}
