//! `lut_decider`: decides, whenever the planner is idle, which robot to act on and how
//! (the paper's greedy LUT policy, or the rollout policy), from `/arena/state`. Publishes
//! `/decider/decision` (a decision with no target means "wait").
//!
//! Lockstep: at step k it needs the arena state of step k and the planner status of step
//! k-1 (which says whether the planner is idle at step k). While the planner is idle it
//! answers every step, so the planner never waits for a decision that will not come.

use futures::StreamExt;
use node_runtime::params::positive;
use node_runtime::{convert, node_parameters, topics, NodeParameters, RosNode};
use ros_nodes::{bad_input, run_node, step_nanos, StepBuffer};

use game_model::interfaces::{ArenaEstimate, Decision, FlightPhase};
use game_model::{Action, PresetName};
use lut_decider::{PolicyName, RolloutParams};
use shepherd::experiments::{self, PolicySpec};
use shepherd::LoopConfig;

node_parameters! {
    /// Parameters of the lut_decider node.
    pub struct DeciderParams {
        /// Follow /clock for log stamps.
        pub use_sim_time: bool = false,
        /// Rule preset: paper or iarc.
        pub preset: String = "paper".into(),
        /// Decision policy: paper-lut, rollout or idle.
        pub policy: String = "rollout".into(),
        /// Seed of the rollout policy's random streams (the game's seed reproduces `shepherd sim`).
        pub seed: u64 = 1,
        /// LUT file from `shepherd lut build`; empty: build (and cache) one.
        pub lut_file: String = String::new(),
        /// Samples per LUT cell M when the LUT is built here.
        pub samples: u64 = 1200,
        /// Seed of the LUT build.
        pub lut_seed: u64 = 1,
        /// Action-delay predictor file from `shepherd delay fit`; empty: fit (and cache) one.
        pub delay_file: String = String::new(),
        /// After a decision to wait, decide again this much later, s.
        pub wait_s: f64 = 0.5,
        /// Control steps per second (lockstep bookkeeping).
        pub control_rate_hz: f64 = 50.0,
        /// Answer step by step in lockstep with the plant.
        pub lockstep: bool = true,
        /// Rollout policy settings.
        pub rollout: RolloutParams = RolloutParams::default(),
    }
}

impl NodeParameters for DeciderParams {
    fn validate(&self) -> Result<(), String> {
        self.preset.parse::<PresetName>().map_err(|e| format!("preset: {e}"))?;
        self.policy.parse::<PolicyName>().map_err(|e| format!("policy: {e}"))?;
        if self.samples == 0 {
            return Err("samples must be at least 1".into());
        }
        positive(&[("wait_s", self.wait_s), ("control_rate_hz", self.control_rate_hz)])?;
        if self.rollout.samples == 0 {
            return Err("rollout.samples must be at least 1".into());
        }
        Ok(())
    }
}

fn main() {
    run_node("lut_decider", || async {
        let (mut ros, p) = RosNode::init::<DeciderParams>("lut_decider", |p| p.use_sim_time)?;
        let rules = p.preset.parse::<PresetName>().expect("validated").rules();
        let cfg = LoopConfig::new(rules.clone());
        let name = p.policy.parse::<PolicyName>().expect("validated");
        let opt = |s: &str| (!s.is_empty()).then(|| std::path::PathBuf::from(s));
        let spec = match name {
            PolicyName::Idle => PolicySpec::Idle,
            _ => {
                let predictor = experiments::predictor_for(&cfg, opt(&p.delay_file).as_deref())?;
                match name {
                    PolicyName::PaperLut => PolicySpec::PaperLut(experiments::lut_for(&rules, &predictor, p.samples as usize, p.lut_seed, opt(&p.lut_file).as_deref(), &|_| {})?),
                    _ => PolicySpec::Rollout { predictor, params: p.rollout.clone() },
                }
            }
        };
        let mut policy = spec.instantiate(&rules, p.seed);
        log::info!("policy {} ready", name);
        let state_sub = ros.subscription(&topics::ARENA_STATE)?;
        let status_sub = ros.subscription(&topics::PLANNER_STATUS)?;
        let decision_pub = ros.publisher(&topics::DECISION)?;
        // Served for inspection; these nodes apply their parameters at start.
        let _params = ros.serve_parameters(&p, &[])?;
        if let Some(task) = ros.clock_task()? {
            tokio::spawn(task);
        }
        let shutdown = ros.shutdown_signal();
        tokio::pin!(shutdown);
        let mut states = std::pin::pin!(state_sub.async_stream());
        let mut statuses = std::pin::pin!(status_sub.async_stream());
        let dt_ns = step_nanos(p.control_rate_hz);
        let mut arena_buf: StepBuffer<ArenaEstimate> = StepBuffer::default();
        let mut idle_after: StepBuffer<bool> = StepBuffer::default();
        let mut planner_idle = true;
        let mut next_decision = 0.0;
        let mut done: i64 = -1;
        let mut decide = |arena: &ArenaEstimate, next_decision: &mut f64| -> Decision {
            if arena.t < *next_decision {
                return Decision::wait(arena.t);
            }
            let d = policy.decide(arena);
            if d.target.is_none() || d.action == Action::None {
                *next_decision = arena.t + p.wait_s;
            }
            d
        };
        loop {
            tokio::select! {
                _ = &mut shutdown => return Ok(()),
                m = statuses.next() => match m {
                    Some(Ok((m, _))) => match convert::status_from(&m) {
                        Ok(s) => {
                            let idle = s.phase == FlightPhase::Idle;
                            if p.lockstep { idle_after.insert(m.header.stamp.to_nanos(), idle); } else { planner_idle = idle; }
                        }
                        Err(e) => bad_input(topics::PLANNER_STATUS.name, e),
                    },
                    Some(Err(e)) => bad_input(topics::PLANNER_STATUS.name, format!("{e:?}")),
                    None => return Ok(()),
                },
                m = states.next() => match m {
                    Some(Ok((m, _))) => match convert::arena_from(&m) {
                        Ok(a) => {
                            let t_ns = m.header.stamp.to_nanos();
                            if p.lockstep {
                                if t_ns > done { arena_buf.insert(t_ns, a); }
                            } else if planner_idle {
                                let d = decide(&a, &mut next_decision);
                                if d.target.is_some() {
                                    planner_idle = false;
                                }
                                let _ = decision_pub.publish(convert::decision_msg(&d, name.as_str()));
                            }
                        }
                        Err(e) => bad_input(topics::ARENA_STATE.name, e),
                    },
                    Some(Err(e)) => bad_input(topics::ARENA_STATE.name, format!("{e:?}")),
                    None => return Ok(()),
                },
            }
            while p.lockstep {
                let Some(t_ns) = arena_buf.first_after(done) else { break };
                let prev = t_ns - dt_ns;
                let idle = if t_ns / dt_ns == 0 {
                    true
                } else {
                    match idle_after.get(prev) {
                        Some(i) => *i,
                        None => break,
                    }
                };
                let a = arena_buf.take(t_ns).expect("present");
                if idle {
                    let d = decide(&a, &mut next_decision);
                    let _ = decision_pub.publish(convert::decision_msg(&d, name.as_str()));
                }
                done = t_ns;
                arena_buf.drop_through(t_ns);
                idle_after.drop_through(prev);
            }
        }
    });
}
