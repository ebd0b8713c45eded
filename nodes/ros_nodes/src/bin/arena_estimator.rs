//! `arena_estimator`: fuses `/arena/detections` and `/drone/odom` (and the planner's reports
//! of accomplished actions) into `/arena/state` at every odometry sample.
//!
//! Lockstep: step k is estimated once its odometry, its detections (on sensor steps) and the
//! planner status of step k-1 are in, so the result does not depend on arrival order.

use futures::StreamExt;
use node_runtime::{convert, topics, RosNode};
use ros_nodes::{bad_input, run_node};
use shepherd::node_params::EstimatorNodeParams;

use game_model::PresetName;

/// Publishes `/arena/markers` at most every `period_ns` of game time.
struct Markers {
    rules: game_model::Rules,
    period_ns: i64,
    next_ns: i64,
    status: Option<shepherd_msgs::shepherd_msgs::msg::PlannerStatus>,
}

impl Markers {
    fn after_state(&mut self, publisher: &node_runtime::Publisher<shepherd_msgs::visualization_msgs::msg::MarkerArray>, state: &shepherd_msgs::shepherd_msgs::msg::ArenaState) {
        let t = state.header.stamp.to_nanos();
        if self.period_ns <= 0 || t < self.next_ns {
            return;
        }
        self.next_ns = t + self.period_ns;
        let _ = publisher.publish(node_runtime::markers::arena_markers(&self.rules, state, self.status.as_ref()));
    }
}

fn main() {
    run_node("arena_estimator", || async {
        let (mut ros, p) = RosNode::init::<EstimatorNodeParams>("arena_estimator", |p| p.use_sim_time)?;
        let rules = p.preset.parse::<PresetName>().expect("validated").rules();
        let mut live = ros.serve_parameters(&p, &["estimator"])?;
        let det_sub = ros.subscription(&topics::DETECTIONS)?;
        let odom_sub = ros.subscription(&topics::DRONE_ODOM)?;
        let status_sub = ros.subscription(&topics::PLANNER_STATUS)?;
        let state_pub = ros.publisher(&topics::ARENA_STATE)?;
        let marker_pub = ros.publisher(&topics::MARKERS)?;
        let mut markers = Markers { rules, period_ns: game_model::time::to_nanos(p.markers_period_s), next_ns: 0, status: None };
        if let Some(task) = ros.clock_task()? {
            tokio::spawn(task);
        }
        let shutdown = ros.shutdown_signal();
        tokio::pin!(shutdown);
        let mut dets = std::pin::pin!(det_sub.async_stream());
        let mut odoms = std::pin::pin!(odom_sub.async_stream());
        let mut statuses = std::pin::pin!(status_sub.async_stream());
        let mut stepper = shepherd::node_params::estimator_stepper(&p)?;
        let mut last_state: Option<shepherd_msgs::shepherd_msgs::msg::ArenaState> = None;
        loop {
            let mut free_running_state = None;
            tokio::select! {
                _ = &mut shutdown => return Ok(()),
                Ok(()) = live.changed() => {
                    let np = live.borrow_and_update().estimator.clone();
                    if let Err(e) = stepper.est.set_params(np) { log::error!("{e}"); }
                }
                m = dets.next() => match m {
                    Some(Ok((m, _))) => if p.lockstep { stepper.detections(&m) } else { stepper.apply_frame(&m) },
                    Some(Err(e)) => bad_input(topics::DETECTIONS.name, format!("{e:?}")),
                    None => return Ok(()),
                },
                m = statuses.next() => match m {
                    Some(Ok((m, _))) => {
                        markers.status = Some(m.clone());
                        if p.lockstep { stepper.status(&m) } else { stepper.apply_status(&m) }
                    }
                    Some(Err(e)) => bad_input(topics::PLANNER_STATUS.name, format!("{e:?}")),
                    None => return Ok(()),
                },
                m = odoms.next() => match m {
                    Some(Ok((m, _))) => if p.lockstep {
                        stepper.odometry(&m);
                    } else {
                        match convert::drone_from_odometry(&m) {
                            Ok(d) => match stepper.est.on_drone_state(&d) {
                                Ok(()) => free_running_state = Some(stepper.est.estimate(d.t)),
                                Err(e) => bad_input(topics::DRONE_ODOM.name, e),
                            },
                            Err(e) => bad_input(topics::DRONE_ODOM.name, e),
                        }
                    },
                    Some(Err(e)) => bad_input(topics::DRONE_ODOM.name, format!("{e:?}")),
                    None => return Ok(()),
                },
            }
            let estimates = if p.lockstep { stepper.ready() } else { free_running_state.into_iter().collect() };
            for (topic, e) in stepper.bad.drain(..) {
                bad_input(topic, e);
            }
            let resend = stepper.take_resend() && estimates.is_empty();
            for e in estimates {
                let state = convert::arena_msg(&e);
                let _ = state_pub.publish(state.clone());
                markers.after_state(&marker_pub, &state);
                last_state = Some(state);
            }
            // The plant re-sent a step: what it waits for was lost downstream; send the
            // latest state again so the chain can answer (identical, so harmless if not).
            if let (true, Some(s)) = (resend, &last_state) {
                let _ = state_pub.publish(s.clone());
            }
        }
    });
}
