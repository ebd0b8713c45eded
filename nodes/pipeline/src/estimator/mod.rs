//! The `arena_estimator` node: fuses `/arena/detections` and `/drone/odom` (and the
//! planner's reports of accomplished actions) into `/arena/state` at every odometry
//! sample, and draws `/arena/markers`.
//!
//! Lockstep: step k is estimated once its odometry, its detections (on sensor steps) and
//! the planner status of step k-1 are in, so the result does not depend on arrival order.
//! Free-running: every input is applied as it comes, and each odometry sample gives a state.

pub mod markers;

use arena_estimator::{ArenaEstimator, EstimatorError, EstimatorParams};
use game_model::interfaces::{ActionOutcome, DroneState, PlannerStatus};
use game_model::{CameraFrame, ObstacleDetection, RobotDetection, Rules, SensorModel};
use node_runtime::node_parameters;
use node_runtime::params::{in_ranges, MAX_SECONDS};

use shepherd_msgs::nav_msgs::msg::Odometry;
use shepherd_msgs::tf2_msgs::msg::TFMessage;
use shepherd_msgs::shepherd_msgs::msg as sm;
use shepherd_msgs::visualization_msgs::msg::MarkerArray;

use crate::convert;
use crate::lockstep::{Arrival, BadInput, ControlRate, SensorRate, StepBuffer, StepClock, StepJoin};
use crate::rules::{GameParams, GameRules, RulesLoadError};
use crate::host::Node;
use crate::stepper::{with_own, Ports, Stepper};
use crate::topics;

node_parameters! {
    /// Parameters of the arena_estimator node.
    pub struct EstimatorNodeParams {
        #[common] pub game: GameParams,
        #[common] pub control: ControlRate,
        #[common] pub sensing: SensorRate,
        /// Wait for every input of a step before estimating it.
        pub lockstep: bool = true,
        /// Publish /arena/markers every this many seconds of game time (0: never).
        pub markers_period_s: f64 = 0.2,
        /// What the detections come from: `oracle` (each robot with its id) or `camera`
        /// (anonymous detections and the cameras' footprints: the tracker of
        /// `estimator.tracker` associates them).
        pub sensor_model: SensorModel = SensorModel::Oracle,
        /// Estimator gains and gates.
        pub estimator: EstimatorParams = EstimatorParams::default(),
    }
}

crate::rules::game_rules!(EstimatorNodeParams);

impl node_runtime::NodeParameters for EstimatorNodeParams {
    fn validate(&self) -> Result<(), String> {
        self.estimator.validate().map_err(|e| e.to_string())?;
        self.control.check()?;
        self.sensing.check(&self.control)?;
        in_ranges(&[("markers_period_s", self.markers_period_s, 0.0, MAX_SECONDS)])
    }
}

/// What the estimator publishes in answer to its inputs (each input appends; the caller
/// clears it, so a loop allocates nothing once warm).
#[derive(Default)]
pub struct EstimatorOutput {
    /// `/arena/state`, in step order.
    pub states: Vec<sm::ArenaState>,
    /// `/arena/markers`.
    pub markers: Vec<MarkerArray>,
    /// `/tf`: `odom` -> `base_link` of each odometry sample taken.
    pub transforms: Vec<TFMessage>,
    /// Inputs that were refused, and why.
    pub bad: Vec<BadInput>,
    /// `/arena/static_markers` and `/tf_static` (`map` -> `odom`): once, from a node's start.
    pub static_markers: Vec<MarkerArray>,
    pub static_transforms: Vec<TFMessage>,
}

impl EstimatorOutput {
    pub fn clear(&mut self) {
        self.states.clear();
        self.markers.clear();
        self.transforms.clear();
        self.bad.clear();
        self.static_markers.clear();
        self.static_transforms.clear();
    }
}

/// A detection frame, as its sensor model gives it.
enum Frame {
    Oracle(Vec<RobotDetection>, Vec<ObstacleDetection>),
    Camera(CameraFrame),
}

/// Draws the markers at most every `period_ns` of game time.
struct MarkerPacer {
    rules: Rules,
    period_ns: i64,
    next_ns: i64,
    status: Option<sm::PlannerStatus>,
}

/// The estimator core in its node's sequencing.
pub struct EstimatorStepper {
    est: ArenaEstimator,
    clock: StepClock,
    sensor_period: u64,
    lockstep: bool,
    frames: StepBuffer<Frame>,
    /// Steps by their odometry (which carries the step), waiting for the step's frame and
    /// the planner's report of the step before.
    join: StepJoin<DroneState>,
    statuses: StepBuffer<PlannerStatus>,
    /// Game time of the latest state published: a re-sent step gets it again (estimating
    /// again at the same time, with nothing applied since, gives the same state).
    last_t: Option<f64>,
    markers: Option<MarkerPacer>,
    /// Input frames refused so far (each reported once).
    gate: convert::FrameGate,
    /// Build `odom` -> `base_link` for `/tf` (not when nothing reads it).
    tf: bool,
    /// What the stepper wrote as a [`Stepper`], for its host to take.
    out: EstimatorOutput,
}

impl EstimatorStepper {
    /// `sensor_period`: control steps between sensor frames (lockstep waits for a frame on
    /// those steps).
    pub fn new(est: ArenaEstimator, clock: StepClock, sensor_period: u64, lockstep: bool) -> Self {
        EstimatorStepper { est, clock, sensor_period, lockstep, frames: StepBuffer::default(), join: StepJoin::default(), statuses: StepBuffer::default(), last_t: None, markers: None, gate: convert::FrameGate::default(), tf: true, out: EstimatorOutput::default() }
    }

    /// The stepper the node's parameters make for a game played by `rules` whose first
    /// step is stamped `start_ns` (no markers or transforms: the node adds them; the
    /// in-process set builds it so).
    pub fn for_game(p: &EstimatorNodeParams, rules: Rules, start_ns: i64) -> Self {
        let est = match p.sensor_model {
            SensorModel::Oracle => ArenaEstimator::new(rules, p.estimator.clone()),
            SensorModel::Camera => ArenaEstimator::anonymous(rules, p.estimator.clone()),
        };
        EstimatorStepper::new(est, p.control.clock().starting_at(start_ns), p.sensing.period_steps(&p.control), p.lockstep)
    }

    /// The stepper as the node's parameters set it up, markers included.
    pub fn from_params(p: &EstimatorNodeParams) -> Result<Self, RulesLoadError> {
        let rules = p.rules()?;
        let mut s = EstimatorStepper::for_game(p, rules.clone(), 0);
        // REP 105: map -> odom once (latched), with the arena outline.
        s.out.static_markers.push(markers::static_markers(&rules));
        s.out.static_transforms.push(convert::static_transforms());
        Ok(s.with_markers(rules, p.markers_period_s))
    }

    /// Also draw `/arena/markers` every `period_s` of game time (0: never).
    pub fn with_markers(mut self, rules: Rules, period_s: f64) -> Self {
        let period_ns = game_model::time::to_nanos(period_s);
        self.markers = (period_ns > 0).then_some(MarkerPacer { rules, period_ns, next_ns: 0, status: None });
        self
    }

    /// Whether it tracks anonymous detections (the camera's) rather than robot ids.
    pub fn is_anonymous(&self) -> bool {
        self.est.is_anonymous()
    }

    pub fn set_params(&mut self, p: EstimatorParams) -> Result<(), EstimatorError> {
        self.est.set_params(p)
    }

    /// A detection frame (`/arena/detections`), in `map` (or `odom`, the same here); a
    /// frame in any other is dropped and reported once.
    pub fn detections(&mut self, m: &sm::Detections, out: &mut EstimatorOutput) {
        if let Err(bad) = self.gate.admit(topics::DETECTIONS.name, "shepherd_msgs/Detections", "header.frame_id", &m.header.frame_id, &convert::MAP_FRAMES) {
            out.bad.extend(bad);
            return;
        }
        let frame = if self.est.is_anonymous() {
            match convert::camera_frame_from(m) {
                Ok(f) => Frame::Camera(f),
                Err(e) => {
                    // Its step still comes (with nothing seen) so that lockstep goes on.
                    out.bad.push((topics::DETECTIONS.name, e.to_string()));
                    Frame::Camera(CameraFrame { t: convert::seconds(&m.header.stamp), detections: Vec::new(), footprints: Vec::new() })
                }
            }
        } else {
            let (_, robots, obstacles) = convert::detections_from(m);
            Frame::Oracle(robots, obstacles)
        };
        if self.lockstep {
            self.frames.insert(m.header.stamp.to_nanos(), frame);
            self.ready(out);
        } else {
            apply_frame(&mut self.est, &frame, &mut out.bad);
        }
    }

    /// A planner report (`/planner/status`).
    pub fn status(&mut self, m: &sm::PlannerStatus, out: &mut EstimatorOutput) {
        match convert::status_from(m) {
            Ok(s) if self.lockstep => self.statuses.insert(m.header.stamp.to_nanos(), s),
            Ok(s) => apply_status(&mut self.est, &s),
            Err(e) => out.bad.push((topics::PLANNER_STATUS.name, e.to_string())),
        }
        if let Some(mk) = &mut self.markers {
            mk.status = Some(m.clone());
        }
        if self.lockstep {
            self.ready(out);
        }
    }

    /// A drone odometry sample (`/drone/odom`): the step to estimate. Its pose is in `odom`
    /// (REP 105; `map` is taken too, the transform being the identity), of `base_link`;
    /// another frame is dropped and reported once. Each sample taken gives `odom` ->
    /// `base_link` for `/tf`.
    pub fn odometry(&mut self, m: &Odometry, out: &mut EstimatorOutput) {
        const M: &str = "nav_msgs/Odometry";
        let frames = self
            .gate
            .admit(topics::DRONE_ODOM.name, M, "header.frame_id", &m.header.frame_id, &convert::MAP_FRAMES)
            .and_then(|()| self.gate.admit(topics::DRONE_ODOM.name, M, "child_frame_id", &m.child_frame_id, &[convert::BASE_FRAME]));
        if let Err(bad) = frames {
            out.bad.extend(bad);
            return;
        }
        let d = match convert::drone_from_odometry(m) {
            Ok(d) => d,
            Err(e) => {
                out.bad.push((topics::DRONE_ODOM.name, e.to_string()));
                return;
            }
        };
        if self.tf {
            out.transforms.push(convert::odometry_transform(m));
        }
        if !self.lockstep {
            match self.est.on_drone_state(&d) {
                Ok(()) => {
                    let e = self.est.estimate(d.t);
                    self.publish(convert::arena_msg(&e), out);
                }
                Err(e) => out.bad.push((topics::DRONE_ODOM.name, e.to_string())),
            }
            return;
        }
        let t_ns = m.header.stamp.to_nanos();
        // The plant re-sent a step (its odometry came again): something it waits for was
        // lost downstream.
        let resend = self.join.offer(t_ns, d) != Arrival::New;
        let before = out.states.len();
        self.ready(out);
        // Send the latest state again so the chain can answer (identical, so harmless if
        // it was not lost).
        if resend && out.states.len() == before {
            if let Some(t) = self.last_t {
                let e = self.est.estimate(t);
                out.states.push(convert::arena_msg(&e));
            }
        }
    }

    /// Estimates every step whose inputs are complete, in order.
    fn ready(&mut self, out: &mut EstimatorOutput) {
        let (clock, sensor_period) = (self.clock, self.sensor_period);
        loop {
            let (frames, statuses) = (&self.frames, &self.statuses);
            let ready = |t_ns: i64| {
                let needs_frame = clock.index(t_ns).is_multiple_of(sensor_period);
                let status_ready = clock.is_first(t_ns) || statuses.contains(clock.prev(t_ns));
                (!needs_frame || frames.contains(t_ns)) && status_ready
            };
            let Some((t_ns, d)) = self.join.next_ready(ready) else { break };
            let prev = clock.prev(t_ns);
            if let Some(s) = self.statuses.take(prev) {
                apply_status(&mut self.est, &s);
            }
            if let Some(f) = self.frames.take(t_ns) {
                apply_frame(&mut self.est, &f, &mut out.bad);
            }
            if let Err(e) = self.est.on_drone_state(&d) {
                out.bad.push((topics::DRONE_ODOM.name, e.to_string()));
            }
            let e = self.est.estimate(d.t);
            self.publish(convert::arena_msg(&e), out);
            self.frames.drop_through(t_ns);
            self.statuses.drop_through(prev);
        }
    }

    fn publish(&mut self, state: sm::ArenaState, out: &mut EstimatorOutput) {
        if let Some(mk) = &mut self.markers {
            let t = state.header.stamp.to_nanos();
            if t >= mk.next_ns {
                mk.next_ns = t + mk.period_ns;
                out.markers.push(markers::arena_markers(&mk.rules, &state, mk.status.as_ref()));
            }
        }
        self.last_t = Some(convert::seconds(&state.header.stamp));
        out.states.push(state);
    }
}

impl Stepper for EstimatorStepper {
    fn ports(p: &mut Ports<Self>) {
        p.input(&topics::DETECTIONS, |s, m| with_own(s, |s| &mut s.out, |s, o| s.detections(m, o)))
            .input(&topics::DRONE_ODOM, |s, m| with_own(s, |s| &mut s.out, |s, o| s.odometry(m, o)))
            .input(&topics::PLANNER_STATUS, |s, m| with_own(s, |s| &mut s.out, |s, o| s.status(m, o)))
            .output(&topics::ARENA_STATE, |s| &mut s.out.states)
            .output(&topics::MARKERS, |s| &mut s.out.markers)
            .output(&topics::STATIC_MARKERS, |s| &mut s.out.static_markers)
            .output(&topics::TF, |s| &mut s.out.transforms)
            .output(&topics::TF_STATIC, |s| &mut s.out.static_transforms);
    }
    fn bad(&mut self) -> &mut Vec<BadInput> {
        &mut self.out.bad
    }
    fn unread(&mut self, topic: &'static str) {
        if topic == topics::TF.name {
            self.tf = false;
        } else if topic == topics::MARKERS.name {
            self.markers = None;
        }
    }
}

impl Node for EstimatorStepper {
    type Params = EstimatorNodeParams;
    const NAME: &'static str = crate::nodes::ARENA_ESTIMATOR.exec;
    const LIVE: &'static [&'static str] = &["estimator"];
    fn from_params(p: &EstimatorNodeParams) -> anyhow::Result<Self> {
        Ok(EstimatorStepper::from_params(p)?)
    }
    fn set_params(&mut self, p: EstimatorNodeParams) -> anyhow::Result<()> {
        Ok(EstimatorStepper::set_params(self, p.estimator)?)
    }
}

fn apply_frame(est: &mut ArenaEstimator, frame: &Frame, bad: &mut Vec<BadInput>) {
    let (robots, obstacles) = match frame {
        Frame::Oracle(robots, obstacles) => (robots, obstacles),
        Frame::Camera(f) => {
            if let Err(e) = est.on_camera_frame(f) {
                bad.push((topics::DETECTIONS.name, e.to_string()));
            }
            return;
        }
    };
    for d in robots {
        if let Err(e) = est.on_robot_detection(d) {
            bad.push((topics::DETECTIONS.name, e.to_string()));
        }
    }
    for d in obstacles {
        if let Err(e) = est.on_obstacle_detection(d) {
            bad.push((topics::DETECTIONS.name, e.to_string()));
        }
    }
}

fn apply_status(est: &mut ArenaEstimator, s: &PlannerStatus) {
    if s.outcome == ActionOutcome::Accomplished {
        if let Some(target) = s.target {
            est.on_action_accomplished(target, s.action, s.t);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stepper() -> EstimatorStepper {
        let p = EstimatorNodeParams { lockstep: false, ..EstimatorNodeParams::default() };
        EstimatorStepper::from_params(&p).unwrap()
    }

    fn odom(frame: &str, child: &str) -> Odometry {
        let mut m = Odometry::default();
        m.header.frame_id = frame.into();
        m.header.stamp = convert::time_of(1.0);
        m.child_frame_id = child.into();
        m.pose.pose.position.x = 3.0;
        m.pose.pose.orientation.w = 1.0;
        m
    }

    fn detections(frame: &str, x: f64) -> sm::Detections {
        let mut m = sm::Detections { robots: vec![sm::RobotDetection { id: 2, x, y: 4.0, heading: 0.0 }], ..Default::default() };
        m.header.frame_id = frame.into();
        m.header.stamp = convert::time_of(1.0);
        m
    }

    /// Lockstep: step k is estimated only once the planner's report of step k - 1 is in, so
    /// an action the planner accomplished during k - 1 (one the drone's odometry does not
    /// show: it is far from the robot) is in step k's state, however the topics interleave.
    #[test]
    fn a_step_waits_for_the_planners_report_of_the_step_before() {
        use game_model::Action;
        use std::f64::consts::PI;
        let p = EstimatorNodeParams::default();
        assert!(p.lockstep && p.sensing.period_steps(&p.control) > 1, "the default node: lockstep, no frame on step 1");
        let dt = p.control.dt();
        let t1 = convert::time_of(dt);
        let rules = p.rules().unwrap();
        // Step 0: robot 2 seen at (5, 4) facing +x; the drone hovers far away at (15, 15).
        let run = |report: Option<Action>| {
            let mut s = EstimatorStepper::for_game(&p, rules.clone(), 0);
            let mut out = EstimatorOutput::default();
            let mut frame = detections("map", 5.0);
            frame.header.stamp = convert::time_of(0.0);
            let mut o = odom("odom", "base_link");
            (o.pose.pose.position.x, o.pose.pose.position.y, o.pose.pose.position.z) = (15.0, 15.0, 2.0);
            o.header.stamp = convert::time_of(0.0);
            s.detections(&frame, &mut out);
            s.odometry(&o, &mut out);
            assert_eq!(out.states.len(), 1, "step 0 needs no report: {:?}", out.bad);
            // Step 1's odometry comes before the report of step 0.
            o.header.stamp = t1.clone();
            s.odometry(&o, &mut out);
            assert_eq!(out.states.len(), 1, "step 1 is not estimated before the planner's report of step 0");
            let mut st = sm::PlannerStatus::default();
            st.header.stamp = convert::time_of(0.0);
            if let Some(a) = report {
                (st.has_target, st.target, st.action, st.outcome) = (true, 2, a as u8, sm::PlannerStatus::OUTCOME_ACCOMPLISHED);
            }
            s.status(&st, &mut out);
            assert!(out.bad.is_empty(), "{:?}", out.bad);
            assert_eq!(out.states.len(), 2, "the report completes step 1");
            let st1 = &out.states[1];
            assert_eq!(st1.header.stamp, t1.clone());
            st1.robots.iter().find(|r| r.id == 2).unwrap().turn_remaining.abs()
        };
        // A top touch adds a quarter of a reversal's turn (pi/4, eq. 8) that has just begun.
        let added = run(Some(Action::Top)) - run(None);
        let rate = rules.robots.turn_rate();
        assert!(added > PI / 4.0 - rate * dt - 1e-9 && added <= PI / 4.0 + 1e-9, "the touch's turn in step 1's state: {added} rad more to turn");
    }

    /// REP 105 (issue 10, item 7): odometry in `odom` (or `map`) of `base_link` is taken and
    /// gives `odom` -> `base_link` for /tf; any other frame is dropped and reported once.
    #[test]
    fn inputs_in_a_wrong_frame_are_dropped_and_named_once() {
        let mut s = stepper();
        let mut out = EstimatorOutput::default();
        s.odometry(&odom("odom", "base_link"), &mut out);
        assert_eq!((out.states.len(), out.bad.len()), (1, 0), "{:?}", out.bad);
        let tf = &out.transforms[0].transforms[0];
        assert_eq!((tf.header.frame_id.as_str(), tf.child_frame_id.as_str(), tf.transform.translation.x), ("odom", "base_link", 3.0));
        out.clear();
        s.odometry(&odom("map", "base_link"), &mut out);
        assert_eq!((out.states.len(), out.bad.len()), (1, 0), "map is odom here: {:?}", out.bad);
        out.clear();
        for _ in 0..3 {
            s.odometry(&odom("camera_link", "base_link"), &mut out);
        }
        assert_eq!(out.states.len(), 0, "dropped");
        assert_eq!(out.bad.len(), 1, "reported once: {:?}", out.bad);
        assert!(out.bad[0].1.contains("'camera_link'") && out.bad[0].1.contains("header.frame_id"), "{:?}", out.bad);
        out.clear();
        s.odometry(&odom("odom", "imu_link"), &mut out);
        assert!(out.states.is_empty() && out.bad[0].1.contains("child_frame_id 'imu_link'"), "{:?}", out.bad);
        out.clear();
        // Detections: a camera frame (no transform known) is dropped; map is taken.
        s.detections(&detections("camera_optical", 9.0), &mut out);
        s.detections(&detections("camera_optical", 9.0), &mut out);
        assert_eq!(out.bad.len(), 1, "{:?}", out.bad);
        s.detections(&detections("map", 5.0), &mut out);
        s.odometry(&odom("odom", "base_link"), &mut out);
        let r = out.states.last().unwrap().robots.iter().find(|r| r.id == 2).expect("robot 2 estimated from the map detection");
        assert_eq!(r.x, 5.0, "the camera-frame detection at x = 9 was not used");
    }
}
