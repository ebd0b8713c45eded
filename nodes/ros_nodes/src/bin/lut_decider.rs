//! `lut_decider`: decides, whenever the planner is idle, which robot to act on and how
//! (the paper's greedy LUT policy, or the rollout policy), from `/arena/state`. Publishes
//! `/decider/decision` (a decision with no target means "wait").
//!
//! Lockstep: at step k it needs the arena state of step k and the planner status of step
//! k-1 (which says whether the planner is idle at step k). While the planner is idle it
//! answers every step, so the planner never waits for a decision that will not come.

use futures::StreamExt;
use node_runtime::{convert, topics, RosNode};
use ros_nodes::{bad_input, run_node};
use shepherd::node_params::DeciderParams;

use game_model::interfaces::FlightPhase;

fn main() {
    run_node("lut_decider", || async {
        let (mut ros, p) = RosNode::init::<DeciderParams>("lut_decider", |p| p.use_sim_time)?;
        let (name, mut stepper) = shepherd::node_params::decider_stepper(&p)?;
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
        let mut planner_idle = true;
        let mut last_decision: Option<shepherd_msgs::shepherd_msgs::msg::Decision> = None;
        loop {
            let mut decisions = Vec::new();
            tokio::select! {
                _ = &mut shutdown => return Ok(()),
                m = statuses.next() => match m {
                    Some(Ok((m, _))) => if p.lockstep {
                        stepper.status(&m);
                    } else {
                        match convert::status_from(&m) {
                            Ok(s) => planner_idle = s.phase == FlightPhase::Idle,
                            Err(e) => bad_input(topics::PLANNER_STATUS.name, e),
                        }
                    },
                    Some(Err(e)) => bad_input(topics::PLANNER_STATUS.name, format!("{e:?}")),
                    None => return Ok(()),
                },
                m = states.next() => match m {
                    Some(Ok((m, _))) => if p.lockstep {
                        stepper.state(&m);
                    } else {
                        match convert::arena_from(&m) {
                            Ok(a) if planner_idle => {
                                let d = stepper.pacer.decide(&a);
                                if d.target.is_some() {
                                    planner_idle = false;
                                }
                                decisions.push(d);
                            }
                            Ok(_) => {}
                            Err(e) => bad_input(topics::ARENA_STATE.name, e),
                        }
                    },
                    Some(Err(e)) => bad_input(topics::ARENA_STATE.name, format!("{e:?}")),
                    None => return Ok(()),
                },
            }
            if p.lockstep {
                decisions = stepper.ready();
            }
            for (topic, e) in stepper.bad.drain(..) {
                bad_input(topic, e);
            }
            for d in decisions {
                let msg = convert::decision_msg(&d, name.as_str());
                let _ = decision_pub.publish(msg.clone());
                last_decision = Some(msg);
            }
            // The step last decided on came again: the decision may have been lost.
            if stepper.take_resend() {
                if let Some(m) = last_decision.as_ref().filter(|m| m.header.stamp.to_nanos() == stepper.done()) {
                    let _ = decision_pub.publish(m.clone());
                }
            }
        }
    });
}
