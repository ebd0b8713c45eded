//! The lockstep sequencing of the estimator and decider nodes, as plain state machines over
//! the messages they receive: step k is processed once every input of step k is in, so the
//! result does not depend on arrival order. The node shells feed them from DDS; `shepherd
//! eval` feeds them from a bag, which is how a bag's decisions are reproduced offline.

use std::collections::BTreeMap;

use arena_estimator::ArenaEstimator;
use game_model::interfaces::{ActionOutcome, ArenaEstimate, Decision, DroneState, PlannerStatus};
use game_model::{Action, ObstacleDetection, RobotDetection};
use lut_decider::Policy;
use node_runtime::{convert, topics};
use shepherd_msgs::nav_msgs::msg::Odometry;
use shepherd_msgs::shepherd_msgs::msg as sm;

/// Messages of one topic keyed by their stamp (ns), for lockstep: a node processes step k
/// once every input of step k is here. Duplicates (the plant re-sends a step until it is
/// answered) replace each other.
pub struct StepBuffer<T> {
    items: BTreeMap<i64, T>,
}

impl<T> Default for StepBuffer<T> {
    fn default() -> Self {
        StepBuffer { items: BTreeMap::new() }
    }
}

impl<T> StepBuffer<T> {
    pub fn insert(&mut self, stamp: i64, v: T) {
        self.items.insert(stamp, v);
    }
    pub fn get(&self, stamp: i64) -> Option<&T> {
        self.items.get(&stamp)
    }
    pub fn take(&mut self, stamp: i64) -> Option<T> {
        self.items.remove(&stamp)
    }
    /// Drops everything at or before `stamp`.
    pub fn drop_through(&mut self, stamp: i64) {
        self.items = self.items.split_off(&(stamp + 1));
    }
    pub fn first_after(&self, stamp: i64) -> Option<i64> {
        self.items.range(stamp + 1..).next().map(|(k, _)| *k)
    }
    pub fn latest(&self) -> Option<(&i64, &T)> {
        self.items.iter().next_back()
    }
    pub fn len(&self) -> usize {
        self.items.len()
    }
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }
}

/// Control step length in nanoseconds.
pub fn step_nanos(control_rate_hz: f64) -> i64 {
    game_model::time::to_nanos(1.0 / control_rate_hz)
}

/// A rejected input: (topic, what was wrong).
pub type BadInput = (&'static str, String);

type Frame = (Vec<RobotDetection>, Vec<ObstacleDetection>);

/// The estimator's lockstep: step k is estimated once its odometry, its detections (on
/// sensor steps) and the planner status of step k-1 are in.
pub struct EstimatorStepper {
    pub est: ArenaEstimator,
    dt_ns: i64,
    control_rate_hz: f64,
    sensor_rate_hz: f64,
    frames: StepBuffer<Frame>,
    drones: StepBuffer<DroneState>,
    statuses: StepBuffer<PlannerStatus>,
    done: i64,
    resend: bool,
    /// Inputs rejected since the caller last drained this.
    pub bad: Vec<BadInput>,
}

impl EstimatorStepper {
    pub fn new(est: ArenaEstimator, control_rate_hz: f64, sensor_rate_hz: f64) -> Self {
        EstimatorStepper { est, dt_ns: step_nanos(control_rate_hz), control_rate_hz, sensor_rate_hz, frames: StepBuffer::default(), drones: StepBuffer::default(), statuses: StepBuffer::default(), done: -1, resend: false, bad: Vec::new() }
    }

    /// The plant re-sent a step (its odometry came again): it is waiting for something that
    /// was lost on the way, so the latest output should go out again. Clears the flag.
    pub fn take_resend(&mut self) -> bool {
        std::mem::take(&mut self.resend)
    }

    pub fn detections(&mut self, m: &sm::Detections) {
        let (_, r, o) = convert::detections_from(m);
        self.frames.insert(m.header.stamp.to_nanos(), (r, o));
    }

    pub fn status(&mut self, m: &sm::PlannerStatus) {
        match convert::status_from(m) {
            Ok(s) => self.statuses.insert(m.header.stamp.to_nanos(), s),
            Err(e) => self.bad.push((topics::PLANNER_STATUS.name, e.to_string())),
        }
    }

    pub fn odometry(&mut self, m: &Odometry) {
        match convert::drone_from_odometry(m) {
            Ok(d) => {
                let t_ns = m.header.stamp.to_nanos();
                if t_ns <= self.done || self.drones.get(t_ns).is_some() {
                    self.resend = true;
                }
                if t_ns > self.done {
                    self.drones.insert(t_ns, d);
                }
            }
            Err(e) => self.bad.push((topics::DRONE_ODOM.name, e.to_string())),
        }
    }

    /// Applies a detection frame at once (free-running).
    pub fn apply_frame(&mut self, m: &sm::Detections) {
        let (_, r, o) = convert::detections_from(m);
        apply_frame(&mut self.est, &(r, o), &mut self.bad);
    }

    /// Applies a planner report at once (free-running).
    pub fn apply_status(&mut self, m: &sm::PlannerStatus) {
        match convert::status_from(m) {
            Ok(s) => apply_status(&mut self.est, &s),
            Err(e) => self.bad.push((topics::PLANNER_STATUS.name, e.to_string())),
        }
    }

    /// Every step whose inputs are complete, estimated in order.
    pub fn ready(&mut self) -> Vec<ArenaEstimate> {
        let mut out = Vec::new();
        loop {
            let Some(t_ns) = self.drones.first_after(self.done) else { break };
            let step = (t_ns / self.dt_ns) as u64;
            let needs_frame = game_model::time::is_sensor_step(step, self.control_rate_hz, self.sensor_rate_hz);
            let prev = t_ns - self.dt_ns;
            let status_ready = step == 0 || self.statuses.get(prev).is_some();
            if (needs_frame && self.frames.get(t_ns).is_none()) || !status_ready {
                break;
            }
            if let Some(s) = self.statuses.take(prev) {
                apply_status(&mut self.est, &s);
            }
            if let Some(f) = self.frames.take(t_ns) {
                apply_frame(&mut self.est, &f, &mut self.bad);
            }
            let d = self.drones.take(t_ns).expect("present");
            if let Err(e) = self.est.on_drone_state(&d) {
                self.bad.push((topics::DRONE_ODOM.name, e.to_string()));
            }
            out.push(self.est.estimate(d.t));
            self.done = t_ns;
            self.drones.drop_through(t_ns);
            self.frames.drop_through(t_ns);
            self.statuses.drop_through(prev);
        }
        out
    }
}

fn apply_frame(est: &mut ArenaEstimator, (robots, obstacles): &Frame, bad: &mut Vec<BadInput>) {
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

/// The decider's pacing: while the planner is idle it decides at every arena state, except
/// that after deciding to wait it waits `wait_s` before asking the policy again.
pub struct DecisionPacer {
    pub policy: Box<dyn Policy>,
    wait_s: f64,
    next_decision: f64,
}

impl DecisionPacer {
    pub fn new(policy: Box<dyn Policy>, wait_s: f64) -> Self {
        DecisionPacer { policy, wait_s, next_decision: 0.0 }
    }
    pub fn decide(&mut self, arena: &ArenaEstimate) -> Decision {
        if arena.t < self.next_decision {
            return Decision::wait(arena.t);
        }
        let d = self.policy.decide(arena);
        if d.target.is_none() || d.action == Action::None {
            self.next_decision = arena.t + self.wait_s;
        }
        d
    }
}

/// The decider's lockstep: the arena state of step k is decided on once the planner's status
/// of step k-1 says whether it is idle; a decision is made only when it is.
pub struct DeciderStepper {
    pub pacer: DecisionPacer,
    dt_ns: i64,
    states: StepBuffer<ArenaEstimate>,
    idle_after: StepBuffer<bool>,
    done: i64,
    resend: bool,
    pub bad: Vec<BadInput>,
}

impl DeciderStepper {
    pub fn new(pacer: DecisionPacer, control_rate_hz: f64) -> Self {
        DeciderStepper { pacer, dt_ns: step_nanos(control_rate_hz), states: StepBuffer::default(), idle_after: StepBuffer::default(), done: -1, resend: false, bad: Vec::new() }
    }

    /// The arena state of the step last decided on came again (the plant re-sent it): the
    /// decision of that step should go out again. Clears the flag.
    pub fn take_resend(&mut self) -> bool {
        std::mem::take(&mut self.resend)
    }

    /// The last step processed (ns), -1 before the first.
    pub fn done(&self) -> i64 {
        self.done
    }

    pub fn state(&mut self, m: &sm::ArenaState) {
        match convert::arena_from(m) {
            Ok(a) => {
                let t_ns = m.header.stamp.to_nanos();
                if t_ns > self.done {
                    self.states.insert(t_ns, a);
                } else if t_ns == self.done {
                    self.resend = true;
                }
            }
            Err(e) => self.bad.push((topics::ARENA_STATE.name, e.to_string())),
        }
    }

    pub fn status(&mut self, m: &sm::PlannerStatus) {
        match convert::status_from(m) {
            Ok(s) => self.idle_after.insert(m.header.stamp.to_nanos(), s.phase == game_model::interfaces::FlightPhase::Idle),
            Err(e) => self.bad.push((topics::PLANNER_STATUS.name, e.to_string())),
        }
    }

    /// The decisions of every step whose inputs are complete, in order.
    pub fn ready(&mut self) -> Vec<Decision> {
        let mut out = Vec::new();
        loop {
            let Some(t_ns) = self.states.first_after(self.done) else { break };
            let prev = t_ns - self.dt_ns;
            let idle = if t_ns / self.dt_ns == 0 {
                true
            } else {
                match self.idle_after.get(prev) {
                    Some(i) => *i,
                    None => break,
                }
            };
            let a = self.states.take(t_ns).expect("present");
            if idle {
                out.push(self.pacer.decide(&a));
            }
            self.done = t_ns;
            self.states.drop_through(t_ns);
            self.idle_after.drop_through(prev);
        }
        out
    }
}
