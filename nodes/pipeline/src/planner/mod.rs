//! The `trajectory_planner` node: flies the decider's actions in three phases (cruise,
//! track, approach) from `/arena/state`; publishes `/planner/setpoint` and
//! `/planner/status` every control step.
//!
//! Lockstep: step k is flown once the arena state of step k is in and, when the planner is
//! idle, the decider's answer for step k. Free-running: each arena state is flown at once,
//! with the latest decision when the planner is idle.

use game_model::interfaces::{ArenaEstimate, Decision, PlannerStatus, TrajectorySetpoint};
use game_model::{Action, Rules};
use node_runtime::node_parameters;
use shepherd_msgs::shepherd_msgs::msg as sm;
use trajectory_planner::{PlannerParams, ThreePhasePlanner};

use crate::convert;
use crate::lockstep::{Arrival, BadInput, ControlRate, StepBuffer, StepJoin};
use crate::rules::{GameParams, GameRules, RulesLoadError};
use crate::host::Node;
use crate::stepper::{with_own, Ports, Stepper};
use crate::topics;

node_parameters! {
    /// Parameters of the trajectory_planner node.
    pub struct PlannerNodeParams {
        #[common] pub game: GameParams,
        #[common] pub control: ControlRate,
        /// Fly step by step in lockstep with the plant.
        pub lockstep: bool = true,
        /// Planner gains, speeds, altitudes and phase thresholds.
        pub planner: PlannerParams = PlannerParams::default(),
    }
}

crate::rules::game_rules!(PlannerNodeParams);

impl node_runtime::NodeParameters for PlannerNodeParams {
    fn validate(&self) -> Result<(), String> {
        self.control.check()?;
        self.planner.validate().map_err(|e| e.to_string())
    }
}

/// One control step flown: `/planner/setpoint` and `/planner/status`.
pub type FlownStep = (sm::TrajectorySetpoint, sm::PlannerStatus);

/// What the planner publishes in answer to its inputs (each input appends; the caller clears it).
#[derive(Default)]
pub struct PlannerOutput {
    /// `/planner/setpoint` and `/planner/status`, one of each per step flown, in step order.
    pub setpoints: Vec<sm::TrajectorySetpoint>,
    pub statuses: Vec<sm::PlannerStatus>,
    pub bad: Vec<BadInput>,
}

impl PlannerOutput {
    pub fn clear(&mut self) {
        self.setpoints.clear();
        self.statuses.clear();
        self.bad.clear();
    }

    fn push(&mut self, (sp, status): FlownStep) {
        self.setpoints.push(sp);
        self.statuses.push(status);
    }

    /// The steps flown, in order.
    pub fn steps(&self) -> impl Iterator<Item = (&sm::TrajectorySetpoint, &sm::PlannerStatus)> {
        self.setpoints.iter().zip(&self.statuses)
    }
}

/// The planner core in its node's sequencing.
pub struct PlannerStepper {
    planner: ThreePhasePlanner,
    lockstep: bool,
    /// Steps by their arena state, waiting (while the planner is idle) for the step's decision.
    join: StepJoin<ArenaEstimate>,
    decisions: StepBuffer<Decision>,
    /// Free-running: the decider's latest decision, not yet flown.
    latest_decision: Option<Decision>,
    /// What the last step flown gave.
    last_out: Option<(TrajectorySetpoint, PlannerStatus)>,
    /// Input frames refused so far (each reported once).
    gate: convert::FrameGate,
    /// What the stepper wrote as a [`Stepper`], for its host to take.
    out: PlannerOutput,
}

impl PlannerStepper {
    pub fn new(planner: ThreePhasePlanner, lockstep: bool) -> Self {
        PlannerStepper { planner, lockstep, join: StepJoin::default(), decisions: StepBuffer::default(), latest_decision: None, last_out: None, gate: convert::FrameGate::default(), out: PlannerOutput::default() }
    }

    /// The stepper the node's parameters make for a game played by `rules`.
    pub fn for_game(p: &PlannerNodeParams, rules: Rules) -> Self {
        PlannerStepper::new(ThreePhasePlanner::new(rules, p.planner.clone(), p.control.dt()), p.lockstep)
    }

    pub fn from_params(p: &PlannerNodeParams) -> Result<Self, RulesLoadError> {
        Ok(PlannerStepper::for_game(p, p.rules()?))
    }

    /// A decision (`/decider/decision`).
    pub fn decision(&mut self, m: &sm::Decision, out: &mut PlannerOutput) {
        match convert::decision_from(m) {
            Ok(d) if self.lockstep => {
                self.decisions.insert(m.header.stamp.to_nanos(), d);
                self.ready(out);
            }
            Ok(d) => self.latest_decision = Some(d),
            Err(e) => out.bad.push((topics::DECISION.name, e.to_string())),
        }
    }

    /// An arena state (`/arena/state`, in `map`; another frame is dropped and reported
    /// once): the step to fly.
    pub fn state(&mut self, m: &sm::ArenaState, out: &mut PlannerOutput) {
        if let Err(bad) = self.gate.admit_arena_state(m) {
            out.bad.extend(bad);
            return;
        }
        let a = match convert::arena_from(m) {
            Ok(a) => a,
            Err(e) => {
                out.bad.push((topics::ARENA_STATE.name, e.to_string()));
                return;
            }
        };
        if !self.lockstep {
            let d = if self.planner.is_idle() { self.latest_decision.take() } else { None };
            let flown = self.fly(&a, d, &mut out.bad);
            out.push(messages(&flown));
            return;
        }
        let t_ns = m.header.stamp.to_nanos();
        match self.join.offer(t_ns, a) {
            Arrival::New => self.ready(out),
            Arrival::Again => {
                self.ready(out);
                if let (true, Some(last)) = (self.join.done() < t_ns, &self.last_out) {
                    // Re-sent while this step waits for its decision: the decider may lack
                    // the status of the step before (lost, or the decider was restarted);
                    // send the last step's messages again (the plant ignores the stale
                    // setpoint).
                    out.push(messages(last));
                }
            }
            Arrival::Answered => {
                if let Some(last) = &self.last_out {
                    // The plant re-sent this step: the setpoint or the status may have been
                    // lost; send them again (identical).
                    out.push(messages(last));
                }
            }
            Arrival::Stale => {}
        }
    }

    /// Flies every step whose inputs are complete, in order.
    fn ready(&mut self, out: &mut PlannerOutput) {
        loop {
            let (idle, decisions) = (self.planner.is_idle(), &self.decisions);
            let Some((t_ns, a)) = self.join.next_ready(|t| !idle || decisions.contains(t)) else { break };
            let d = if idle { self.decisions.take(t_ns) } else { None };
            let flown = self.fly(&a, d, &mut out.bad);
            out.push(messages(&flown));
            self.last_out = Some(flown);
            self.decisions.drop_through(t_ns);
        }
    }

    fn fly(&mut self, a: &ArenaEstimate, d: Option<Decision>, bad: &mut Vec<BadInput>) -> (TrajectorySetpoint, PlannerStatus) {
        if let Some(d) = d {
            if d.search.is_some() || (d.target.is_some() && d.action != Action::None) {
                if let Err(e) = self.planner.set_decision(&d) {
                    bad.push((topics::DECISION.name, e.to_string()));
                }
            }
        }
        self.planner.tick(a.t, &a.drone, a)
    }
}

impl Stepper for PlannerStepper {
    fn ports(p: &mut Ports<Self>) {
        p.input(&topics::ARENA_STATE, |s, m| with_own(s, |s| &mut s.out, |s, o| s.state(m, o)))
            .input(&topics::DECISION, |s, m| with_own(s, |s| &mut s.out, |s, o| s.decision(m, o)))
            .output(&topics::SETPOINT, |s| &mut s.out.setpoints)
            .output(&topics::PLANNER_STATUS, |s| &mut s.out.statuses);
    }
    fn bad(&mut self) -> &mut Vec<BadInput> {
        &mut self.out.bad
    }
}

impl Node for PlannerStepper {
    type Params = PlannerNodeParams;
    const NAME: &'static str = crate::nodes::TRAJECTORY_PLANNER.exec;
    fn from_params(p: &PlannerNodeParams) -> anyhow::Result<Self> {
        let s = PlannerStepper::from_params(p)?;
        match p.planner.cruise {
            trajectory_planner::CruiseMode::Field => log::info!("cruise: velocity field"),
            trajectory_planner::CruiseMode::Mppi => log::info!("cruise: path-integral (MPPI), {} samples x {} steps of {} s", p.planner.mppi.samples, p.planner.mppi.steps(), p.planner.mppi.step_s),
        }
        Ok(s)
    }
}

fn messages((sp, status): &(TrajectorySetpoint, PlannerStatus)) -> FlownStep {
    (convert::setpoint_msg(sp), convert::status_msg(status))
}
