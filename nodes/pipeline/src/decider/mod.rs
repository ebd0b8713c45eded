//! The `decider` node: decides, whenever the planner is idle, which robot to act on and
//! how (the paper's greedy LUT policy, the rollout policy, or none), from `/arena/state`.
//! Publishes `/decider/decision` (a decision with no target means "wait").
//!
//! Lockstep: at step k it needs the arena state of step k and the planner status of step
//! k-1 (which says whether the planner is idle at step k). While the planner is idle it
//! answers every step, so the planner never waits for a decision that will not come.
//! Free-running: it decides on each arena state while the planner last said it was idle.

pub mod assets;

use std::path::PathBuf;

use game_model::interfaces::{ArenaEstimate, Decision, FlightPhase};
use game_model::{Action, ActionDelayPredictor, Rules, SensorModel};
pub use policies::{PolicyAssets, PolicyOptions, PolicySpec};
use policies::{DqnMeta, Lut, Policy, PolicyName, QNet, RolloutParams, Sampling, SearchParams, TurningRobot};
use node_runtime::node_parameters;
use node_runtime::params::{in_ranges, MAX_SECONDS};
use shepherd_msgs::shepherd_msgs::msg as sm;

use crate::convert;
use crate::lockstep::{Arrival, BadInput, ControlRate, StepBuffer, StepClock, StepJoin};
use crate::rules::{GameParams, GameRules};
use crate::host::Node;
use crate::stepper::{with_own, Ports, Stepper};
use crate::topics;
use assets::AssetError;

node_parameters! {
    /// Parameters of the decider node.
    pub struct DeciderNodeParams {
        #[common] pub game: GameParams,
        #[common] pub control: ControlRate,
        /// Decision policy, by its name in the policy registry, policies::registry (today paper-lut, rollout, idle, dqn; an unknown name is refused with the list of known ones).
        pub policy: PolicyName = PolicyName::Rollout,
        /// Seed of the rollout policy's random streams (the game's seed reproduces `shepherd sim`).
        pub seed: u64 = 1,
        /// LUT file from `shepherd lut build` (paper-lut).
        pub lut_file: String = String::new(),
        /// Samples per LUT cell M of the table `shepherd launch` builds when lut_file is empty.
        pub samples: u64 = 1200,
        /// Seed of that LUT build.
        pub lut_seed: u64 = 1,
        /// How that LUT build draws its samples: common (the three operations of a cell share them) or independent (Alg. 2).
        pub lut_sampling: Sampling = Sampling::Common,
        /// paper-lut: the heading a still-turning robot is looked up at: natural, current, after-turn or excluded.
        pub turning_robot: TurningRobot = TurningRobot::Natural,
        /// Action-delay predictor file from `shepherd delay fit` (rollout).
        pub delay_file: String = String::new(),
        /// Q-network weights (safetensors) from `shepherd dqn train` (dqn).
        pub dqn_file: String = String::new(),
        /// After a decision to wait, decide again this much later, s.
        pub wait_s: f64 = 0.5,
        /// Answer step by step in lockstep with the plant.
        pub lockstep: bool = true,
        /// Rollout policy settings.
        pub rollout: RolloutParams = RolloutParams::default(),
        /// What the arena state comes from: `oracle` (exact, every robot) or `camera` (a
        /// tracker's belief: targets weighed by the chance of finding them, and search
        /// flights, by the `search` settings).
        pub sensor_model: SensorModel = SensorModel::Oracle,
        /// Deciding on a camera's belief (`sensor_model: camera`).
        pub search: SearchParams = SearchParams::default(),
    }
}

crate::rules::game_rules!(DeciderNodeParams);

impl node_runtime::NodeParameters for DeciderNodeParams {
    fn validate(&self) -> Result<(), String> {
        self.control.check()?;
        in_ranges(&[
            ("samples", self.samples as f64, 1.0, policies::MAX_SAMPLES_PER_CELL as f64),
            ("wait_s", self.wait_s, 1e-3, MAX_SECONDS),
            ("rollout.samples", self.rollout.samples as f64, 1.0, 10_000.0),
        ])?;
        self.search.validate()
    }
}

/// The decider's assets: the files its parameters name, each checked against its rules;
/// a file the policy needs but the parameters do not name is an error that says how to
/// make one.
struct FileAssets<'a> {
    p: &'a DeciderNodeParams,
    rules: Rules,
}

impl FileAssets<'_> {
    fn file(&self, path: &str, what: &'static str, param: &'static str, make: String) -> Result<PathBuf, AssetError> {
        if path.is_empty() {
            Err(AssetError::Missing { policy: self.p.policy, what, param, make })
        } else {
            Ok(PathBuf::from(path))
        }
    }
}

impl PolicyAssets for FileAssets<'_> {
    type Error = AssetError;
    fn predictor(&self) -> Result<ActionDelayPredictor, AssetError> {
        let path = self.file(&self.p.delay_file, "an action-delay predictor", "delay_file", format!("shepherd delay fit --preset {} --out FILE", self.p.game.preset))?;
        assets::load_predictor(&path, &self.rules)
    }
    fn lut(&self) -> Result<Lut, AssetError> {
        let p = self.p;
        let path = self.file(&p.lut_file, "a reward lookup table", "lut_file", format!("shepherd lut build --preset {} --samples {} --seed {} --out FILE", p.game.preset, p.samples, p.lut_seed))?;
        assets::load_lut(&path, &self.rules)
    }
    fn dqn(&self) -> Result<(QNet, DqnMeta), AssetError> {
        let path = self.file(&self.p.dqn_file, "a trained Q-network", "dqn_file", format!("shepherd dqn train --preset {} --steps 20000 --out FILE", self.p.game.preset))?;
        assets::load_dqn(&path, &self.rules)
    }
}

/// The policy the parameters name, through the registry, with its asset files loaded and
/// checked.
pub fn load_policy(p: &DeciderNodeParams) -> Result<PolicySpec, AssetError> {
    let assets = FileAssets { p, rules: p.rules()? };
    let spec = PolicySpec::load(p.policy, &PolicyOptions { turning: p.turning_robot, rollout: p.rollout.clone() }, &assets)?;
    // A table's values assume the predictor it was built with (in the file): a delay_file
    // beside it that predicts otherwise would be silently unused.
    if let (PolicySpec::PaperLut(lut, _), false) = (&spec, p.delay_file.is_empty()) {
        let given = assets.predictor()?;
        if &given != lut.predictor() {
            return Err(AssetError::PredictorMismatch { lut: p.lut_file.clone().into(), delay: p.delay_file.clone().into() });
        }
    }
    Ok(spec)
}

/// The decider's pacing: while the planner is idle it decides at every arena state, except
/// that after deciding to wait it waits `wait_s` before asking the policy again.
pub struct DecisionPacer {
    policy: Box<dyn Policy>,
    wait_s: f64,
    next_decision: f64,
    /// How many times the policy was asked.
    pub policy_calls: u32,
}

impl DecisionPacer {
    pub fn new(policy: Box<dyn Policy>, wait_s: f64) -> Self {
        DecisionPacer { policy, wait_s, next_decision: 0.0, policy_calls: 0 }
    }

    /// The decision at game time `t`; `arena` is asked for only when the policy is.
    pub fn decide_at(&mut self, t: f64, arena: impl FnOnce() -> ArenaEstimate) -> Decision {
        if t < self.next_decision {
            return Decision::wait(t);
        }
        self.policy_calls += 1;
        let d = self.policy.decide(&arena());
        if d.search.is_none() && (d.target.is_none() || d.action == Action::None) {
            self.next_decision = t + self.wait_s;
        }
        d
    }
}

/// What the decider publishes in answer to its inputs (each input appends; the caller clears it).
#[derive(Default)]
pub struct DeciderOutput {
    /// `/decider/decision`, in step order.
    pub decisions: Vec<sm::Decision>,
    pub bad: Vec<BadInput>,
}

impl DeciderOutput {
    pub fn clear(&mut self) {
        self.decisions.clear();
        self.bad.clear();
    }
}

/// The decision core (a policy, paced) in its node's sequencing.
pub struct DeciderStepper {
    pacer: DecisionPacer,
    policy: PolicyName,
    clock: StepClock,
    lockstep: bool,
    /// Arena states waiting for the planner's status of the step before (converted only
    /// when a decision is made on them).
    join: StepJoin<sm::ArenaState>,
    /// Whether the planner was idle after each step (from its status).
    idle_after: StepBuffer<bool>,
    /// Free-running: the planner's latest status said idle.
    planner_idle: bool,
    last_decision: Option<Decision>,
    /// Input frames refused so far (each reported once).
    gate: convert::FrameGate,
    /// What the stepper wrote as a [`Stepper`], for its host to take.
    out: DeciderOutput,
}

impl DeciderStepper {
    pub fn new(pacer: DecisionPacer, policy: PolicyName, clock: StepClock, lockstep: bool) -> Self {
        DeciderStepper { pacer, policy, clock, lockstep, join: StepJoin::default(), idle_after: StepBuffer::default(), planner_idle: true, last_decision: None, gate: convert::FrameGate::default(), out: DeciderOutput::default() }
    }

    /// The stepper as the node's parameters set it up (asset files loaded).
    pub fn from_params(p: &DeciderNodeParams) -> Result<Self, AssetError> {
        let spec = load_policy(p)?;
        DeciderStepper::from_spec(&spec, p)
    }

    /// The stepper for a policy already loaded, with the rest from the parameters.
    pub fn from_spec(spec: &PolicySpec, p: &DeciderNodeParams) -> Result<Self, AssetError> {
        Ok(DeciderStepper::for_game(spec, p, &p.rules()?, p.seed))
    }

    /// The stepper the parameters make with `spec`'s policy for a game played by `rules`,
    /// the policy seeded with `seed`.
    pub fn for_game(spec: &PolicySpec, p: &DeciderNodeParams, rules: &Rules, seed: u64) -> Self {
        let policy = match p.sensor_model {
            SensorModel::Oracle => spec.instantiate(rules, seed),
            SensorModel::Camera => spec.instantiate_searching(rules, seed, &p.search),
        };
        let pacer = DecisionPacer::new(policy, p.wait_s);
        DeciderStepper::new(pacer, spec.name(), p.control.clock(), p.lockstep)
    }

    pub fn policy(&self) -> PolicyName {
        self.policy
    }

    pub fn pacer(&self) -> &DecisionPacer {
        &self.pacer
    }

    /// An arena state (`/arena/state`), in `map` (another frame is dropped and reported once).
    pub fn state(&mut self, m: &sm::ArenaState, out: &mut DeciderOutput) {
        if let Err(bad) = self.gate.admit_arena_state(m) {
            out.bad.extend(bad);
            return;
        }
        if let Err(e) = convert::check_arena(m) {
            out.bad.push((topics::ARENA_STATE.name, e.to_string()));
            return;
        }
        if !self.lockstep {
            if self.planner_idle {
                let d = self.pacer.decide_at(convert::seconds(&m.header.stamp), || convert::arena_of_checked(m));
                if d.target.is_some() || d.search.is_some() {
                    self.planner_idle = false;
                }
                self.publish(d, out);
            }
            return;
        }
        let t_ns = m.header.stamp.to_nanos();
        match self.join.classify(t_ns) {
            Arrival::Answered => {
                // The plant re-sent the step last decided on: the decision may have been lost.
                if let Some(d) = self.last_decision.filter(|d| game_model::time::to_nanos(d.t) == t_ns) {
                    out.decisions.push(convert::decision_msg(&d, self.policy.as_str()));
                }
                return;
            }
            Arrival::Stale => return,
            Arrival::New | Arrival::Again => {}
        }
        match idle_at(self.clock, &self.idle_after, t_ns) {
            // Nothing earlier is waiting and the planner's state is known: decide now
            // (without copying the state into the join).
            Some(idle) if self.join.is_idle() => {
                self.join.run_unbuffered(t_ns);
                self.step(t_ns, idle, m, out);
            }
            _ => {
                self.join.offer(t_ns, m.clone());
            }
        }
        self.ready(out);
    }

    /// A planner report (`/planner/status`): whether the planner is idle after its step.
    pub fn status(&mut self, m: &sm::PlannerStatus, out: &mut DeciderOutput) {
        match convert::status_from(m) {
            Ok(s) if self.lockstep => self.idle_after.insert(m.header.stamp.to_nanos(), s.phase == FlightPhase::Idle),
            Ok(s) => self.planner_idle = s.phase == FlightPhase::Idle,
            Err(e) => out.bad.push((topics::PLANNER_STATUS.name, e.to_string())),
        }
        if self.lockstep {
            self.ready(out);
        }
    }

    /// Decides on every buffered step whose inputs are complete, in order.
    fn ready(&mut self, out: &mut DeciderOutput) {
        loop {
            let (clock, idle_after) = (self.clock, &self.idle_after);
            let mut idle = None;
            let Some((t_ns, m)) = self.join.next_ready(|t| {
                idle = idle_at(clock, idle_after, t);
                idle.is_some()
            }) else {
                break;
            };
            self.step(t_ns, idle.expect("ready only with the planner's state known"), &m, out);
        }
    }

    /// Step `t_ns` (run by the join), its inputs complete: a decision only where the
    /// planner is idle.
    fn step(&mut self, t_ns: i64, idle: bool, m: &sm::ArenaState, out: &mut DeciderOutput) {
        if idle {
            let d = self.pacer.decide_at(convert::seconds(&m.header.stamp), || convert::arena_of_checked(m));
            self.publish(d, out);
        }
        self.idle_after.drop_through(self.clock.prev(t_ns));
    }

    fn publish(&mut self, d: Decision, out: &mut DeciderOutput) {
        self.last_decision = Some(d);
        out.decisions.push(convert::decision_msg(&d, self.policy.as_str()));
    }
}

impl Stepper for DeciderStepper {
    fn ports(p: &mut Ports<Self>) {
        p.input(&topics::ARENA_STATE, |s, m| with_own(s, |s| &mut s.out, |s, o| s.state(m, o)))
            .input(&topics::PLANNER_STATUS, |s, m| with_own(s, |s| &mut s.out, |s, o| s.status(m, o)))
            .output(&topics::DECISION, |s| &mut s.out.decisions);
    }
    fn bad(&mut self) -> &mut Vec<BadInput> {
        &mut self.out.bad
    }
}

impl Node for DeciderStepper {
    type Params = DeciderNodeParams;
    const NAME: &'static str = crate::nodes::DECIDER.exec;
    fn from_params(p: &DeciderNodeParams) -> anyhow::Result<Self> {
        let s = DeciderStepper::from_params(p)?;
        log::info!("policy {} ready", s.policy());
        Ok(s)
    }
}

/// Whether the planner is idle at the step stamped `t_ns` (from its report of the step
/// before; idle at the first step), if known yet.
fn idle_at(clock: StepClock, idle_after: &StepBuffer<bool>, t_ns: i64) -> Option<bool> {
    if clock.is_first(t_ns) {
        Some(true)
    } else {
        idle_after.get(clock.prev(t_ns)).copied()
    }
}
