//! `px4_bridge`: the node set's side of PX4 over uXRCE-DDS (see `pipeline::px4_bridge`).
//! What needs a clock lives here: the free-running supervisor ticks and offboard stream at
//! `offboard_rate_hz`, and a land request at Ctrl-C while flying.

use std::time::Duration;

use node_runtime::{run_node, Inbox, Next, Started};
use px4_bridge::{Px4Bridge, Px4BridgeNodeParams, Px4Out};
use px4_bridge::wire::Px4Version;
use flight_bridge::{subscribe_link, BridgeLoop, LinkInput, Tick};
use node_kit::{log_bad_input, topics};
use shepherd_msgs::px4_msgs::msg as px4;

enum Input {
    Link(LinkInput),
    Odometry(px4::VehicleOdometry),
    Status(px4::VehicleStatus),
    Ack(px4::VehicleCommandAck),
    Battery(px4::BatteryStatus),
}

fn main() {
    run_node(node_kit::nodes::PX4_BRIDGE.exec, &["land"], |Started { mut ros, params: p, param_changes }: Started<Px4BridgeNodeParams>| async move {
        let mut bridge = Px4Bridge::from_params(&p)?;
        let sp_pub = ros.publisher(&topics::FMU_TRAJECTORY_SETPOINT)?;
        let ocm_pub = ros.publisher(&topics::FMU_OFFBOARD_MODE)?;
        let cmd_pub = ros.publisher(&topics::FMU_VEHICLE_COMMAND)?;
        let odom_pub = ros.publisher(&topics::DRONE_ODOM)?;
        let status_pub = ros.publisher(&topics::SUPERVISOR_STATUS)?;
        let tf_static = ros.publisher(&topics::TF_STATIC)?;
        let _ = tf_static.publish(flight_bridge::ned_static_transform(&p.arena_pose, &p.ned_frame));
        let mut inbox: Inbox<Input> = Inbox::new(&ros);
        subscribe_link(&mut inbox, &mut ros, param_changes, Input::Link)?;
        inbox.subscribe(&mut ros, &topics::FMU_VEHICLE_ODOMETRY, Input::Odometry)?;
        match p.px4_version {
            Px4Version::V1_16 => inbox.subscribe(&mut ros, &topics::FMU_VEHICLE_STATUS, Input::Status)?,
            Px4Version::V1_15 => inbox.subscribe(&mut ros, &topics::FMU_VEHICLE_STATUS_V0, Input::Status)?,
        }
        inbox.subscribe(&mut ros, &topics::FMU_COMMAND_ACK, Input::Ack)?;
        if p.px4_version == Px4Version::V1_16 {
            inbox.subscribe(&mut ros, &topics::FMU_BATTERY_STATUS, Input::Battery)?;
        }
        let clock = ros.clock.clone();
        let now = move || clock.now_nanos() as f64 * 1e-9;
        log::info!("PX4 {:?} bridge, {}; arena origin at NED {:?}, x axis heading {:.1} deg", p.px4_version, if p.lockstep { "lockstep" } else { "free-running" }, p.arena_pose.origin_ned, p.arena_pose.x_heading.to_degrees());
        let send = |tick: Tick<Px4Out>| {
            if let Some(s) = tick.status {
                let _ = status_pub.publish(s);
            }
            let o = tick.wire;
            for c in o.commands {
                let _ = cmd_pub.publish(c);
            }
            if let Some(sp) = o.setpoint {
                let _ = sp_pub.publish(sp);
            }
            if let Some(m) = o.offboard_mode {
                let _ = ocm_pub.publish(m);
            }
        };
        let period = Duration::from_secs_f64(1.0 / p.offboard_rate_hz);
        let mut next_tick = tokio::time::Instant::now() + period;
        let mut node_side = BridgeLoop::new(p.lockstep, std::time::Instant::now());
        loop {
            match inbox.next_until(Some(next_tick)).await {
                Next::Input(Input::Link(i)) => {
                    if let Some(tick) = node_side.input(&mut bridge, i, now(), std::time::Instant::now()) {
                        send(tick);
                    }
                }
                Next::Input(Input::Odometry(m)) => match bridge.odometry(&m) {
                    Ok(o) => {
                        let _ = odom_pub.publish(o);
                    }
                    Err(bad) => log_bad_input(&bad),
                },
                Next::Input(Input::Status(m)) => bridge.status(&m, now()),
                Next::Input(Input::Battery(m)) => bridge.link.battery(px4_bridge::wire::battery_from(&m)),
                Next::Input(Input::Ack(a)) => {
                    if a.result != px4::VehicleCommandAck::VEHICLE_CMD_RESULT_ACCEPTED && a.result != px4::VehicleCommandAck::VEHICLE_CMD_RESULT_IN_PROGRESS {
                        log::warn!("PX4 refused command {} (result {})", a.command, a.result);
                    }
                }
                Next::Timeout => {}
                Next::Shutdown => break,
            }
            // The stream's clock, whatever woke the loop (a steady input must not delay it).
            if tokio::time::Instant::now() >= next_tick {
                next_tick += period;
                if let Some(tick) = node_side.clock(&mut bridge, now(), std::time::Instant::now()) {
                    send(tick);
                }
            }
        }
        let state = bridge.link.supervisor().state();
        if !matches!(state, flight_supervisor::FlightState::Preflight | flight_supervisor::FlightState::Done) {
            log::warn!("shut down while {}: the vehicle is left to PX4's offboard-loss failsafe", state.name());
        }
        Ok::<(), anyhow::Error>(())
    });
}
