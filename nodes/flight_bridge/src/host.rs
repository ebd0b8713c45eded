//! The one host of both bridge executables: a [`BridgeNode`] (a flight stack's wire, with
//! how it opens its transport and what its vehicle sends) run as a node. The host owns
//! what needs a wall clock: the supervisor's free-running ticks at the bridge's rate, the
//! transport's own beat once a second (MAVLink's heartbeat), and the loop; it publishes
//! `/drone/odom`, `/supervisor/status` and `map` -> the stack's NED frame on `/tf_static`.
//! A bridge's `main.rs` is then `flight_bridge::host::run::<Px4Bridge>()`.

use std::time::Duration;

use node_runtime::{run_node, Inbox, NodeParameters, Next, RosNode, Started};
use shepherd_msgs::nav_msgs::msg::Odometry;
use shepherd_msgs::tf2_msgs::msg::TFMessage;

use node_kit::lockstep::BadInput;
use node_kit::topics;

use crate::{subscribe_link, BridgeLoop, LandParameter, LinkInput, Wire};

/// What reaches a bridge: the node set's side, or its vehicle's.
pub enum BridgeInput<V> {
    Link(LinkInput),
    Vehicle(V),
}

/// A flight stack's bridge as the host runs it.
pub trait BridgeNode: Wire + Sized + 'static {
    type Params: NodeParameters + LandParameter;
    /// A message from the vehicle.
    type FromVehicle: 'static;
    /// The open transport to the vehicle (its publishers, or a MAVLink link).
    type Transport;
    /// The node's default name (the registry's, `node_kit::nodes`).
    const NAME: &'static str;
    /// Whether the transport beats once a second of wall time ([`BridgeNode::beat`]).
    const BEATS: bool = false;

    fn from_params(p: &Self::Params) -> anyhow::Result<Self>;
    /// Opens the transport: what the bridge sends goes out through it, what the vehicle
    /// sends comes into `inbox` as [`BridgeInput::Vehicle`].
    fn open(&self, p: &Self::Params, ros: &mut RosNode, inbox: &mut Inbox<BridgeInput<Self::FromVehicle>>) -> anyhow::Result<Self::Transport>;
    /// Sends one tick's wire form.
    fn send(t: &mut Self::Transport, out: Self::Out);
    /// A message from the vehicle, heard at `now`: the odometry it gives, if any.
    fn receive(&mut self, m: Self::FromVehicle, now: f64) -> Result<Option<Odometry>, BadInput>;
    /// The transport's own beat (once a second, from the start), if it [`BridgeNode::BEATS`].
    fn beat(_t: &mut Self::Transport) {}
    /// What the bridge asks of its vehicle at `now` on its own (e.g. MAVLink stream
    /// requests); asked after each message from the vehicle and at each beat and tick.
    fn poll(&mut self, _now: f64) -> Option<Self::Out> {
        None
    }
    /// Lockstep with the plant (ticks on the planner's setpoints) or free-running.
    fn lockstep(p: &Self::Params) -> bool;
    /// Free-running: supervisor ticks per second.
    fn rate_hz(p: &Self::Params) -> f64;
    /// `map` -> the stack's local NED frame.
    fn static_transform(&self, p: &Self::Params) -> TFMessage;
    /// A line for the log when the bridge starts.
    fn describe(&self, p: &Self::Params) -> String;
    /// Told when the node stops (a warning if the vehicle is left flying).
    fn stopped(&self) {}
}

/// Runs the bridge `B` as a node until it is told to stop.
pub fn run<B: BridgeNode>() {
    run_node(B::NAME, &["land"], |Started { mut ros, params: p, param_changes }: Started<B::Params>| async move {
        let mut bridge = B::from_params(&p)?;
        let odom_pub = ros.publisher(&topics::DRONE_ODOM)?;
        let status_pub = ros.publisher(&topics::SUPERVISOR_STATUS)?;
        let tf_static = ros.publisher(&topics::TF_STATIC)?;
        let _ = tf_static.publish(bridge.static_transform(&p));
        let mut inbox: Inbox<BridgeInput<B::FromVehicle>> = Inbox::new(&ros);
        subscribe_link(&mut inbox, &mut ros, param_changes, BridgeInput::Link)?;
        let mut transport = bridge.open(&p, &mut ros, &mut inbox)?;
        let clock = ros.clock.clone();
        let now = move || clock.now_nanos() as f64 * 1e-9;
        log::info!("{}, {}", bridge.describe(&p), if B::lockstep(&p) { "lockstep" } else { "free-running" });
        let send = |transport: &mut B::Transport, tick: crate::Tick<B::Out>| {
            if let Some(s) = tick.status {
                let _ = status_pub.publish(s);
            }
            B::send(transport, tick.wire);
        };
        let period = Duration::from_secs_f64(1.0 / B::rate_hz(&p));
        let mut next_tick = tokio::time::Instant::now() + period;
        let mut next_beat = B::BEATS.then(tokio::time::Instant::now);
        let mut node_side = BridgeLoop::new(B::lockstep(&p), std::time::Instant::now());
        loop {
            let deadline = next_beat.map_or(next_tick, |b| b.min(next_tick));
            match inbox.next_until(Some(deadline)).await {
                Next::Input(BridgeInput::Link(i)) => {
                    if let Some(tick) = node_side.input(&mut bridge, i, now(), std::time::Instant::now()) {
                        send(&mut transport, tick);
                    }
                }
                Next::Input(BridgeInput::Vehicle(m)) => {
                    match bridge.receive(m, now()) {
                        Ok(Some(o)) => {
                            let _ = odom_pub.publish(o);
                        }
                        Ok(None) => {}
                        Err(bad) => node_kit::log_bad_input(&bad),
                    }
                    if let Some(out) = bridge.poll(now()) {
                        B::send(&mut transport, out);
                    }
                }
                Next::Timeout => {}
                Next::Shutdown => break,
            }
            // The beat's and the stream's clocks, whatever woke the loop (a steady input
            // must not delay them).
            let wall = tokio::time::Instant::now();
            if let Some(beat) = next_beat.as_mut().filter(|b| wall >= **b) {
                *beat += Duration::from_secs(1);
                B::beat(&mut transport);
                if let Some(out) = bridge.poll(now()) {
                    B::send(&mut transport, out);
                }
            }
            if wall >= next_tick {
                next_tick += period;
                if let Some(tick) = node_side.clock(&mut bridge, now(), std::time::Instant::now()) {
                    send(&mut transport, tick);
                }
            }
        }
        bridge.stopped();
        Ok::<(), anyhow::Error>(())
    });
}
