//! The MAVLink wire (common dialect) to an ArduPilot Copter (or PX4 over MAVLink): the
//! messages, the UDP/TCP/serial transport ([`Link`]) and the node set's side of the
//! conversions (what `mavlink_bridge`, the companion computer, sends and reads). The
//! autopilot's own side (the ArduPilot-like plant's) is written apart, in `sim_plant`'s node
//! (`pipeline::mavlink`), so each side checks the other.
//!
//! ArduPilot's rules (<https://ardupilot.org/dev/docs/copter-commands-in-guided-mode.html>):
//! `SET_POSITION_TARGET_LOCAL_NED` in `MAV_FRAME_LOCAL_NED`, its `type_mask` bits set for
//! the fields to ignore; position, velocity and acceleration each given for all three axes
//! or not at all, at least one of them given, no force. Modes by `MAV_CMD_DO_SET_MODE`
//! (param1 = 1, custom mode enabled; param2 = the Copter mode number), arming by
//! `MAV_CMD_COMPONENT_ARM_DISARM`, take-off by `MAV_CMD_NAV_TAKEOFF` (param7: altitude
//! above home, m) (<https://ardupilot.org/dev/docs/mavlink-get-set-flightmode.html>).

use flight_supervisor::{StackCommand, VehicleMode, VehicleView};
use node_kit::frames::{ArenaPose, NedOdometry};
use game_model::{DroneState, TrajectorySetpoint};
use mavlink::dialects::common::{
    MavCmd, MavFrame, MavLandedState, MavModeFlag, PositionTargetTypemask, ATTITUDE_QUATERNION_DATA, COMMAND_LONG_DATA, EXTENDED_SYS_STATE_DATA, HEARTBEAT_DATA, LOCAL_POSITION_NED_DATA,
    ODOMETRY_DATA, SET_POSITION_TARGET_LOCAL_NED_DATA, SYS_STATUS_DATA,
};
use nalgebra::Vector3;
use shepherd_msgs::nav_msgs::msg::Odometry;

use node_kit::convert::ConvertError;

/// The MAVLink message ids both sides read and stream (the mavlink crate's own, `MessageData::ID`).
pub mod ids {
    use mavlink::dialects::common as c;
    use mavlink::MessageData;
    pub const SYS_STATUS: u32 = c::SYS_STATUS_DATA::ID;
    pub const ATTITUDE: u32 = c::ATTITUDE_DATA::ID;
    pub const ATTITUDE_QUATERNION: u32 = c::ATTITUDE_QUATERNION_DATA::ID;
    pub const LOCAL_POSITION_NED: u32 = c::LOCAL_POSITION_NED_DATA::ID;
    pub const EXTENDED_SYS_STATE: u32 = c::EXTENDED_SYS_STATE_DATA::ID;
}

/// ArduCopter's flight mode numbers (`custom_mode`, ArduCopter mode.h).
pub mod copter_mode {
    pub const STABILIZE: u32 = 0;
    pub const GUIDED: u32 = 4;
    pub const LOITER: u32 = 5;
    pub const LAND: u32 = 9;
    /// Stops and holds position on its own, reading no sticks (LOITER flies by the pilot's
    /// sticks, which a vehicle with no RC does not have): the supervisor's hold.
    pub const BRAKE: u32 = 17;
}

/// ArduPilot's force-arm/disarm magic value for param2 (mavlink-arming-and-disarming).
pub const FORCE_MAGIC: f32 = 21196.0;

/// A vector as MAVLink's float32 triple.
pub fn f32s(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

/// Seconds since the autopilot's boot as `time_boot_ms`.
pub fn boot_ms(t: f64) -> u32 {
    (t * 1e3).round().clamp(0.0, f64::from(u32::MAX)) as u32
}

/// The position target ArduPilot accepts for a `map` setpoint. Position and velocity must
/// each be whole: a setpoint that holds only the altitude (the planner's tracking: xy
/// velocity, z position) becomes a velocity target whose vertical part closes the altitude
/// error with `gain` (1/s) from the vehicle's last known state, on top of any velocity the
/// setpoint feeds forward on that axis (as a position controller would).
/// `time_boot_ms`: the setpoint's time on the autopilot's clock; `target`: the vehicle's
/// (system, component).
pub fn position_target(pose: &ArenaPose, sp: &TrajectorySetpoint, time_boot_ms: u32, now: Option<&DroneState>, gain: f64, target: (u8, u8)) -> SET_POSITION_TARGET_LOCAL_NED_DATA {
    let whole = |v: &[Option<f64>; 3]| v.iter().all(Option::is_some);
    let vec = |v: &[Option<f64>; 3]| Vector3::new(v[0].unwrap_or(0.0), v[1].unwrap_or(0.0), v[2].unwrap_or(0.0));
    let mut velocity = sp.velocity;
    if !whole(&sp.position) {
        for i in 0..3 {
            let feedback = match (sp.position[i], now) {
                (Some(p), Some(s)) => gain * (p - s.pos[i]),
                _ => 0.0,
            };
            velocity[i] = Some(velocity[i].unwrap_or(0.0) + feedback);
        }
    }
    let use_pos = whole(&sp.position);
    let use_vel = whole(&velocity) && (!use_pos || sp.velocity.iter().any(Option::is_some));
    let mut mask = PositionTargetTypemask::POSITION_TARGET_TYPEMASK_AX_IGNORE | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_AY_IGNORE | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_AZ_IGNORE | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE;
    let p = if use_pos { f32s(&pose.ned_of(&vec(&sp.position))) } else { [f32::NAN; 3] };
    let v = if use_vel { f32s(&pose.rotate(&vec(&velocity))) } else { [f32::NAN; 3] };
    if !use_pos {
        mask |= PositionTargetTypemask::POSITION_TARGET_TYPEMASK_X_IGNORE | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_Y_IGNORE | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_Z_IGNORE;
    }
    if !use_vel {
        mask |= PositionTargetTypemask::POSITION_TARGET_TYPEMASK_VX_IGNORE | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_VY_IGNORE | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_VZ_IGNORE;
    }
    let yaw = sp.yaw.map(|y| pose.convert_yaw(y) as f32);
    if yaw.is_none() {
        mask |= PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_IGNORE;
    }
    SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms,
        x: p[0],
        y: p[1],
        z: p[2],
        vx: v[0],
        vy: v[1],
        vz: v[2],
        afx: f32::NAN,
        afy: f32::NAN,
        afz: f32::NAN,
        yaw: yaw.unwrap_or(f32::NAN),
        yaw_rate: f32::NAN,
        type_mask: mask,
        target_system: target.0,
        target_component: target.1,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
    }
}

/// `COMMAND_LONG` for a supervisor command, to the autopilot `target` (system, component).
pub fn command_long(cmd: StackCommand, target: (u8, u8)) -> COMMAND_LONG_DATA {
    let mode = |m: u32| (MavCmd::MAV_CMD_DO_SET_MODE, [1.0, m as f32, 0.0]);
    let (command, p, p7) = match cmd {
        StackCommand::Arm => (MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0], 0.0),
        StackCommand::Disarm => (MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [0.0, 0.0, 0.0], 0.0),
        StackCommand::Takeoff(alt) => (MavCmd::MAV_CMD_NAV_TAKEOFF, [0.0, 0.0, 0.0], alt as f32),
        StackCommand::Offboard => (mode(copter_mode::GUIDED).0, mode(copter_mode::GUIDED).1, 0.0),
        StackCommand::Hold => (mode(copter_mode::BRAKE).0, mode(copter_mode::BRAKE).1, 0.0),
        StackCommand::Land => (mode(copter_mode::LAND).0, mode(copter_mode::LAND).1, 0.0),
    };
    COMMAND_LONG_DATA { param1: p[0], param2: p[1], param3: p[2], param4: 0.0, param5: 0.0, param6: 0.0, param7: p7, command, target_system: target.0, target_component: target.1, confirmation: 0 }
}

/// The supervisor's view from the autopilot's heartbeat (heard at `heard`).
pub fn view_from(hb: &HEARTBEAT_DATA, heard: f64) -> VehicleView {
    let custom = hb.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED);
    let mode = match (custom, hb.custom_mode) {
        (true, copter_mode::GUIDED) => VehicleMode::Offboard,
        (true, copter_mode::BRAKE | copter_mode::LOITER) => VehicleMode::Hold,
        (true, copter_mode::LAND) => VehicleMode::Land,
        _ => VehicleMode::Other,
    };
    VehicleView { heard, armed: hb.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED), mode, landed: false, battery: None }
}

/// The charge left from `SYS_STATUS` (None when unknown: -1).
pub fn battery_from(m: &SYS_STATUS_DATA) -> Option<f64> {
    (0..=100).contains(&m.battery_remaining).then(|| f64::from(m.battery_remaining) / 100.0)
}

/// Landed, from `EXTENDED_SYS_STATE` (None when the autopilot does not know).
pub fn landed_from(m: &EXTENDED_SYS_STATE_DATA) -> Option<bool> {
    match m.landed_state {
        MavLandedState::MAV_LANDED_STATE_ON_GROUND => Some(true),
        MavLandedState::MAV_LANDED_STATE_UNDEFINED => None,
        _ => Some(false),
    }
}

/// `ATTITUDE` (roll, pitch, yaw: the FRD body in NED, ZYX Euler angles, rad) as the
/// `ATTITUDE_QUATERNION` it is, for autopilots asked by stream groups (ArduPilot's
/// `SRn_EXTRA1` carries `ATTITUDE` only).
pub fn quaternion_of(a: &mavlink::dialects::common::ATTITUDE_DATA) -> ATTITUDE_QUATERNION_DATA {
    let q = nalgebra::UnitQuaternion::from_euler_angles(f64::from(a.roll), f64::from(a.pitch), f64::from(a.yaw));
    ATTITUDE_QUATERNION_DATA { time_boot_ms: a.time_boot_ms, q1: q.w as f32, q2: q.i as f32, q3: q.j as f32, q4: q.k as f32, rollspeed: a.rollspeed, pitchspeed: a.pitchspeed, yawspeed: a.yawspeed, ..Default::default() }
}

/// `/drone/odom` from `LOCAL_POSITION_NED` and the latest `ATTITUDE_QUATERNION` (w first,
/// FRD body in NED), stamped `stamp_ns` (its `time_boot_ms` on our clock).
pub fn odometry_from_local(pose: &ArenaPose, lp: &LOCAL_POSITION_NED_DATA, att: &ATTITUDE_QUATERNION_DATA, stamp_ns: i64) -> Result<Odometry, ConvertError> {
    NedOdometry {
        msg: "mavlink LOCAL_POSITION_NED + ATTITUDE_QUATERNION",
        stamp_ns,
        position: [lp.x, lp.y, lp.z],
        q: [att.q1, att.q2, att.q3, att.q4],
        velocity: [lp.vx, lp.vy, lp.vz],
        body_velocity: false,
        rates: [att.rollspeed, att.pitchspeed, att.yawspeed],
        variances: None,
    }
    .to_odometry(pose)
}

/// `/drone/odom` from MAVLink `ODOMETRY` (local NED pose, FRD-body velocity), stamped
/// `stamp_ns` (its `time_usec` on our clock).
pub fn odometry_from_odometry(pose: &ArenaPose, m: &ODOMETRY_DATA, stamp_ns: i64) -> Result<Odometry, ConvertError> {
    const M: &str = "mavlink ODOMETRY";
    if m.frame_id != MavFrame::MAV_FRAME_LOCAL_NED {
        return Err(ConvertError::BadCode { msg: M, field: "frame_id (only MAV_FRAME_LOCAL_NED)", code: m.frame_id as u8 });
    }
    let body_velocity = match m.child_frame_id {
        MavFrame::MAV_FRAME_BODY_FRD => true,
        MavFrame::MAV_FRAME_LOCAL_NED => false,
        other => return Err(ConvertError::BadCode { msg: M, field: "child_frame_id (MAV_FRAME_BODY_FRD or MAV_FRAME_LOCAL_NED)", code: other as u8 }),
    };
    NedOdometry { msg: M, stamp_ns, position: [m.x, m.y, m.z], q: m.q, velocity: [m.vx, m.vy, m.vz], body_velocity, rates: [m.rollspeed, m.pitchspeed, m.yawspeed], variances: None }.to_odometry(pose)
}

/// How many received messages may wait for the node; past that, new ones are dropped and
/// counted (a flood of a million frames grew the bridge to 463 MB with an unbounded queue).
pub const RX_QUEUE: usize = 1024;

/// A vehicle address silent this long may be replaced by a new one that sends the
/// vehicle's heartbeat (the autopilot restarted on another port), s.
pub const PEER_SILENT_S: f64 = 5.0;

/// Which UDP datagrams are the peer's, and where ours go. `udpout:` has a fixed peer;
/// `udpin:` takes as the peer the sender of the first heartbeat it wants (the companion's
/// side: an autopilot's, of the system asked for, 0: any; the autopilot's side: anyone's)
/// and from then on hears only that address and sends only to it. The mavlink crate's own
/// `udpin` replies to whoever sent last: a stranger's heartbeats made our setpoints go to it.
#[derive(Debug)]
pub struct UdpPeer {
    fixed: Option<std::net::SocketAddr>,
    want: Want,
    latched: Option<(std::net::SocketAddr, f64)>,
    /// Datagrams dropped: from a stranger, empty, not MAVLink.
    pub strangers: u64,
    pub empty: u64,
}

/// Whose heartbeat makes a `udpin:` link's peer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Want {
    /// An autopilot's, of this system (0: any): the companion computer's side.
    Vehicle(u8),
    /// Anyone's (a GCS or companion): the autopilot's side.
    AnySender,
}

impl UdpPeer {
    pub fn new(fixed: Option<std::net::SocketAddr>, want: Want) -> UdpPeer {
        UdpPeer { fixed, want, latched: None, strangers: 0, empty: 0 }
    }

    /// Where to send: the fixed peer, or the latched vehicle (none before it is heard).
    pub fn destination(&self) -> Option<std::net::SocketAddr> {
        self.fixed.or(self.latched.map(|(a, _)| a))
    }

    /// Whether the messages of a datagram from `from` at `now` (s, any clock) are taken;
    /// `heartbeat` is the system id of a heartbeat in it and whether an autopilot sent it.
    pub fn accept(&mut self, from: std::net::SocketAddr, heartbeat: Option<(u8, bool)>, now: f64) -> bool {
        if let Some(f) = self.fixed {
            if from != f {
                self.strangers += 1;
                return false;
            }
            return true;
        }
        let vehicle_beat = match (self.want, heartbeat) {
            (Want::Vehicle(want), Some((system, true))) => want == 0 || system == want,
            (Want::AnySender, Some(_)) => true,
            _ => false,
        };
        match self.latched {
            Some((a, _)) if a == from => {
                self.latched = Some((a, now));
                true
            }
            Some((a, heard)) if vehicle_beat && now - heard > PEER_SILENT_S => {
                log::warn!("MAVLink: the vehicle at {a} has been silent {:.1} s; {from} sends its heartbeat and is taken as the vehicle", now - heard);
                self.latched = Some((from, now));
                true
            }
            None if vehicle_beat => {
                log::info!("MAVLink: the vehicle is at {from}");
                self.latched = Some((from, now));
                true
            }
            _ => {
                self.strangers += 1;
                if self.strangers.is_power_of_two() {
                    log::warn!("MAVLink: ignored a datagram from {from}, not the vehicle's address ({:?}); {} so far", self.latched.map(|(a, _)| a), self.strangers);
                }
                false
            }
        }
    }
}

/// The messages of one UDP datagram (it may hold several frames); the number that did
/// not parse.
pub fn parse_datagram(bytes: &[u8]) -> (Vec<(MavHeader, MavMessage)>, u64) {
    let mut reader = mavlink::MavlinkReader::new(bytes);
    let mut out = Vec::new();
    let mut bad = 0;
    loop {
        match reader.read_any_message::<MavMessage>() {
            Ok(hm) => out.push(hm),
            Err(mavlink::error::MessageReadError::Io(_)) => break,
            Err(_) => bad += 1,
        }
        if bad > 64 {
            break;
        }
    }
    (out, bad)
}

enum Transport {
    Udp { socket: std::net::UdpSocket, peer: std::sync::Arc<std::sync::Mutex<UdpPeer>> },
    Other(std::sync::Arc<mavlink::Connection<MavMessage>>),
}

/// A MAVLink connection (`udpin:`/`udpout:` on a socket of our own, `tcp*:`/`serial:`
/// through the mavlink crate) whose messages arrive on a bounded channel: a reader thread
/// blocks on the socket so the node's async loop does not. A message that does not parse
/// (bad CRC, unknown id), an empty datagram and a stranger's datagram are counted and
/// skipped; the link goes on.
pub struct Link {
    transport: Transport,
    header: MavHeader,
}

pub use mavlink::dialects::common::MavMessage;
pub use mavlink::dialects::common::{COMMAND_LONG_DATA as MavCommand, SET_POSITION_TARGET_LOCAL_NED_DATA as MavTarget};
pub use mavlink::MavHeader;

type Rx = tokio::sync::mpsc::Receiver<(MavHeader, MavMessage)>;

/// Queues `m` for the node, or drops and counts it when the queue is full; false once the
/// node is gone.
fn forward(tx: &tokio::sync::mpsc::Sender<(MavHeader, MavMessage)>, m: (MavHeader, MavMessage), dropped: &mut u64, url: &str) -> bool {
    match tx.try_send(m) {
        Ok(()) => true,
        Err(tokio::sync::mpsc::error::TrySendError::Full(_)) => {
            *dropped += 1;
            if dropped.is_power_of_two() {
                log::warn!("MAVLink link {url}: the node is {RX_QUEUE} messages behind; dropped {dropped} so far");
            }
            true
        }
        Err(tokio::sync::mpsc::error::TrySendError::Closed(_)) => false,
    }
}

impl Link {
    /// Whether `url` is a MAVLink address this link can open (udpin:, udpout:, tcpin:,
    /// tcpout:, serial:), with the reason when not.
    pub fn check_url(url: &str) -> Result<(), String> {
        mavlink::ConnectionAddress::parse_address(url).map(|_| ()).map_err(|e| format!("mavlink_url '{url}' is not a MAVLink address (udpin:HOST:PORT, udpout:HOST:PORT, ...): {e}"))
    }

    /// Opens `url` as system `system_id`, component `component_id`, its `udpin:` peer the
    /// sender of the first heartbeat `want` takes; returns the link and the stream of what
    /// it receives.
    pub fn open(url: &str, system_id: u8, component_id: u8, want: Want) -> std::io::Result<(Link, Rx)> {
        let header = MavHeader { system_id: u32::from(system_id), component_id, sequence: 0 };
        let (tx, rx) = tokio::sync::mpsc::channel(RX_QUEUE);
        let name = url.to_string();
        let udp = |rest: &str| -> std::io::Result<std::net::SocketAddr> {
            use std::net::ToSocketAddrs;
            rest.to_socket_addrs()?.next().ok_or_else(|| std::io::Error::new(std::io::ErrorKind::InvalidInput, format!("{rest} names no address")))
        };
        let transport = if let Some(rest) = url.strip_prefix("udpin:") {
            Some((std::net::UdpSocket::bind(udp(rest)?)?, None))
        } else if let Some(rest) = url.strip_prefix("udpout:") {
            let peer = udp(rest)?;
            let any: std::net::SocketAddr = if peer.is_ipv4() { "0.0.0.0:0".parse().expect("an address") } else { "[::]:0".parse().expect("an address") };
            Some((std::net::UdpSocket::bind(any)?, Some(peer)))
        } else {
            None
        };
        let transport = match transport {
            Some((socket, fixed)) => {
                let peer = std::sync::Arc::new(std::sync::Mutex::new(UdpPeer::new(fixed, want)));
                let (reader, shared) = (socket.try_clone()?, peer.clone());
                std::thread::Builder::new().name("mavlink-rx".into()).spawn(move || {
                    let t0 = std::time::Instant::now();
                    let (mut bad, mut dropped) = (0u64, 0u64);
                    let mut buf = vec![0u8; 65_536];
                    loop {
                        let (n, from) = match reader.recv_from(&mut buf) {
                            Ok(r) => r,
                            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                            Err(e) => {
                                log::error!("MAVLink link {name}: {e}; retrying");
                                std::thread::sleep(std::time::Duration::from_millis(50));
                                continue;
                            }
                        };
                        if n == 0 {
                            // An empty datagram: nothing to read, nothing to wait for.
                            let mut p = shared.lock().expect("not poisoned");
                            p.empty += 1;
                            continue;
                        }
                        let (msgs, b) = parse_datagram(&buf[..n]);
                        bad += b;
                        if b > 0 && bad.is_power_of_two() {
                            log::warn!("MAVLink link {name}: skipped a message that does not parse; {bad} so far");
                        }
                        let beat = msgs.iter().find_map(|(h, m)| match m {
                            MavMessage::HEARTBEAT(hb) => Some((h.system_id as u8, hb.autopilot != mavlink::dialects::common::MavAutopilot::MAV_AUTOPILOT_INVALID)),
                            _ => None,
                        });
                        if !shared.lock().expect("not poisoned").accept(from, beat, t0.elapsed().as_secs_f64()) {
                            continue;
                        }
                        for m in msgs {
                            if !forward(&tx, m, &mut dropped, &name) {
                                return;
                            }
                        }
                    }
                })?;
                Transport::Udp { socket, peer }
            }
            None => {
                let mut conn = mavlink::connect::<MavMessage>(url)?;
                mavlink::MavConnection::set_protocol_version(&mut conn, mavlink::MavlinkVersion::V2);
                mavlink::MavConnection::set_allow_recv_any_version(&mut conn, true);
                let conn = std::sync::Arc::new(conn);
                let reader = conn.clone();
                std::thread::Builder::new().name("mavlink-rx".into()).spawn(move || {
                    let (mut bad, mut dropped) = (0u64, 0u64);
                    loop {
                        match mavlink::MavConnection::recv(&*reader) {
                            Ok(m) => {
                                if !forward(&tx, m, &mut dropped, &name) {
                                    return;
                                }
                            }
                            Err(mavlink::error::MessageReadError::Io(e)) if e.kind() == std::io::ErrorKind::WouldBlock || e.kind() == std::io::ErrorKind::TimedOut => {}
                            Err(mavlink::error::MessageReadError::Io(e)) => {
                                log::error!("MAVLink link {name}: {e}; retrying");
                                std::thread::sleep(std::time::Duration::from_millis(200));
                            }
                            Err(e) => {
                                bad += 1;
                                if bad.is_power_of_two() {
                                    log::warn!("MAVLink link {name}: skipped a message that does not parse ({e}); {bad} so far");
                                }
                            }
                        }
                    }
                })?;
                Transport::Other(conn)
            }
        };
        Ok((Link { transport, header }, rx))
    }

    /// The vehicle's UDP address, once known (`udpout:`: the peer given).
    pub fn vehicle_address(&self) -> Option<std::net::SocketAddr> {
        match &self.transport {
            Transport::Udp { peer, .. } => peer.lock().expect("not poisoned").destination(),
            Transport::Other(_) => None,
        }
    }

    /// Sends `m` (a send error is logged: UDP to a peer not yet there is not fatal; over
    /// `udpin:` nothing goes out before the vehicle is heard).
    pub fn send(&mut self, m: &MavMessage) {
        self.header.sequence = self.header.sequence.wrapping_add(1);
        match &self.transport {
            Transport::Udp { socket, peer } => {
                let Some(to) = peer.lock().expect("not poisoned").destination() else { return };
                let mut bytes = Vec::with_capacity(280);
                if let Err(e) = mavlink::write_versioned_msg(&mut bytes, mavlink::MavlinkVersion::V2, self.header, m) {
                    log::debug!("MAVLink encode failed: {e}");
                    return;
                }
                if let Err(e) = socket.send_to(&bytes, to) {
                    log::debug!("MAVLink send to {to} failed: {e}");
                }
            }
            Transport::Other(conn) => {
                if let Err(e) = mavlink::MavConnection::send(&**conn, &self.header, m) {
                    log::debug!("MAVLink send failed: {e}");
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn addr(port: u16) -> std::net::SocketAddr {
        std::net::SocketAddr::from(([127, 0, 0, 1], port))
    }

    /// `udpin:` hears the vehicle's address only, once an autopilot heartbeat of the system
    /// asked for named it, and sends only there; a stranger's heartbeats (a GCS's, another
    /// system's, or a spoofed one from another address) change nothing.
    #[test]
    fn a_udpin_peer_is_the_vehicle_s_address_and_strangers_are_not_heard() {
        let mut p = UdpPeer::new(None, Want::Vehicle(7));
        assert_eq!(p.destination(), None, "nothing is sent before the vehicle is heard");
        assert!(!p.accept(addr(9), Some((255, false)), 0.0), "a GCS heartbeat is not the vehicle's");
        assert!(!p.accept(addr(9), Some((3, true)), 0.1), "another system's autopilot");
        assert!(!p.accept(addr(9), None, 0.2), "no heartbeat: not yet the vehicle");
        assert!(p.accept(addr(5), Some((7, true)), 0.3));
        assert_eq!(p.destination(), Some(addr(5)));
        assert!(p.accept(addr(5), None, 0.4), "the vehicle's other messages");
        assert!(!p.accept(addr(9), Some((7, true)), 1.0), "the same system id from another address while the vehicle talks");
        assert_eq!(p.destination(), Some(addr(5)), "our setpoints still go to the vehicle");
        assert_eq!(p.strangers, 4);
        // The vehicle silent for longer than PEER_SILENT_S: its heartbeat from a new port is taken.
        assert!(p.accept(addr(6), Some((7, true)), 0.4 + PEER_SILENT_S + 0.1));
        assert_eq!(p.destination(), Some(addr(6)));
        // The autopilot's side takes the first heartbeat of anyone.
        let mut a = UdpPeer::new(None, Want::AnySender);
        assert!(!a.accept(addr(9), None, 0.0));
        assert!(a.accept(addr(8), Some((1, false)), 0.1));
        assert!(!a.accept(addr(9), Some((2, false)), 0.2));
        assert_eq!(a.destination(), Some(addr(8)));
        // udpout: the fixed peer only.
        let mut f = UdpPeer::new(Some(addr(4)), Want::Vehicle(0));
        assert!(f.accept(addr(4), None, 0.0));
        assert!(!f.accept(addr(9), Some((1, true)), 0.0));
        assert_eq!(f.destination(), Some(addr(4)));
    }

    /// A datagram may hold several frames; garbage between them is counted, an empty or
    /// all-garbage datagram gives nothing, and none of it blocks.
    #[test]
    fn datagrams_parse_every_frame_and_count_the_rest() {
        let h = MavHeader { system_id: 1, component_id: 1, sequence: 0 };
        let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA::default());
        let mut bytes = Vec::new();
        mavlink::write_versioned_msg(&mut bytes, mavlink::MavlinkVersion::V2, h, &hb).unwrap();
        let one = bytes.clone();
        bytes.extend_from_slice(&[0xfd, 9, 0, 0, 0, 1, 1, 0xff, 0xff, 0xff, 0, 0]);
        bytes.extend_from_slice(&one);
        let (msgs, _) = parse_datagram(&bytes);
        assert_eq!(msgs.len(), 2);
        assert!(parse_datagram(&[]).0.is_empty());
        let noise: Vec<u8> = (0..10_000u32).map(|k| (k * 2_654_435_761u32 >> 24) as u8).collect();
        assert!(parse_datagram(&noise).0.len() <= 1);
    }

    /// The odometry carries the stamp given (the position's `time_boot_ms` on our clock,
    /// mapped by the node's TIMESYNC), and NED becomes ENU.
    #[test]
    fn local_position_keeps_the_mapped_stamp() {
        let lp = LOCAL_POSITION_NED_DATA { time_boot_ms: 61_500, x: 1.0, y: 2.0, z: -1.0, ..Default::default() };
        let att = ATTITUDE_QUATERNION_DATA { time_boot_ms: 61_500, q1: 1.0, ..Default::default() };
        let o = odometry_from_local(&ArenaPose::default(), &lp, &att, 1_500_000_000).unwrap();
        assert_eq!((o.header.stamp.sec, o.header.stamp.nanosec), (1, 500_000_000));
        let p = &o.pose.pose.position;
        assert!((p.x - 2.0).abs() < 1e-9 && (p.y - 1.0).abs() < 1e-9 && (p.z - 1.0).abs() < 1e-9, "NED (1 N, 2 E, 1 up) is ENU (2, 1, 1): {p:?}");
    }
}
