//! `mavlink_bridge`: the node set's side of an ArduPilot over MAVLink (see
//! `pipeline::mavlink_bridge`). What needs a clock lives here: the free-running supervisor
//! ticks at `rate_hz` and our heartbeat at 1 Hz.

use std::time::Duration;

use node_runtime::{run_node, Inbox, Next, Started};
use mavlink_bridge::wire::{Link, MavMessage};
use mavlink_bridge::{MavlinkBridge, MavlinkBridgeNodeParams};
use flight_bridge::{subscribe_link, BridgeLoop, LinkInput, Tick};
use node_kit::{log_bad_input, topics};

enum Input {
    Link(LinkInput),
    Mavlink(MavMessage),
}

fn main() {
    run_node(node_kit::nodes::MAVLINK_BRIDGE.exec, &["land"], |Started { mut ros, params: p, param_changes }: Started<MavlinkBridgeNodeParams>| async move {
        let mut bridge = MavlinkBridge::from_params(&p)?;
        let (mut link, rx) = Link::open(&p.mavlink_url, p.system_id, p.component_id).map_err(|e| anyhow::anyhow!("cannot open the MAVLink link {}: {e}", p.mavlink_url))?;
        let odom_pub = ros.publisher(&topics::DRONE_ODOM)?;
        let status_pub = ros.publisher(&topics::SUPERVISOR_STATUS)?;
        let tf_static = ros.publisher(&topics::TF_STATIC)?;
        let _ = tf_static.publish(flight_bridge::ned_static_transform(bridge.pose(), &p.ned_frame));
        let mut inbox: Inbox<Input> = Inbox::new(&ros);
        subscribe_link(&mut inbox, &mut ros, param_changes, Input::Link)?;
        inbox.add(futures::stream::unfold(rx, |mut rx| async move { rx.recv().await.map(|(_, m)| (Input::Mavlink(m), rx)) }));
        let clock = ros.clock.clone();
        let now = move || clock.now_nanos() as f64 * 1e-9;
        log::info!("MAVLink bridge on {}, {}", p.mavlink_url, if p.lockstep { "lockstep" } else { "free-running" });
        let period = Duration::from_secs_f64(1.0 / p.rate_hz);
        let mut next_tick = tokio::time::Instant::now() + period;
        let mut next_beat = tokio::time::Instant::now();
        let send = |link: &mut Link, tick: Tick<Vec<MavMessage>>| {
            if let Some(s) = tick.status {
                let _ = status_pub.publish(s);
            }
            for msg in tick.wire {
                link.send(&msg);
            }
        };
        let mut node_side = BridgeLoop::new(p.lockstep, std::time::Instant::now());
        loop {
            let deadline = next_tick.min(next_beat);
            match inbox.next_until(Some(deadline)).await {
                Next::Input(Input::Link(i)) => {
                    if let Some(tick) = node_side.input(&mut bridge, i, now(), std::time::Instant::now()) {
                        send(&mut link, tick);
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
                if let Some(tick) = node_side.clock(&mut bridge, now(), std::time::Instant::now()) {
                    send(&mut link, tick);
                }
            }
        }
        Ok::<(), anyhow::Error>(())
    });
}
