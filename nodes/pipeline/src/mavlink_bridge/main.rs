//! `mavlink_bridge`: the node set's side of an ArduPilot over MAVLink (see
//! `pipeline::mavlink_bridge`). What needs a clock lives here: the free-running supervisor
//! ticks at `rate_hz` and our heartbeat at 1 Hz.

use std::time::Duration;

use node_runtime::{run_node, Inbox, Next, Started};
use pipeline::mavlink::{Link, MavMessage};
use pipeline::mavlink_bridge::{MavlinkBridge, MavlinkBridgeParams};
use pipeline::{log_bad_input, topics};
use shepherd_msgs::shepherd_msgs::msg as sm;

enum Input {
    Setpoint(sm::TrajectorySetpoint),
    Params(Box<MavlinkBridgeParams>),
    State(sm::ArenaState),
    Score(sm::GameScore),
    Mavlink(MavMessage),
}

fn main() {
    run_node("mavlink_bridge", &["land"], |Started { mut ros, params: p, param_changes }: Started<MavlinkBridgeParams>| async move {
        let mut bridge = MavlinkBridge::from_params(&p)?;
        let (mut link, rx) = Link::open(&p.mavlink_url, p.system_id, p.component_id).map_err(|e| anyhow::anyhow!("cannot open the MAVLink link {}: {e}", p.mavlink_url))?;
        let odom_pub = ros.publisher(&topics::DRONE_ODOM)?;
        let status_pub = ros.publisher(&topics::SUPERVISOR_STATUS)?;
        let tf_static = ros.publisher(&topics::TF_STATIC)?;
        let _ = tf_static.publish(pipeline::bridge::ned_static_transform(bridge.pose(), &p.ned_frame));
        let mut inbox: Inbox<Input> = Inbox::new(&ros);
        inbox.subscribe(&mut ros, &topics::SETPOINT, Input::Setpoint)?;
        inbox.subscribe(&mut ros, &topics::ARENA_STATE, Input::State)?;
        inbox.subscribe(&mut ros, &topics::SCORE, Input::Score)?;
        inbox.add_param_changes(param_changes, |p| Input::Params(Box::new(p)));
        inbox.add(futures::stream::unfold(rx, |mut rx| async move { rx.recv().await.map(|(_, m)| (Input::Mavlink(m), rx)) }));
        let clock = ros.clock.clone();
        let now = move || clock.now_nanos() as f64 * 1e-9;
        log::info!("MAVLink bridge on {}, {}", p.mavlink_url, if p.lockstep { "lockstep" } else { "free-running" });
        let period = Duration::from_secs_f64(1.0 / p.rate_hz);
        let mut next_tick = tokio::time::Instant::now() + period;
        let mut next_beat = tokio::time::Instant::now();
        let mut game_over = false;
        let mut last_setpoint = std::time::Instant::now();
        loop {
            let deadline = next_tick.min(next_beat);
            match inbox.next_until(Some(deadline)).await {
                Next::Input(Input::Setpoint(m)) => match bridge.link.planner_setpoint(&m, now()).inspect(|_| last_setpoint = std::time::Instant::now()) {
                    Ok((t, out)) => {
                        if let Some(s) = bridge.link.status_due(t, &out) {
                            let _ = status_pub.publish(s);
                        }
                        for msg in bridge.wire(t, &out) {
                            link.send(&msg);
                        }
                    }
                    Err(None) => {}
                    Err(Some(bad)) => log_bad_input(&bad),
                },
                Next::Input(Input::State(m)) => {
                    if let Err(Some(bad)) = bridge.link.estimate(&m, now()) {
                        log_bad_input(&bad);
                    }
                }
                Next::Input(Input::Params(q)) => {
                    if q.land {
                        log::warn!("land requested (parameter land)");
                        bridge.link.land();
                    }
                }
                Next::Input(Input::Score(m)) => {
                    if m.finished && !game_over {
                        game_over = true;
                        log::info!("the game is over: landing");
                        bridge.link.game_over();
                    }
                }
                Next::Input(Input::Mavlink(m)) => match bridge.receive(&m, now()) {
                    Ok(Some(o)) => {
                        let _ = odom_pub.publish(o);
                    }
                    Ok(None) => {}
                    Err(bad) => log_bad_input(&bad),
                },
                Next::Timeout => {}
                Next::Shutdown => break,
            }
            // The stream's and the heartbeat's clocks, whatever woke the loop.
            let wall = tokio::time::Instant::now();
            if wall >= next_beat {
                next_beat += Duration::from_secs(1);
                link.send(&MavlinkBridge::own_heartbeat());
            }
            if wall >= next_tick {
                next_tick += period;
                let t = now();
                if !p.lockstep {
                    let out = bridge.link.tick(t);
                    if let Some(s) = bridge.link.status_due(t, &out) {
                        let _ = status_pub.publish(s);
                    }
                    for msg in bridge.wire(t, &out) {
                        link.send(&msg);
                    }
                } else if game_over && last_setpoint.elapsed() > Duration::from_secs(1) {
                    // Lockstep with the steps stopped (the game is over): follow the vehicle.
                    if let Some((t, out)) = bridge.link.idle_tick() {
                        if let Some(s) = bridge.link.status_due(t, &out) {
                            let _ = status_pub.publish(s);
                        }
                        for msg in bridge.wire(t, &out) {
                            link.send(&msg);
                        }
                    }
                }
            }
        }
        Ok::<(), anyhow::Error>(())
    });
}
