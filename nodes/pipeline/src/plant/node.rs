//! The `sim_plant` node's loop: the plant stepper on `/planner/setpoint`, publishing `/clock`,
//! `/drone/odom`, `/sim/ground_truth` and `/sim/score` (`sim_sensor` turns the ground
//! truth into `/arena/detections`). What needs a
//! wall clock lives here: in lockstep, re-sending a step not answered within `resend_s`
//! (and holding the last setpoint after `setpoint_timeout_s`); free-running, pacing the
//! steps at `real_time_factor`; the detection-to-setpoint latency; and, after game over,
//! announcing the final score for `linger_s` before exiting.
//! The plant owns the game's step clock, so it has this loop of its own rather than
//! `host::run` (which answers inputs): the executable is `pipeline::plant::node::run()`.

use std::time::{Duration, Instant};

use node_runtime::{run_node, Inbox, Next, Qos, RosNode, Started};
use crate::plant::{PlantInterface, PlantNodeParams, PlantStepper};
use crate::px4::Px4Version;
use crate::{log_bad_input, topics, StepBuffer};
use shepherd_msgs::px4_msgs::msg as px4;
use shepherd_msgs::shepherd_msgs::msg::TrajectorySetpoint;

enum Input {
    Setpoint(TrajectorySetpoint),
    Px4Setpoint(px4::TrajectorySetpoint),
    Px4Offboard(px4::OffboardControlMode),
    Px4Command(px4::VehicleCommand),
    Mavlink(crate::mavlink::MavHeader, crate::mavlink::MavMessage),
}

/// Runs the plant as the `sim_plant` node until the game is over (and `linger_s` has
/// passed) or it is told to stop.
pub fn run() {
    run_node(crate::nodes::SIM_PLANT.exec, &[], |Started { mut ros, params: p, .. }: Started<PlantNodeParams>| async move {
        let mut plant = PlantStepper::from_params(&p)?;
        let clock_pub = ros.publisher(&topics::CLOCK)?;
        let truth_pub = ros.publisher(&topics::GROUND_TRUTH)?;
        let score_pub = ros.publisher(&topics::SCORE)?;
        let mut inbox: Inbox<Input> = Inbox::new(&ros);
        // The vehicle's side: our own (direct), or a flight stack's wire.
        let odom_pub = match p.interface {
            PlantInterface::Direct => {
                inbox.subscribe(&mut ros, &topics::SETPOINT, Input::Setpoint)?;
                Some(ros.publisher(&topics::DRONE_ODOM)?)
            }
            _ => None,
        };
        let px4_pubs = match p.interface {
            PlantInterface::Px4 => {
                // PX4 reads /fmu/in best effort; lockstep (a simulation feature) must not
                // lose a step's setpoint, so it reads them reliably.
                let sub = |q: Qos| if p.lockstep { Qos::Reliable(topics::DATA_DEPTH) } else { q };
                inbox.subscribe(&mut ros, &topics::FMU_TRAJECTORY_SETPOINT.subscribed(sub(topics::FMU_TRAJECTORY_SETPOINT.sub_qos)), Input::Px4Setpoint)?;
                inbox.subscribe(&mut ros, &topics::FMU_OFFBOARD_MODE.subscribed(sub(topics::FMU_OFFBOARD_MODE.sub_qos)), Input::Px4Offboard)?;
                inbox.subscribe(&mut ros, &topics::FMU_VEHICLE_COMMAND, Input::Px4Command)?;
                Some(Px4Outputs::open(&mut ros, p.px4_version)?)
            }
            _ => None,
        };
        // The autopilot's side of MAVLink: ArduPilot's heartbeat goes out at 1 Hz of game time.
        let mut mav = match p.interface {
            PlantInterface::Mavlink => {
                let (link, rx) = crate::mavlink::Link::open(&p.mavlink_url, p.mavlink_system_id, 1, crate::mavlink::Want::AnySender).map_err(|e| anyhow::anyhow!("cannot open the MAVLink link {}: {e}", p.mavlink_url))?;
                inbox.add(futures::stream::unfold(rx, |mut rx| async move { rx.recv().await.map(|(h, m)| (Input::Mavlink(h, m), rx)) }));
                Some(link)
            }
            _ => None,
        };
        let beat_every = (p.control.control_rate_hz.round() as u64).max(1);
        // PX4 sends timesync_status at most at 10 Hz (dds_topics.yaml rate_limit).
        let timesync_every = ((p.control.control_rate_hz / 10.0).round() as u64).max(1);
        let publish = |plant: &mut PlantStepper, mav: &mut Option<crate::mavlink::Link>, step: u64| {
            let _ = clock_pub.publish(plant.clock());
            let _ = truth_pub.publish(plant.truth());
            let _ = score_pub.publish(plant.score());
            if let Some(odom_pub) = &odom_pub {
                let _ = odom_pub.publish(plant.odometry());
            }
            if let (Some(out), Some((o, st, b, l))) = (&px4_pubs, plant.px4_outputs()) {
                for a in plant.px4_acks() {
                    (out.ack)(a);
                }
                (out.status)(st);
                (out.battery)(b);
                let _ = out.land.publish(l);
                let _ = out.odom.publish(o);
                if let Some(ts) = plant.px4_timesync().filter(|_| step.is_multiple_of(timesync_every)) {
                    let _ = out.timesync.publish(ts);
                }
            }
            if let Some(link) = mav.as_mut() {
                for m in plant.mavlink_acks().into_iter().chain(plant.mavlink_outputs(step.is_multiple_of(beat_every))) {
                    link.send(&m);
                }
            }
        };
        let rules = &plant.world().rules;
        log::info!("{} rules, seed {}, {}, {} vehicle", rules.preset, p.seed, if p.lockstep { "lockstep".to_string() } else { format!("free-running at {}x", p.real_time_factor) }, plant.world().vehicle());
        let dt = 1.0 / p.control.control_rate_hz;
        let started = Instant::now();
        let mut step: u64 = 0;
        // Wall time each sensor frame went out, to measure detection-to-setpoint latency.
        let mut frame_sent: StepBuffer<Instant> = StepBuffer::default();
        let sensor_period = p.sensing.period_steps(&p.control);
        let mut latencies_ms: Vec<f64> = Vec::new();
        let mut take = |plant: &mut PlantStepper, input: Input, frame_sent: &mut StepBuffer<Instant>, mav: &mut Option<crate::mavlink::Link>| {
            let stamp = match &input {
                Input::Setpoint(m) => m.header.stamp.to_nanos(),
                Input::Px4Setpoint(m) => crate::px4::micros_to_nanos(m.timestamp),
                Input::Mavlink(_, crate::mavlink::MavMessage::SET_POSITION_TARGET_LOCAL_NED(m)) => plant.mavlink_stamp_ns(m.time_boot_ms),
                _ => i64::MIN,
            };
            if let Some(sent) = frame_sent.take(stamp) {
                latencies_ms.push(sent.elapsed().as_secs_f64() * 1e3);
            }
            // ArduPilot takes what is addressed to it or to all (MAVLink_routing.cpp).
            if matches!(&input, Input::Mavlink(_, m) if !crate::mavlink::addressed_to(m, p.mavlink_system_id)) {
                return;
            }
            let bad = match input {
                Input::Setpoint(m) => plant.setpoint(&m).err().flatten(),
                Input::Px4Setpoint(m) => plant.px4_setpoint(&m).err(),
                Input::Px4Offboard(m) => {
                    plant.px4_offboard(&m);
                    None
                }
                Input::Px4Command(m) => {
                    plant.px4_command(&m);
                    None
                }
                Input::Mavlink(h, crate::mavlink::MavMessage::SET_POSITION_TARGET_LOCAL_NED(m)) => {
                    let _ = h;
                    plant.mavlink_target(&m).err()
                }
                #[allow(deprecated)]
                Input::Mavlink(_, crate::mavlink::MavMessage::REQUEST_DATA_STREAM(m)) => {
                    plant.mavlink_request_stream(&m);
                    None
                }
                Input::Mavlink(h, crate::mavlink::MavMessage::COMMAND_LONG(m)) => {
                    plant.mavlink_command(&m, h.system_id as u8, h.component_id);
                    None
                }
                // Answered at once, at the clock of the step it came in.
                Input::Mavlink(_, crate::mavlink::MavMessage::TIMESYNC(m)) => {
                    if let (Some(answer), Some(link)) = (plant.mavlink_timesync(&m), mav.as_mut()) {
                        link.send(&answer);
                    }
                    None
                }
                Input::Mavlink(..) => None,
            };
            if let Some(bad) = bad {
                log_bad_input(&bad);
            }
        };
        loop {
            publish(&mut plant, &mut mav, step);
            if step.is_multiple_of(sensor_period) {
                frame_sent.insert(plant.t_ns(), Instant::now());
            }
            if plant.finished() {
                break;
            }
            if p.lockstep {
                let waited = Instant::now();
                let mut resend_at = Instant::now() + Duration::from_secs_f64(p.resend_s);
                while !plant.has_setpoint() {
                    if waited.elapsed().as_secs_f64() > p.setpoint_timeout_s {
                        log::warn!("no setpoint for t = {:.3} s after {:.1} s; holding the last one", plant.world().t, p.setpoint_timeout_s);
                        break;
                    }
                    match inbox.next_until(Some(resend_at.into())).await {
                        Next::Input(m) => take(&mut plant, m, &mut frame_sent, &mut mav),
                        Next::Timeout => {
                            publish(&mut plant, &mut mav, step);
                            resend_at = Instant::now() + Duration::from_secs_f64(p.resend_s);
                        }
                        Next::Shutdown => return Ok(()),
                    }
                }
            } else {
                let due = started + Duration::from_secs_f64((step + 1) as f64 * dt / p.real_time_factor);
                loop {
                    match inbox.next_until(Some(due.into())).await {
                        Next::Input(m) => take(&mut plant, m, &mut frame_sent, &mut mav),
                        Next::Timeout => break,
                        Next::Shutdown => return Ok(()),
                    }
                }
            }
            plant.advance();
            step += 1;
            // Frames never answered (free-running drops) are not latency samples.
            frame_sent.drop_through(plant.t_ns() - 1_000_000_000);
        }
        log::info!("game over at t = {:.2} s: {:?}", plant.world().t, plant.world().score());
        match plant.vehicle_armed() {
            Some(false) => log::info!("the flight stack's vehicle is disarmed, at z = {:.2} m", plant.world().drone.pos.z),
            Some(true) => log::warn!("the flight stack's vehicle is still armed, at z = {:.2} m (after_game_s ran out)", plant.world().drone.pos.z),
            None => {}
        }
        if !latencies_ms.is_empty() {
            latencies_ms.sort_by(f64::total_cmp);
            let q = |f: f64| latencies_ms[((latencies_ms.len() - 1) as f64 * f).round() as usize];
            log::info!("detection-to-setpoint latency over {} frames: p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms", latencies_ms.len(), q(0.5), q(0.99), q(1.0));
        }
        // Keep announcing the final score for linger_s, then end: the game is over in every
        // mode (under `ros2 launch` nothing else would stop the plant).
        let end = Instant::now() + Duration::from_secs_f64(p.linger_s);
        while Instant::now() < end {
            match inbox.next_until(Some((Instant::now() + Duration::from_millis(500)).min(end).into())).await {
                Next::Shutdown => return Ok::<(), anyhow::Error>(()),
                Next::Input(_) => {}
                Next::Timeout => {
                    let _ = score_pub.publish(plant.score());
                    let _ = truth_pub.publish(plant.truth());
                }
            }
        }
        log::info!("game over: exiting after {:.1} s", p.linger_s);
        node_runtime::begin_shutdown();
        Ok(())
    });
}

/// The emulated PX4's publishers, under its release's names and in its layouts
/// (`Px4Version`): the plant makes 1.16's messages, each sent as its release has it.
struct Px4Outputs {
    odom: node_runtime::Publisher<px4::VehicleOdometry>,
    land: node_runtime::Publisher<px4::VehicleLandDetected>,
    timesync: node_runtime::Publisher<px4::TimesyncStatus>,
    status: Box<dyn Fn(px4::VehicleStatus)>,
    battery: Box<dyn Fn(px4::BatteryStatus)>,
    ack: Box<dyn Fn(px4::VehicleCommandAck)>,
}

impl Px4Outputs {
    fn open(ros: &mut RosNode, version: Px4Version) -> anyhow::Result<Px4Outputs> {
        use px4_bridge::wire as w;
        fn as_is<M: 'static + shepherd_msgs::RosMessage>(p: node_runtime::Publisher<M>) -> Box<dyn Fn(M)> {
            Box::new(move |m| {
                let _ = p.publish(m);
            })
        }
        fn converted<A: 'static, M: 'static + shepherd_msgs::RosMessage>(p: node_runtime::Publisher<M>, f: fn(&A) -> M) -> Box<dyn Fn(A)> {
            Box::new(move |m| {
                let _ = p.publish(f(&m));
            })
        }
        let status = match version {
            Px4Version::V1_15 => as_is(ros.publisher(&topics::FMU_VEHICLE_STATUS_V0)?),
            Px4Version::V1_16 | Px4Version::V1_17 => as_is(ros.publisher(&topics::FMU_VEHICLE_STATUS)?),
            Px4Version::V1_18 => converted(ros.publisher(&topics::FMU_VEHICLE_STATUS_V4)?, w::status_to_v4),
        };
        let battery = match version {
            Px4Version::V1_15 | Px4Version::V1_16 => as_is(ros.publisher(&topics::FMU_BATTERY_STATUS)?),
            Px4Version::V1_17 | Px4Version::V1_18 => converted(ros.publisher(&topics::FMU_BATTERY_STATUS_V1)?, w::battery_to_v1),
        };
        let ack = match version {
            Px4Version::V1_18 => converted(ros.publisher(&topics::FMU_COMMAND_ACK_V1)?, w::ack_to_v1),
            _ => as_is(ros.publisher(&topics::FMU_COMMAND_ACK)?),
        };
        Ok(Px4Outputs { odom: ros.publisher(&topics::FMU_VEHICLE_ODOMETRY)?, land: ros.publisher(&topics::FMU_LAND_DETECTED)?, timesync: ros.publisher(&topics::FMU_TIMESYNC_STATUS)?, status, battery, ack })
    }
}
