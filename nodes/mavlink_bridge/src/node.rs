//! The `mavlink_bridge` node: the node set's side of an ArduPilot Copter (or any autopilot
//! taking ArduPilot's GUIDED-mode MAVLink) over UDP. `/planner/setpoint` becomes
//! `SET_POSITION_TARGET_LOCAL_NED` (local NED, its type mask from the fields the setpoint
//! leaves free, whole groups as ArduPilot takes them); `LOCAL_POSITION_NED` with
//! `ATTITUDE_QUATERNION`, or `ODOMETRY`, becomes `/drone/odom`; `HEARTBEAT` and
//! `EXTENDED_SYS_STATE` feed the vehicle supervisor, whose commands go out as `COMMAND_LONG`
//! (GUIDED, arm, take-off, BRAKE, LAND, disarm). It sends its own heartbeat at 1 Hz, as a
//! companion computer.
//!
//! Touch-and-go on ArduPilot: a head block lands the vehicle in GUIDED (DISARM_DELAY = 0
//! keeps it armed); a landed GUIDED vehicle ignores position targets, so when the planner
//! asks to climb again the bridge sends `MAV_CMD_NAV_TAKEOFF` to the setpoint's altitude.

use node_kit::frames::ArenaPose;
use flight_supervisor::{FlightState, GameLimits, Outputs, StackCommand, SupervisorParams};
use mavlink::dialects::common::{MavCmd, ATTITUDE_QUATERNION_DATA, EXTENDED_SYS_STATE_DATA, HEARTBEAT_DATA, LOCAL_POSITION_NED_DATA, ODOMETRY_DATA};
use mavlink::Message;
use node_runtime::node_parameters;
use node_runtime::params::in_ranges;
use shepherd_msgs::nav_msgs::msg::Odometry;

use flight_bridge::VehicleLink;
use node_kit::lockstep::BadInput;
use crate::clock::{BootClock, Timesync};
use crate::streams::StreamRequests;
use crate::wire::{self as conv, MavHeader, MavMessage};
use node_kit::rules::{GameParams, GameRules, RulesLoadError};
use node_kit::convert;

node_parameters! {
    /// Parameters of the mavlink_bridge node.
    pub struct MavlinkBridgeNodeParams {
        #[common] pub game: GameParams,
        #[common] pub control: node_kit::lockstep::ControlRate,
        /// Tick the supervisor on each planner setpoint, at its stamp, in step with the plant.
        pub lockstep: bool = false,
        /// Where to talk to the autopilot: udpin:ADDR:PORT (listen; the autopilot sends to
        /// it, as ArduPilot SITL's --out does) or udpout:ADDR:PORT.
        pub mavlink_url: String = "udpin:127.0.0.1:14550".into(),
        /// Our MAVLink system and component ids (191: MAV_COMP_ID_ONBOARD_COMPUTER).
        pub system_id: u8 = 1,
        pub component_id: u8 = 191,
        /// The vehicle's MAVLink system id (0: the first autopilot heard, from its heartbeat).
        /// Commands and targets go to it; what other systems send is ignored.
        pub target_system: u8 = 0,
        /// The vehicle's autopilot component (0: the one whose heartbeat was heard).
        pub target_component: u8 = 0,
        /// A stream not heard for this long (and five of its intervals) is asked for again, s.
        pub stream_stale_s: f64 = 1.0,
        /// Stream requests are re-sent at most this often, s.
        pub stream_retry_s: f64 = 1.0,
        /// TIMESYNC requests a second, mapping the autopilot's boot clock (its
        /// `time_boot_ms`) to ours as MAVROS does (0: none, and its clock is taken as ours).
        pub timesync_rate_hz: f64 = 10.0,
        /// A TIMESYNC exchange slower than this is not used, s (MAVROS: 10 ms).
        pub timesync_max_rtt_s: f64 = 0.010,
        /// Free-running: the offset is the shortest of the last this many exchanges
        /// (lockstep keeps the best of the whole game).
        pub timesync_window: u32 = 16,
        /// Where the arena's map frame lies in the autopilot's local NED frame.
        pub arena_pose: ArenaPose = ArenaPose::default(),
        /// TF name of the autopilot's local NED frame (child of map on /tf_static).
        pub ned_frame: String = "mavlink_local_ned".into(),
        /// Free-running: supervisor ticks and targets, Hz.
        pub rate_hz: f64 = 20.0,
        /// Gain closing an altitude error into a climb rate when a target must be all
        /// velocity, 1/s.
        pub altitude_gain: f64 = 1.5,
        /// Below this height over the floor and slow: landed (when no EXTENDED_SYS_STATE), m.
        pub landed_height: f64 = 0.1,
        /// Set true while running to land the vehicle now (and disarm it on the ground), e.g.
        /// `ros2 param set /mavlink_bridge land true`.
        pub land: bool = false,
        /// The vehicle supervisor (ArduPilot order: GUIDED, arm, take off).
        pub supervisor: SupervisorParams = SupervisorParams { guided_takeoff: true, vehicle_timeout_s: 3.0, ..SupervisorParams::default() },
    }
}

node_kit::game_rules!(MavlinkBridgeNodeParams);

impl node_runtime::NodeParameters for MavlinkBridgeNodeParams {
    fn validate(&self) -> Result<(), String> {
        in_ranges(&[("rate_hz", self.rate_hz, 1.0, 1000.0), ("altitude_gain", self.altitude_gain, 0.01, 20.0), ("landed_height", self.landed_height, 0.0, 1.0), ("stream_stale_s", self.stream_stale_s, 0.1, 60.0), ("stream_retry_s", self.stream_retry_s, 0.1, 60.0), ("timesync_rate_hz", self.timesync_rate_hz, 0.0, 100.0), ("timesync_max_rtt_s", self.timesync_max_rtt_s, 0.0001, 10.0), ("timesync_window", f64::from(self.timesync_window), 1.0, 10_000.0)])?;
        self.control.check()?;
        crate::wire::Link::check_url(&self.mavlink_url)?;
        self.arena_pose.validate()?;
        self.supervisor.validate()
    }
}

/// The bridge: the vehicle link and MAVLink's wire.
pub struct MavlinkBridge {
    pub link: VehicleLink,
    pose: ArenaPose,
    gain: f64,
    attitude: Option<ATTITUDE_QUATERNION_DATA>,
    /// The newest `LOCAL_POSITION_NED` time, s: heartbeats carry no stamp, so lockstep
    /// dates them by it.
    last_local_t: f64,
    landed: Option<bool>,
    /// When a re-take-off was last sent, s.
    retakeoff_sent: f64,
    /// The ids the vehicle was set to (0: learn from its heartbeat), and those learned.
    want_target: (u8, u8),
    target: Option<(u8, u8)>,
    streams: StreamRequests,
    /// The autopilot's boot clock on ours (TIMESYNC).
    clock: BootClock,
    /// A position heard before the clocks were mapped: published once they are.
    unmapped: Option<LOCAL_POSITION_NED_DATA>,
    /// TIMESYNC answers to the autopilot's requests, sent at the next poll.
    answers: Vec<MavMessage>,
    /// The stamp of the newest `/drone/odom`, ns: one that does not come after it is
    /// dropped (an autopilot's clock going back, a replayed or forged message).
    last_odom_ns: i64,
}

impl MavlinkBridge {
    pub fn from_params(p: &MavlinkBridgeNodeParams) -> Result<MavlinkBridge, RulesLoadError> {
        let rules = p.rules()?;
        let limits = GameLimits { arena_size: rules.arena.size, duration: rules.arena.duration };
        Ok(MavlinkBridge {
            link: VehicleLink::new(p.supervisor.clone(), limits, p.lockstep, p.landed_height),
            pose: p.arena_pose.clone(),
            gain: p.altitude_gain,
            attitude: None,
            last_local_t: 0.0,
            landed: None,
            retakeoff_sent: f64::NEG_INFINITY,
            want_target: (p.target_system, p.target_component),
            target: None,
            streams: StreamRequests::new(p.control.control_rate_hz, p.stream_retry_s, p.stream_stale_s),
            clock: BootClock::new(p.timesync_rate_hz, p.timesync_max_rtt_s, if p.lockstep { 0 } else { p.timesync_window as usize }),
            unmapped: None,
            answers: Vec::new(),
            last_odom_ns: i64::MIN,
        })
    }

    pub fn pose(&self) -> &ArenaPose {
        &self.pose
    }

    /// The autopilot's clock: ours − its boot clock, ns, once mapped.
    pub fn clock_offset_ns(&self) -> Option<i64> {
        self.clock.offset_ns()
    }

    /// The vehicle's (system, component), once known.
    pub fn target(&self) -> Option<(u8, u8)> {
        self.target
    }

    /// Whether a message from `h` is the vehicle's; the first autopilot heartbeat matching
    /// the ids set (0: any) makes its sender the vehicle.
    fn from_vehicle(&mut self, h: &MavHeader, m: &MavMessage) -> bool {
        let sender = (h.system_id as u8, h.component_id);
        if u32::from(sender.0) != h.system_id {
            return false;
        }
        if let Some(t) = self.target {
            return sender == t;
        }
        let autopilot = matches!(m, MavMessage::HEARTBEAT(hb) if hb.autopilot != mavlink::dialects::common::MavAutopilot::MAV_AUTOPILOT_INVALID);
        let (sys, comp) = self.want_target;
        if autopilot && (sys == 0 || sys == sender.0) && (comp == 0 || comp == sender.1) {
            log::info!("the vehicle is MAVLink system {}, component {}", sender.0, sender.1);
            self.target = Some(sender);
            return true;
        }
        false
    }

    /// A message from `h` received at `now`; `/drone/odom` when it gives one. Messages from
    /// other systems or components than the vehicle's are ignored.
    pub fn receive(&mut self, h: &MavHeader, m: &MavMessage, now: f64) -> Result<Option<Odometry>, BadInput> {
        const WIRE: &str = "mavlink";
        if !self.from_vehicle(h, m) {
            return Ok(None);
        }
        self.streams.heard(m.message_id(), now);
        let odom = match m {
            MavMessage::ATTITUDE_QUATERNION(a) => {
                self.attitude = Some(a.clone());
                None
            }
            MavMessage::ATTITUDE(a) => {
                self.attitude = Some(conv::quaternion_of(a));
                None
            }
            MavMessage::COMMAND_ACK(a) if a.command == MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
                if a.result != mavlink::dialects::common::MavResult::MAV_RESULT_ACCEPTED {
                    self.streams.refused();
                }
                None
            }
            MavMessage::LOCAL_POSITION_NED(lp) => self.local_position(lp)?,
            MavMessage::ODOMETRY(o) => self.odometry(o)?,
            MavMessage::TIMESYNC(ts) => match (self.clock.offset_ns(), self.clock.receive(ts, nanos(now))) {
                (None, Timesync::Kept { rtt_ns }) => {
                    let offset = self.clock.offset_ns().unwrap_or(0);
                    log::info!("the autopilot's clock is mapped by TIMESYNC: it reads {:.3} s behind ours (round trip {:.3} ms)", offset as f64 * 1e-9, rtt_ns as f64 * 1e-6);
                    match self.unmapped.take() {
                        Some(lp) => self.local_position(&lp)?,
                        None => None,
                    }
                }
                (_, r) => match r {
                Timesync::Answer(a) => {
                    self.answers.push(MavMessage::TIMESYNC(a));
                    None
                }
                Timesync::Kept { .. } => match self.unmapped.take() {
                    Some(lp) => self.local_position(&lp)?,
                    None => None,
                },
                Timesync::Refused(why) => {
                    log::debug!("TIMESYNC answer not used: {why}");
                    None
                }
                },
            },
            MavMessage::HEARTBEAT(hb) => {
                self.heartbeat(hb, now);
                None
            }
            MavMessage::EXTENDED_SYS_STATE(e) => {
                self.sys_state(e);
                None
            }
            MavMessage::SYS_STATUS(st) => {
                self.link.battery(conv::battery_from(st));
                None
            }
            MavMessage::COMMAND_ACK(a) if a.result != mavlink::dialects::common::MavResult::MAV_RESULT_ACCEPTED => {
                log::warn!("the autopilot refused {:?}: {:?}", a.command, a.result);
                None
            }
            _ => None,
        };
        if let Some(o) = &odom {
            let stamp = o.header.stamp.to_nanos();
            if stamp <= self.last_odom_ns {
                return Err((WIRE, format!("odometry stamped {:.3} s, not after the last one ({:.3} s): dropped", stamp as f64 * 1e-9, self.last_odom_ns as f64 * 1e-9)));
            }
            let s = convert::drone_from_odometry(o).map_err(|e| (WIRE, e.to_string()))?;
            self.last_odom_ns = stamp;
            self.link.drone(s);
        }
        Ok(odom)
    }

    /// `LOCAL_POSITION_NED` on our clock (held until the clocks are mapped).
    fn local_position(&mut self, lp: &LOCAL_POSITION_NED_DATA) -> Result<Option<Odometry>, BadInput> {
        let Some(stamp_ns) = self.clock.ours_ns(lp.time_boot_ms) else {
            self.unmapped = Some(lp.clone());
            return Ok(None);
        };
        self.last_local_t = stamp_ns as f64 * 1e-9;
        let Some(att) = &self.attitude else { return Ok(None) };
        conv::odometry_from_local(&self.pose, lp, att, stamp_ns).map(Some).map_err(|e| ("mavlink LOCAL_POSITION_NED", e.to_string()))
    }

    /// `ODOMETRY`, its `time_usec` taken as the autopilot's boot clock (as MAVROS maps it);
    /// none before the clocks are mapped.
    fn odometry(&mut self, o: &ODOMETRY_DATA) -> Result<Option<Odometry>, BadInput> {
        let Some(offset) = self.clock.offset_ns() else { return Ok(None) };
        let stamp_ns = i64::try_from(o.time_usec).unwrap_or(i64::MAX / 1000).saturating_mul(1000).saturating_add(offset);
        conv::odometry_from_odometry(&self.pose, o, stamp_ns).map(Some).map_err(|e| ("mavlink ODOMETRY", e.to_string()))
    }

    fn heartbeat(&mut self, hb: &HEARTBEAT_DATA, now: f64) {
        // A GCS's or another companion's heartbeat is not the vehicle's.
        if hb.autopilot == mavlink::dialects::common::MavAutopilot::MAV_AUTOPILOT_INVALID {
            return;
        }
        let t = if self.link.lockstep() { self.last_local_t } else { now };
        self.link.vehicle(t, conv::view_from(hb, t), self.landed);
    }

    fn sys_state(&mut self, e: &EXTENDED_SYS_STATE_DATA) {
        self.landed = conv::landed_from(e);
        self.link.stack_landed(self.landed);
    }

    /// What is due at `now` besides the ticks: the stream requests and our TIMESYNC request
    /// (none before the vehicle is known), and the answers to the autopilot's TIMESYNCs.
    pub fn due_requests(&mut self, now: f64) -> Vec<MavMessage> {
        let mut out = std::mem::take(&mut self.answers);
        if let Some(t) = self.target {
            out.extend(self.clock.request(now, nanos(now)).map(MavMessage::TIMESYNC));
            out.extend(self.streams.due(now, t));
        }
        out
    }

    /// The wire form of a supervisor tick at `t`: the position target (every tick) and the
    /// commands, with a take-off again when a touched-down vehicle is asked to climb; to the
    /// vehicle's ids (none before it is known: nothing can be addressed to it).
    /// A position target carries its time on the autopilot's clock: none goes before the
    /// clocks are mapped.
    pub fn wire(&mut self, t: f64, out: &Outputs) -> Vec<MavMessage> {
        let Some(target) = self.target else { return Vec::new() };
        let boot_ms = self.clock.boot_ms(nanos(t));
        let mut msgs: Vec<MavMessage> = out.commands.iter().map(|c| MavMessage::COMMAND_LONG(conv::command_long(*c, target))).collect();
        if let (Some(sp), Some(boot_ms)) = (&out.setpoint, boot_ms) {
            let climb = sp.position[2].is_some_and(|z| z > 0.3) || sp.velocity[2].is_some_and(|v| v > 0.05);
            let retry = self.link.supervisor().params().command_retry_s;
            if self.link.supervisor().state() == FlightState::Game && self.landed == Some(true) && climb && t - self.retakeoff_sent >= retry {
                let alt = sp.position[2].unwrap_or(self.link.supervisor().params().takeoff_altitude);
                msgs.push(MavMessage::COMMAND_LONG(conv::command_long(StackCommand::Takeoff(alt), target)));
                self.retakeoff_sent = t;
            }
            let drone = self.link.drone_state();
            msgs.push(MavMessage::SET_POSITION_TARGET_LOCAL_NED(conv::position_target(&self.pose, &flight_bridge::stamped(sp, t), boot_ms, drone, self.gain, target)));
        }
        msgs
    }

    /// Our own heartbeat (an onboard controller, not an autopilot).
    pub fn own_heartbeat() -> MavMessage {
        use mavlink::dialects::common::{MavAutopilot, MavModeFlag, MavState, MavType};
        MavMessage::HEARTBEAT(HEARTBEAT_DATA { custom_mode: 0, mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER, autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID, base_mode: MavModeFlag::empty(), system_status: MavState::MAV_STATE_ACTIVE, mavlink_version: 3 })
    }
}

/// Seconds of our clock as ns.
fn nanos(t: f64) -> i64 {
    (t * 1e9).round() as i64
}

impl flight_bridge::Wire for MavlinkBridge {
    type Out = Vec<MavMessage>;
    fn link(&mut self) -> &mut VehicleLink {
        &mut self.link
    }
    fn wire(&mut self, t: f64, out: &Outputs) -> Vec<MavMessage> {
        MavlinkBridge::wire(self, t, out)
    }
}

impl flight_bridge::LandParameter for MavlinkBridgeNodeParams {
    fn land(&self) -> bool {
        self.land
    }
}

impl flight_bridge::host::BridgeNode for MavlinkBridge {
    type Params = MavlinkBridgeNodeParams;
    type FromVehicle = (MavHeader, MavMessage);
    type Transport = crate::wire::Link;
    const NAME: &'static str = node_kit::nodes::MAVLINK_BRIDGE.exec;
    /// Our heartbeat, once a second: ArduPilot takes a GCS (or companion) for lost without it.
    const BEATS: bool = true;

    fn from_params(p: &MavlinkBridgeNodeParams) -> anyhow::Result<Self> {
        Ok(MavlinkBridge::from_params(p)?)
    }

    fn open(&self, p: &MavlinkBridgeNodeParams, _ros: &mut node_runtime::RosNode, inbox: &mut node_runtime::Inbox<flight_bridge::host::BridgeInput<(MavHeader, MavMessage)>>) -> anyhow::Result<crate::wire::Link> {
        let (link, rx) = crate::wire::Link::open(&p.mavlink_url, p.system_id, p.component_id, crate::wire::Want::Vehicle(p.target_system)).map_err(|e| anyhow::anyhow!("cannot open the MAVLink link {}: {e}", p.mavlink_url))?;
        inbox.add(futures::stream::unfold(rx, |mut rx| async move { rx.recv().await.map(|hm| (flight_bridge::host::BridgeInput::Vehicle(hm), rx)) }));
        Ok(link)
    }

    fn send(link: &mut crate::wire::Link, out: Vec<MavMessage>) {
        for m in out {
            link.send(&m);
        }
    }

    fn receive(&mut self, (h, m): (MavHeader, MavMessage), now: f64) -> Result<Option<Odometry>, BadInput> {
        MavlinkBridge::receive(self, &h, &m, now)
    }

    fn poll(&mut self, now: f64) -> Option<Vec<MavMessage>> {
        Some(self.due_requests(now)).filter(|m| !m.is_empty())
    }

    fn beat(link: &mut crate::wire::Link) {
        link.send(&MavlinkBridge::own_heartbeat());
    }

    fn lockstep(p: &MavlinkBridgeNodeParams) -> bool {
        p.lockstep
    }

    fn rate_hz(p: &MavlinkBridgeNodeParams) -> f64 {
        p.rate_hz
    }

    fn static_transform(&self, p: &MavlinkBridgeNodeParams) -> shepherd_msgs::tf2_msgs::msg::TFMessage {
        flight_bridge::ned_static_transform(self.pose(), &p.ned_frame)
    }

    fn describe(&self, p: &MavlinkBridgeNodeParams) -> String {
        format!("MAVLink bridge on {}", p.mavlink_url)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::{MavAutopilot, MavType};

    fn header(system: u8, component: u8) -> MavHeader {
        MavHeader { system_id: u32::from(system), component_id: component, sequence: 0 }
    }

    fn heartbeat(autopilot: MavAutopilot) -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA { autopilot, mavtype: MavType::MAV_TYPE_QUADROTOR, ..Default::default() })
    }

    /// The vehicle is the first autopilot heard (a ground station's heartbeat is not one);
    /// then only its messages count, and requests go to its ids.
    #[test]
    fn the_vehicle_is_learned_from_its_heartbeat_and_others_are_ignored() {
        // TIMESYNC off: the autopilot's clock is taken as ours (its mapping is tested below).
        let mut b = MavlinkBridge::from_params(&MavlinkBridgeNodeParams { timesync_rate_hz: 0.0, ..MavlinkBridgeNodeParams::default() }).unwrap();
        assert!(b.due_requests(0.0).is_empty(), "nothing to ask before the vehicle is known");
        b.receive(&header(255, 190), &heartbeat(MavAutopilot::MAV_AUTOPILOT_INVALID), 0.1).unwrap();
        assert_eq!(b.target(), None, "a GCS heartbeat");
        b.receive(&header(3, 1), &heartbeat(MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA), 0.2).unwrap();
        assert_eq!(b.target(), Some((3, 1)));
        b.receive(&header(4, 1), &heartbeat(MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA), 0.3).unwrap();
        assert_eq!(b.target(), Some((3, 1)), "a second vehicle on the link changes nothing");
        let asked = b.due_requests(0.4);
        assert!(!asked.is_empty() && asked.iter().all(|m| matches!(m, MavMessage::COMMAND_LONG(c) if (c.target_system, c.target_component) == (3, 1))), "{asked:?}");
        // Another system's position is not ours.
        let att = MavMessage::ATTITUDE_QUATERNION(ATTITUDE_QUATERNION_DATA { q1: 1.0, ..Default::default() });
        let lp = MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA { x: 1.0, ..Default::default() });
        b.receive(&header(4, 1), &att, 0.5).unwrap();
        assert!(b.receive(&header(4, 1), &lp, 0.5).unwrap().is_none());
        b.receive(&header(3, 1), &att, 0.6).unwrap();
        assert!(b.receive(&header(3, 1), &lp, 0.6).unwrap().is_some());
    }

    /// The autopilot booted 42.5 s before our clock's zero: its stamps are mapped through
    /// TIMESYNC (a position heard before the answer is held, then published on our clock),
    /// targets carry its clock, and its own TIMESYNC requests are answered with ours.
    #[test]
    fn the_autopilots_boot_clock_is_mapped_by_timesync() {
        let mut b = MavlinkBridge::from_params(&MavlinkBridgeNodeParams::default()).unwrap();
        let boot_ns: i64 = 42_500_000_000;
        b.receive(&header(3, 1), &heartbeat(MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA), 1.0).unwrap();
        let asked = b.due_requests(1.0);
        let req = asked.iter().find_map(|m| match m { MavMessage::TIMESYNC(t) => Some(t.clone()), _ => None }).expect("a TIMESYNC request once the vehicle is known");
        assert_eq!((req.tc1, req.ts1), (0, 1_000_000_000), "a request: tc1 0, ts1 our time in ns");
        let att = MavMessage::ATTITUDE_QUATERNION(ATTITUDE_QUATERNION_DATA { q1: 1.0, ..Default::default() });
        b.receive(&header(3, 1), &att, 1.001).unwrap();
        // Its position at 43.501 s after its boot is our 1.001 s.
        let lp = MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA { time_boot_ms: 43_501, x: 1.0, ..Default::default() });
        assert!(b.receive(&header(3, 1), &lp, 1.001).unwrap().is_none(), "no stamp before the clocks are mapped");
        assert!(b.wire(1.001, &Outputs { setpoint: Some(game_model::TrajectorySetpoint::hold(1.001, nalgebra::Vector3::new(1.0, 1.0, 1.0))), ..Outputs::default() }).is_empty(), "no target without its time on the autopilot's clock");
        // Answered at our 1.002 s (its 43.502 s), back at 1.004 s.
        let answer = MavMessage::TIMESYNC(mavlink::dialects::common::TIMESYNC_DATA { tc1: 1_002_000_000 + boot_ns, ts1: req.ts1 });
        let held = b.receive(&header(3, 1), &answer, 1.004).unwrap().expect("the held position, now stamped");
        assert_eq!((held.header.stamp.sec, held.header.stamp.nanosec), (1, 1_000_000));
        assert_eq!(b.clock_offset_ns(), Some(-boot_ns));
        let sent = b.wire(2.0, &Outputs { setpoint: Some(game_model::TrajectorySetpoint::hold(2.0, nalgebra::Vector3::new(1.0, 1.0, 1.0))), ..Outputs::default() });
        assert!(sent.iter().any(|m| matches!(m, MavMessage::SET_POSITION_TARGET_LOCAL_NED(t) if t.time_boot_ms == 44_500)), "our 2 s is its 44.5 s: {sent:?}");
        // Its own request (ArduPilot asks every 10 s) is answered with our time.
        b.receive(&header(3, 1), &MavMessage::TIMESYNC(mavlink::dialects::common::TIMESYNC_DATA { tc1: 0, ts1: 55 }), 2.5).unwrap();
        assert!(b.due_requests(2.5).iter().any(|m| matches!(m, MavMessage::TIMESYNC(t) if t.tc1 == 2_500_000_000 && t.ts1 == 55)));
    }

    /// With `target_system` set, only that system is the vehicle.
    #[test]
    fn a_set_target_system_is_the_only_vehicle() {
        let p = MavlinkBridgeNodeParams { target_system: 2, ..MavlinkBridgeNodeParams::default() };
        let mut b = MavlinkBridge::from_params(&p).unwrap();
        b.receive(&header(1, 1), &heartbeat(MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA), 0.1).unwrap();
        assert_eq!(b.target(), None);
        b.receive(&header(2, 1), &heartbeat(MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA), 0.2).unwrap();
        assert_eq!(b.target(), Some((2, 1)));
    }

    /// `ATTITUDE`'s Euler angles are the same rotation as the quaternion ArduPilot would send:
    /// yaw +90 deg (facing east in NED) is w = cos 45, z = sin 45.
    #[test]
    fn attitude_euler_angles_become_the_quaternion() {
        let a = mavlink::dialects::common::ATTITUDE_DATA { yaw: std::f32::consts::FRAC_PI_2, ..Default::default() };
        let q = conv::quaternion_of(&a);
        let h = std::f32::consts::FRAC_1_SQRT_2;
        assert!((q.q1 - h).abs() < 1e-6 && q.q2.abs() < 1e-6 && q.q3.abs() < 1e-6 && (q.q4 - h).abs() < 1e-6, "{q:?}");
    }
}
