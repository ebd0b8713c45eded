//! `trajectory_planner`: flies the decider's actions in three phases (cruise, track,
//! approach) from `/arena/state`; publishes `/planner/setpoint` and `/planner/status` every
//! control step.
//!
//! Lockstep: step k is flown once the arena state of step k is in and, when the planner is
//! idle, the decider's answer for step k.

use futures::StreamExt;
use node_runtime::{convert, node_parameters, topics, NodeParameters, RosNode};
use ros_nodes::{bad_input, run_node, StepBuffer};

use game_model::interfaces::{ArenaEstimate, Decision};
use game_model::{Action, PresetName};
use trajectory_planner::{PlannerParams, ThreePhasePlanner};

node_parameters! {
    /// Parameters of the trajectory_planner node.
    pub struct PlannerNodeParams {
        /// Follow /clock for log stamps.
        pub use_sim_time: bool = false,
        /// Rule preset: paper or iarc.
        pub preset: String = "paper".into(),
        /// Fly step by step in lockstep with the plant.
        pub lockstep: bool = true,
        /// Planner gains, speeds, altitudes and phase thresholds.
        pub planner: PlannerParams = PlannerParams::default(),
    }
}

impl NodeParameters for PlannerNodeParams {
    fn validate(&self) -> Result<(), String> {
        self.preset.parse::<PresetName>().map_err(|e| format!("preset: {e}"))?;
        self.planner.validate().map_err(|e| e.to_string())
    }
}

fn main() {
    run_node("trajectory_planner", || async {
        let (mut ros, p) = RosNode::init::<PlannerNodeParams>("trajectory_planner", |p| p.use_sim_time)?;
        let rules = p.preset.parse::<PresetName>().expect("validated").rules();
        let mut planner = ThreePhasePlanner::new(rules, p.planner.clone());
        let state_sub = ros.subscription(&topics::ARENA_STATE)?;
        let decision_sub = ros.subscription(&topics::DECISION)?;
        let sp_pub = ros.publisher(&topics::SETPOINT)?;
        let status_pub = ros.publisher(&topics::PLANNER_STATUS)?;
        // Served for inspection; these nodes apply their parameters at start.
        let _params = ros.serve_parameters(&p, &[])?;
        if let Some(task) = ros.clock_task()? {
            tokio::spawn(task);
        }
        let shutdown = ros.shutdown_signal();
        tokio::pin!(shutdown);
        let mut states = std::pin::pin!(state_sub.async_stream());
        let mut decisions = std::pin::pin!(decision_sub.async_stream());
        let mut arena_buf: StepBuffer<ArenaEstimate> = StepBuffer::default();
        let mut decision_buf: StepBuffer<Decision> = StepBuffer::default();
        let mut latest_decision: Option<Decision> = None;
        let mut done: i64 = -1;
        let mut last_out: Option<(shepherd_msgs::shepherd_msgs::msg::TrajectorySetpoint, shepherd_msgs::shepherd_msgs::msg::PlannerStatus)> = None;
        let fly = |planner: &mut ThreePhasePlanner, a: &ArenaEstimate, d: Option<Decision>| {
            if let Some(d) = d {
                if d.target.is_some() && d.action != Action::None {
                    if let Err(e) = planner.set_decision(&d) {
                        bad_input(topics::DECISION.name, e);
                    }
                }
            }
            let (sp, status) = planner.tick(a.t, &a.drone, a);
            let out = (convert::setpoint_msg(&sp), convert::status_msg(&status));
            let _ = sp_pub.publish(out.0.clone());
            let _ = status_pub.publish(out.1.clone());
            out
        };
        loop {
            tokio::select! {
                _ = &mut shutdown => return Ok(()),
                m = decisions.next() => match m {
                    Some(Ok((m, _))) => match convert::decision_from(&m) {
                        Ok(d) => if p.lockstep { decision_buf.insert(m.header.stamp.to_nanos(), d); } else { latest_decision = Some(d); },
                        Err(e) => bad_input(topics::DECISION.name, e),
                    },
                    Some(Err(e)) => bad_input(topics::DECISION.name, format!("{e:?}")),
                    None => return Ok(()),
                },
                m = states.next() => match m {
                    Some(Ok((m, _))) => match convert::arena_from(&m) {
                        Ok(a) => {
                            let t_ns = m.header.stamp.to_nanos();
                            if p.lockstep {
                                if t_ns > done {
                                    arena_buf.insert(t_ns, a);
                                } else if let (true, Some((sp, st))) = (t_ns == done, &last_out) {
                                    // The plant re-sent this step: the setpoint or the status may
                                    // have been lost; send them again (identical).
                                    let _ = sp_pub.publish(sp.clone());
                                    let _ = status_pub.publish(st.clone());
                                }
                            } else {
                                let d = if planner.is_idle() { latest_decision.take() } else { None };
                                fly(&mut planner, &a, d);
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
                let d = if planner.is_idle() {
                    match decision_buf.take(t_ns) {
                        Some(d) => Some(d),
                        None => break,
                    }
                } else {
                    None
                };
                let a = arena_buf.take(t_ns).expect("present");
                last_out = Some(fly(&mut planner, &a, d));
                done = t_ns;
                arena_buf.drop_through(t_ns);
                decision_buf.drop_through(t_ns);
            }
        }
    });
}
