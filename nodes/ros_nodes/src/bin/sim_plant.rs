//! `sim_plant`: the simulated game world, drone and sensor. Publishes `/clock`, detections,
//! drone odometry, ground truth and the score; follows `/planner/setpoint`.
//!
//! Lockstep (default): step k is published, then the plant waits for the planner's setpoint
//! stamped t_k before advancing (re-sending step k while it waits, warning and holding the
//! last setpoint after `setpoint_timeout_s`). Free-running: steps at `real_time_factor` x
//! real time with the latest setpoint.

use std::time::{Duration, Instant};

use futures::StreamExt;
use game_model::{PresetName, TrajectorySetpoint};
use node_runtime::params::positive;
use node_runtime::{convert, node_parameters, topics, NodeParameters, RosNode};
use ros_nodes::{bad_input, run_node, StepBuffer};
use shepherd_msgs::shepherd_msgs::msg as sm;
use sim_plant::{SensorParams, World};

node_parameters! {
    /// Parameters of the sim_plant node.
    pub struct PlantParams {
        /// Follow /clock for log stamps (the plant is the clock; normally false).
        pub use_sim_time: bool = false,
        /// Rule preset: paper or iarc.
        pub preset: String = "paper".into(),
        /// Seed of the game (robots' noise, sensor noise).
        pub seed: u64 = 1,
        /// Advance only when the planner's setpoint for the step has arrived.
        pub lockstep: bool = true,
        /// Free-running speed, x real time.
        pub real_time_factor: f64 = 1.0,
        /// Control steps per second (must match the planner's).
        pub control_rate_hz: f64 = 50.0,
        /// Detection sensor model.
        pub sensor: SensorParams = SensorParams::default(),
        /// Lockstep: re-send a step not answered within this, s (wall clock).
        pub resend_s: f64 = 0.5,
        /// Lockstep: after this long without the step's setpoint, warn and hold the last one, s.
        pub setpoint_timeout_s: f64 = 10.0,
    }
}

impl NodeParameters for PlantParams {
    fn validate(&self) -> Result<(), String> {
        self.preset.parse::<PresetName>().map_err(|e| format!("preset: {e}"))?;
        positive(&[("real_time_factor", self.real_time_factor), ("control_rate_hz", self.control_rate_hz), ("sensor.rate_hz", self.sensor.rate_hz), ("resend_s", self.resend_s), ("setpoint_timeout_s", self.setpoint_timeout_s)])
    }
}

fn main() {
    run_node("sim_plant", || async {
        let (mut ros, p) = RosNode::init::<PlantParams>("sim_plant", |p| p.use_sim_time)?;
        let rules = p.preset.parse::<PresetName>().expect("validated").rules();
        let mut world = World::new(rules.clone(), p.seed);
        let mut sensor = sim_plant::Sensor::new(p.sensor.clone(), p.seed);
        let clock_pub = ros.publisher(&topics::CLOCK)?;
        let det_pub = ros.publisher(&topics::DETECTIONS)?;
        let odom_pub = ros.publisher(&topics::DRONE_ODOM)?;
        let truth_pub = ros.publisher(&topics::GROUND_TRUTH)?;
        let score_pub = ros.publisher(&topics::SCORE)?;
        let sp_sub = ros.subscription(&topics::SETPOINT)?;
        // Served for inspection; these nodes apply their parameters at start.
        let _params = ros.serve_parameters(&p, &[])?;
        if let Some(task) = ros.clock_task()? {
            tokio::spawn(task);
        }
        let shutdown = ros.shutdown_signal();
        tokio::pin!(shutdown);
        let mut setpoints = std::pin::pin!(sp_sub.async_stream());
        let dt = 1.0 / p.control_rate_hz;
        let mut last_sp = TrajectorySetpoint::hold(0.0, world.drone.pos);
        let mut pending: StepBuffer<TrajectorySetpoint> = StepBuffer::default();
        log::info!("{} rules, seed {}, {}", rules.preset, p.seed, if p.lockstep { "lockstep".to_string() } else { format!("free-running at {}x", p.real_time_factor) });
        let mut step: u64 = 0;
        let started = Instant::now();
        // Wall time each sensor frame went out, to measure detection-to-setpoint latency.
        let mut frame_sent: StepBuffer<Instant> = StepBuffer::default();
        let mut latencies_ms: Vec<f64> = Vec::new();
        let mut note_setpoint = |stamp: i64, frame_sent: &mut StepBuffer<Instant>| {
            if let Some(sent) = frame_sent.take(stamp) {
                latencies_ms.push(sent.elapsed().as_secs_f64() * 1e3);
            }
        };
        loop {
            // Outputs of step k (the sensor frame is drawn once per sensor step).
            let frame = game_model::time::is_sensor_step(step, p.control_rate_hz, p.sensor.rate_hz).then(|| sensor.observe(&world));
            let t = world.t;
            let publish = |frame: &Option<sim_plant::SensorFrame>, world: &World| {
                let _ = clock_pub.publish(shepherd_msgs::rosgraph_msgs::msg::Clock { clock: convert::time_of(t) });
                let _ = truth_pub.publish(convert::arena_msg(&world.truth()));
                let _ = score_pub.publish(score_msg(world));
                if let Some(f) = frame {
                    let _ = det_pub.publish(convert::detections_msg(t, &f.robots, &f.obstacles));
                }
                let _ = odom_pub.publish(convert::odometry_msg(&world.drone.state(t)));
            };
            publish(&frame, &world);
            if frame.is_some() {
                frame_sent.insert(world.t_ns, Instant::now());
            }
            if world.finished() {
                log::info!("game over at t = {:.2} s: {:?}", world.t, world.score());
                if !latencies_ms.is_empty() {
                    latencies_ms.sort_by(f64::total_cmp);
                    let q = |f: f64| latencies_ms[((latencies_ms.len() - 1) as f64 * f).round() as usize];
                    log::info!("detection-to-setpoint latency over {} frames: p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms", latencies_ms.len(), q(0.5), q(0.99), q(1.0));
                }
                // Keep announcing the final score until told to stop.
                loop {
                    tokio::select! {
                        _ = &mut shutdown => return Ok(()),
                        _ = tokio::time::sleep(Duration::from_millis(500)) => { let _ = score_pub.publish(score_msg(&world)); let _ = truth_pub.publish(convert::arena_msg(&world.truth())); }
                    }
                }
            }
            let t_ns = world.t_ns;
            if p.lockstep {
                let waited = Instant::now();
                let mut resend_at = Instant::now() + Duration::from_secs_f64(p.resend_s);
                loop {
                    if let Some(sp) = pending.take(t_ns) {
                        last_sp = sp;
                        break;
                    }
                    if waited.elapsed().as_secs_f64() > p.setpoint_timeout_s {
                        log::warn!("no setpoint for t = {:.3} s after {:.1} s; holding the last one", t, p.setpoint_timeout_s);
                        break;
                    }
                    tokio::select! {
                        _ = &mut shutdown => return Ok(()),
                        m = setpoints.next() => match m {
                            Some(Ok((m, _))) => match convert::setpoint_from(&m) {
                                Ok(sp) => { note_setpoint(m.header.stamp.to_nanos(), &mut frame_sent); pending.insert(m.header.stamp.to_nanos(), sp) },
                                Err(e) => bad_input(topics::SETPOINT.name, e),
                            },
                            Some(Err(e)) => bad_input(topics::SETPOINT.name, format!("{e:?}")),
                            None => return Ok(()),
                        },
                        _ = tokio::time::sleep_until(resend_at.into()) => {
                            publish(&frame, &world);
                            resend_at = Instant::now() + Duration::from_secs_f64(p.resend_s);
                        }
                    }
                }
                pending.drop_through(t_ns);
            } else {
                let due = started + Duration::from_secs_f64((step + 1) as f64 * dt / p.real_time_factor);
                loop {
                    tokio::select! {
                        _ = &mut shutdown => return Ok(()),
                        m = setpoints.next() => match m {
                            Some(Ok((m, _))) => match convert::setpoint_from(&m) {
                                Ok(sp) => { note_setpoint(m.header.stamp.to_nanos(), &mut frame_sent); last_sp = sp },
                                Err(e) => bad_input(topics::SETPOINT.name, e),
                            },
                            Some(Err(e)) => bad_input(topics::SETPOINT.name, format!("{e:?}")),
                            None => return Ok(()),
                        },
                        _ = tokio::time::sleep_until(due.into()) => break,
                    }
                }
            }
            world.step(&last_sp, dt);
            step += 1;
            // Frames never answered (free-running drops) are not latency samples.
            frame_sent.drop_through(world.t_ns - 1_000_000_000);
        }
    });
}

fn score_msg(world: &World) -> sm::GameScore {
    let s = world.score();
    sm::GameScore {
        header: convert::header(world.t),
        herded: s.herded as u8,
        lost: s.lost as u8,
        stalled: s.stalled as u8,
        collisions: s.collisions,
        driven_distance: s.driven_distance,
        finished: world.finished(),
    }
}
