//! `arena_estimator`: fuses `/arena/detections` and `/drone/odom` (and the planner's reports
//! of accomplished actions) into `/arena/state` at every odometry sample.
//!
//! Lockstep: step k is estimated once its odometry, its detections (on sensor steps) and the
//! planner status of step k-1 are in, so the result does not depend on arrival order.

use futures::StreamExt;
use node_runtime::params::positive;
use node_runtime::{convert, node_parameters, topics, NodeParameters, RosNode};
use ros_nodes::{bad_input, run_node, step_nanos, StepBuffer};

use arena_estimator::{ArenaEstimator, EstimatorParams};
use game_model::interfaces::{ActionOutcome, PlannerStatus};
use game_model::{DroneState, ObstacleDetection, PresetName, RobotDetection};

node_parameters! {
    /// Parameters of the arena_estimator node.
    pub struct EstimatorNodeParams {
        /// Follow /clock for log stamps.
        pub use_sim_time: bool = false,
        /// Rule preset: paper or iarc.
        pub preset: String = "paper".into(),
        /// Wait for every input of a step before estimating it.
        pub lockstep: bool = true,
        /// Control steps per second of the plant's odometry.
        pub control_rate_hz: f64 = 50.0,
        /// Sensor frames per second (lockstep: which steps carry detections).
        pub sensor_rate_hz: f64 = 10.0,
        /// Estimator gains and gates.
        pub estimator: EstimatorParams = EstimatorParams::default(),
    }
}

impl NodeParameters for EstimatorNodeParams {
    fn validate(&self) -> Result<(), String> {
        self.preset.parse::<PresetName>().map_err(|e| format!("preset: {e}"))?;
        self.estimator.validate().map_err(|e| e.to_string())?;
        positive(&[("control_rate_hz", self.control_rate_hz), ("sensor_rate_hz", self.sensor_rate_hz)])
    }
}

type Frame = (Vec<RobotDetection>, Vec<ObstacleDetection>);

fn apply_frame(est: &mut ArenaEstimator, (robots, obstacles): &Frame) {
    for d in robots {
        if let Err(e) = est.on_robot_detection(d) {
            bad_input(topics::DETECTIONS.name, e);
        }
    }
    for d in obstacles {
        if let Err(e) = est.on_obstacle_detection(d) {
            bad_input(topics::DETECTIONS.name, e);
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

fn main() {
    run_node("arena_estimator", || async {
        let (mut ros, p) = RosNode::init::<EstimatorNodeParams>("arena_estimator", |p| p.use_sim_time)?;
        let rules = p.preset.parse::<PresetName>().expect("validated").rules();
        let mut est = ArenaEstimator::new(rules, p.estimator.clone());
        let mut live = ros.serve_parameters(&p, &["estimator"])?;
        let det_sub = ros.subscription(&topics::DETECTIONS)?;
        let odom_sub = ros.subscription(&topics::DRONE_ODOM)?;
        let status_sub = ros.subscription(&topics::PLANNER_STATUS)?;
        let state_pub = ros.publisher(&topics::ARENA_STATE)?;
        if let Some(task) = ros.clock_task()? {
            tokio::spawn(task);
        }
        let shutdown = ros.shutdown_signal();
        tokio::pin!(shutdown);
        let mut dets = std::pin::pin!(det_sub.async_stream());
        let mut odoms = std::pin::pin!(odom_sub.async_stream());
        let mut statuses = std::pin::pin!(status_sub.async_stream());
        let dt_ns = step_nanos(p.control_rate_hz);
        let mut frames: StepBuffer<Frame> = StepBuffer::default();
        let mut drones: StepBuffer<DroneState> = StepBuffer::default();
        let mut status_buf: StepBuffer<PlannerStatus> = StepBuffer::default();
        let mut done: i64 = -1;
        loop {
            tokio::select! {
                _ = &mut shutdown => return Ok(()),
                Ok(()) = live.changed() => {
                    let np = live.borrow_and_update().estimator.clone();
                    if let Err(e) = est.set_params(np) { log::error!("{e}"); }
                }
                m = dets.next() => match m {
                    Some(Ok((m, _))) => {
                        let (_, r, o) = convert::detections_from(&m);
                        if p.lockstep { frames.insert(m.header.stamp.to_nanos(), (r, o)); } else { apply_frame(&mut est, &(r, o)); }
                    }
                    Some(Err(e)) => bad_input(topics::DETECTIONS.name, format!("{e:?}")),
                    None => return Ok(()),
                },
                m = statuses.next() => match m {
                    Some(Ok((m, _))) => match convert::status_from(&m) {
                        Ok(s) => if p.lockstep { status_buf.insert(m.header.stamp.to_nanos(), s); } else { apply_status(&mut est, &s); },
                        Err(e) => bad_input(topics::PLANNER_STATUS.name, e),
                    },
                    Some(Err(e)) => bad_input(topics::PLANNER_STATUS.name, format!("{e:?}")),
                    None => return Ok(()),
                },
                m = odoms.next() => match m {
                    Some(Ok((m, _))) => match convert::drone_from_odometry(&m) {
                        Ok(d) => {
                            let t_ns = m.header.stamp.to_nanos();
                            if p.lockstep {
                                if t_ns > done { drones.insert(t_ns, d); }
                            } else {
                                if let Err(e) = est.on_drone_state(&d) { bad_input(topics::DRONE_ODOM.name, e); continue; }
                                let _ = state_pub.publish(convert::arena_msg(&est.estimate(d.t)));
                            }
                        }
                        Err(e) => bad_input(topics::DRONE_ODOM.name, e),
                    },
                    Some(Err(e)) => bad_input(topics::DRONE_ODOM.name, format!("{e:?}")),
                    None => return Ok(()),
                },
            }
            // Lockstep: estimate every step whose inputs are complete, in order.
            while p.lockstep {
                let Some(t_ns) = drones.first_after(done) else { break };
                let step = (t_ns / dt_ns) as u64;
                let needs_frame = game_model::time::is_sensor_step(step, p.control_rate_hz, p.sensor_rate_hz);
                let prev = t_ns - dt_ns;
                let status_ready = step == 0 || status_buf.get(prev).is_some();
                if (needs_frame && frames.get(t_ns).is_none()) || !status_ready {
                    break;
                }
                if let Some(s) = status_buf.take(prev) {
                    apply_status(&mut est, &s);
                }
                if let Some(f) = frames.take(t_ns) {
                    apply_frame(&mut est, &f);
                }
                let d = drones.take(t_ns).expect("present");
                if let Err(e) = est.on_drone_state(&d) {
                    bad_input(topics::DRONE_ODOM.name, e);
                }
                let _ = state_pub.publish(convert::arena_msg(&est.estimate(d.t)));
                done = t_ns;
                drones.drop_through(t_ns);
                frames.drop_through(t_ns);
                status_buf.drop_through(prev);
            }
        }
    });
}
