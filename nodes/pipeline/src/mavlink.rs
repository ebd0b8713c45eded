//! The autopilot's side of the MAVLink wire, as the ArduPilot-like plant
//! (`sim_plant interface:=mavlink`) speaks it: position targets and commands read as
//! ArduPilot Copter reads them, heartbeats, state and acks written as it writes them.
//! Written apart from the node set's side (`mavlink_bridge::wire`), whose messages and
//! transport it shares, so each side checks the other.

use game_model::{DroneState, TrajectorySetpoint};
use mavlink::dialects::common::{
    MavAutopilot, MavFrame, MavLandedState, MavModeFlag, MavResult, MavState, MavType, PositionTargetTypemask, ATTITUDE_DATA, ATTITUDE_QUATERNION_DATA, COMMAND_LONG_DATA, EXTENDED_SYS_STATE_DATA, HEARTBEAT_DATA, LOCAL_POSITION_NED_DATA,
    SET_POSITION_TARGET_LOCAL_NED_DATA, SYS_STATUS_DATA,
};
use nalgebra::{UnitQuaternion, Vector3};
use node_kit::frames::ArenaPose;
use sim_plant::{Autopilot, AutopilotCommand, AutopilotMode, Refusal};

pub use mavlink::dialects::common::{MavCmd, COMMAND_ACK_DATA, TIMESYNC_DATA};
// REQUEST_DATA_STREAM is superseded in the MAVLink spec (by SET_MESSAGE_INTERVAL) but is
// what ArduPilot's stream groups still answer, and what older ground stations send.
#[allow(deprecated)]
pub use mavlink::dialects::common::REQUEST_DATA_STREAM_DATA as MavStreamRequest;
pub use mavlink_bridge::wire::{boot_ms, copter_mode, f32s, ids, Link, MavCommand, MavHeader, MavMessage, MavTarget, FORCE_MAGIC, Want};

/// What an ArduPilot streams on a link (ArduPilot's GCS_MAVLink, `GCS_Common.cpp` and
/// `GCS_MAVLink_Parameters.cpp`): `HEARTBEAT` once a second from boot and nothing else until
/// asked, ArduCopter's stream-group rates (`SRn_*`) defaulting to 0 on every port. A message
/// streams at the interval `MAV_CMD_SET_MESSAGE_INTERVAL` set for it (param1 the message id,
/// param2 the interval in us; -1 stops it, 0 puts it back to its group's rate), else at its
/// group's rate from `REQUEST_DATA_STREAM` (`SRn_POSITION`: `LOCAL_POSITION_NED`;
/// `SRn_EXTRA1`: `ATTITUDE`; `SRn_EXT_STAT`: `SYS_STATUS`). `ATTITUDE_QUATERNION` and
/// `EXTENDED_SYS_STATE` are in no group: only an interval starts them. Due times are game
/// time, so a lockstep game streams the same steps on every run; a step sent again sends its
/// streams again, with any started while it waited.
#[derive(Debug, Default)]
pub struct Streams {
    /// Intervals set by `SET_MESSAGE_INTERVAL`, ns (None: stopped, -1).
    overrides: std::collections::BTreeMap<u32, Option<i64>>,
    /// Intervals from the groups' rates (`REQUEST_DATA_STREAM`), ns.
    groups: std::collections::BTreeMap<u32, i64>,
    /// Next due time per streaming message, ns of game time.
    next: std::collections::BTreeMap<u32, i64>,
    /// The step last streamed, and what went out on it.
    last: Option<(i64, Vec<u32>)>,
}

/// The message ids the emulated ArduPilot can stream, in the order it sends them in a step
/// (attitude before position, so odometry pairs a position with the same step's attitude).
pub const STREAMABLE: [u32; 5] = [ids::SYS_STATUS, ids::ATTITUDE, ids::ATTITUDE_QUATERNION, ids::LOCAL_POSITION_NED, ids::EXTENDED_SYS_STATE];


impl Streams {
    /// `MAV_CMD_SET_MESSAGE_INTERVAL` (param1, param2, param3) at game time `t_ns`: the
    /// result ArduPilot answers. DENIED for param3 other than 0, an interval below -1, or a
    /// message it does not stream (here: one outside [`STREAMABLE`]); an interval is kept
    /// within 1 ms..60 s.
    pub fn set_interval(&mut self, id: f32, interval_us: f32, param3: f32, t_ns: i64) -> MavResult {
        let id = id as u32;
        if param3 != 0.0 || !interval_us.is_finite() || interval_us < -1.0 || !STREAMABLE.contains(&id) {
            return MavResult::MAV_RESULT_DENIED;
        }
        if interval_us == 0.0 {
            self.overrides.remove(&id);
        } else if interval_us < 0.0 {
            self.overrides.insert(id, None);
        } else {
            let ns = (f64::from(interval_us).clamp(1e3, 60e6) * 1e3).round() as i64;
            self.overrides.insert(id, Some(ns));
        }
        self.restart(id, t_ns);
        MavResult::MAV_RESULT_ACCEPTED
    }

    /// `REQUEST_DATA_STREAM`: a group at `req_message_rate` Hz (`start_stop` 0, or rate 0,
    /// stops it; `MAV_DATA_STREAM_ALL` is every group).
    #[allow(deprecated)]
    pub fn request_stream(&mut self, m: &MavStreamRequest, t_ns: i64) {
        use mavlink::dialects::common::MavDataStream as S;
        let group: &[u32] = match m.req_stream_id {
            S::MAV_DATA_STREAM_ALL => &[ids::SYS_STATUS, ids::ATTITUDE, ids::LOCAL_POSITION_NED],
            S::MAV_DATA_STREAM_EXTENDED_STATUS => &[ids::SYS_STATUS],
            S::MAV_DATA_STREAM_POSITION => &[ids::LOCAL_POSITION_NED],
            S::MAV_DATA_STREAM_EXTRA1 => &[ids::ATTITUDE],
            _ => &[],
        };
        if m.start_stop > 1 {
            return;
        }
        for &id in group {
            if m.start_stop == 0 || m.req_message_rate == 0 {
                self.groups.remove(&id);
            } else {
                self.groups.insert(id, (1e9 / f64::from(m.req_message_rate)).round() as i64);
            }
            self.restart(id, t_ns);
        }
    }

    /// The interval `id` streams at, ns (None: not streaming).
    pub fn interval_ns(&self, id: u32) -> Option<i64> {
        match self.overrides.get(&id) {
            Some(set) => *set,
            None => self.groups.get(&id).copied(),
        }
    }

    fn restart(&mut self, id: u32, t_ns: i64) {
        match self.interval_ns(id) {
            Some(interval) => {
                let next = self.next.get(&id).map_or(t_ns, |&n| n.min(t_ns + interval));
                self.next.insert(id, next);
            }
            None => {
                self.next.remove(&id);
            }
        }
    }

    /// The ids to send at the step stamped `t_ns`, in [`STREAMABLE`] order.
    pub fn due(&mut self, t_ns: i64) -> Vec<u32> {
        let again = self.last.as_ref().filter(|(t, _)| *t == t_ns).map(|(_, ids)| ids.clone()).unwrap_or_default();
        let ids: Vec<u32> = STREAMABLE.iter().copied().filter(|id| again.contains(id) || self.next.get(id).is_some_and(|&n| n <= t_ns)).collect();
        for id in &ids {
            if let (Some(interval), Some(next)) = (self.interval_ns(*id), self.next.get_mut(id)) {
                while *next <= t_ns {
                    *next += interval;
                }
            }
        }
        self.last = Some((t_ns, ids.clone()));
        ids
    }
}

/// Whether ArduPilot (MAVLink system `system`) handles `m` itself (`MAVLink_routing.cpp`,
/// `check_and_forward`): a message with no target, or addressed to system 0 (broadcast), or
/// to its own system (component 0, its own, or one it has never seen routed: the emulated
/// autopilot routes to no other component). Anything else is another vehicle's.
pub fn addressed_to(m: &MavMessage, system: u8) -> bool {
    use mavlink::Message;
    m.target_system_id().is_none_or(|s| s == 0 || s == system)
}

/// The autopilot's `SYS_STATUS` (its battery; the rest zero).
pub fn sys_status(ap: &Autopilot) -> SYS_STATUS_DATA {
    SYS_STATUS_DATA { battery_remaining: (ap.battery() * 100.0).round() as i8, voltage_battery: u16::MAX, current_battery: -1, ..Default::default() }
}

/// Why a position target was not taken (ArduPilot ignores it, or stops the vehicle).
pub fn target_from(pose: &ArenaPose, m: &SET_POSITION_TARGET_LOCAL_NED_DATA) -> Result<TrajectorySetpoint, String> {
    use PositionTargetTypemask as T;
    if m.coordinate_frame != MavFrame::MAV_FRAME_LOCAL_NED {
        return Err(format!("coordinate_frame {:?} is not MAV_FRAME_LOCAL_NED", m.coordinate_frame));
    }
    // ArduCopter (GCS_MAVLink_Copter.cpp, set_position_target_local_ned): a group is ignored
    // when any of its bits is set (`type_mask & POS_IGNORE`), so a partial group counts as
    // none of it.
    let group = |bits: [T; 3]| !bits.iter().any(|b| m.type_mask.contains(*b));
    let pos = group([T::POSITION_TARGET_TYPEMASK_X_IGNORE, T::POSITION_TARGET_TYPEMASK_Y_IGNORE, T::POSITION_TARGET_TYPEMASK_Z_IGNORE]);
    let vel = group([T::POSITION_TARGET_TYPEMASK_VX_IGNORE, T::POSITION_TARGET_TYPEMASK_VY_IGNORE, T::POSITION_TARGET_TYPEMASK_VZ_IGNORE]);
    if m.type_mask.contains(T::POSITION_TARGET_TYPEMASK_FORCE_SET) {
        return Err("force targets are not supported".into());
    }
    if !pos && !vel {
        return Err(format!("type_mask {:#06x} gives neither position nor velocity", m.type_mask.bits()));
    }
    let finite = |v: [f32; 3], what: &str| -> Result<Vector3<f64>, String> {
        if v.iter().all(|x| x.is_finite()) {
            Ok(Vector3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2])))
        } else {
            Err(format!("{what} {v:?} is not finite"))
        }
    };
    let p = if pos { Some(pose.map_of(&finite([m.x, m.y, m.z], "position")?)) } else { None };
    let v = if vel { Some(pose.rotate(&finite([m.vx, m.vy, m.vz], "velocity")?)) } else { None };
    let yaw = (!m.type_mask.contains(T::POSITION_TARGET_TYPEMASK_YAW_IGNORE) && m.yaw.is_finite()).then(|| pose.convert_yaw(f64::from(m.yaw)));
    Ok(TrajectorySetpoint { t: f64::from(m.time_boot_ms) * 1e-3, position: p.map_or([None; 3], |p| [Some(p.x), Some(p.y), Some(p.z)]), velocity: v.map_or([None; 3], |v| [Some(v.x), Some(v.y), Some(v.z)]), yaw })
}

/// A `COMMAND_LONG` as the autopilot takes it, or the result that refuses it.
pub fn command_from(m: &COMMAND_LONG_DATA) -> Result<AutopilotCommand, MavResult> {
    match m.command {
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => Ok(if m.param1 >= 0.5 { AutopilotCommand::Arm } else { AutopilotCommand::Disarm }),
        MavCmd::MAV_CMD_NAV_TAKEOFF => Ok(AutopilotCommand::Takeoff(Some(f64::from(m.param7)))),
        MavCmd::MAV_CMD_NAV_LAND => Ok(AutopilotCommand::SetMode(AutopilotMode::Land)),
        MavCmd::MAV_CMD_DO_SET_MODE if m.param1 as u32 & 1 == 1 => match m.param2 as u32 {
            copter_mode::GUIDED => Ok(AutopilotCommand::SetMode(AutopilotMode::Offboard)),
            // BRAKE holds where it stops; LOITER holds too (with centred sticks).
            copter_mode::BRAKE | copter_mode::LOITER => Ok(AutopilotCommand::SetMode(AutopilotMode::Hold)),
            copter_mode::LAND => Ok(AutopilotCommand::SetMode(AutopilotMode::Land)),
            copter_mode::STABILIZE => Ok(AutopilotCommand::SetMode(AutopilotMode::Idle)),
            _ => Err(MavResult::MAV_RESULT_UNSUPPORTED),
        },
        _ => Err(MavResult::MAV_RESULT_UNSUPPORTED),
    }
}

pub fn ack(command: MavCmd, r: &Result<(), Refusal>) -> COMMAND_ACK_DATA {
    let result = match r {
        Ok(()) => MavResult::MAV_RESULT_ACCEPTED,
        Err(Refusal::Unsupported(_)) => MavResult::MAV_RESULT_UNSUPPORTED,
        Err(Refusal::NoOffboardStream(_)) => MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
        Err(_) => MavResult::MAV_RESULT_DENIED,
    };
    COMMAND_ACK_DATA { command, result }
}

/// The autopilot's `HEARTBEAT`: a quadrotor, ArduPilot, its Copter mode, armed or not.
pub fn heartbeat(ap: &Autopilot) -> HEARTBEAT_DATA {
    let custom_mode = match ap.mode {
        AutopilotMode::Idle | AutopilotMode::Takeoff => copter_mode::STABILIZE,
        AutopilotMode::Hold => copter_mode::BRAKE,
        AutopilotMode::Land => copter_mode::LAND,
        AutopilotMode::Offboard => copter_mode::GUIDED,
    };
    let mut base_mode = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED;
    if ap.armed {
        base_mode |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    let system_status = if ap.armed { MavState::MAV_STATE_ACTIVE } else { MavState::MAV_STATE_STANDBY };
    HEARTBEAT_DATA { custom_mode, mavtype: MavType::MAV_TYPE_QUADROTOR, autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA, base_mode, system_status, mavlink_version: 3 }
}

pub fn extended_sys_state(ap: &Autopilot) -> EXTENDED_SYS_STATE_DATA {
    let landed_state = if ap.landed { MavLandedState::MAV_LANDED_STATE_ON_GROUND } else { MavLandedState::MAV_LANDED_STATE_IN_AIR };
    EXTENDED_SYS_STATE_DATA { landed_state, ..Default::default() }
}

/// `ATTITUDE` (roll, pitch, yaw of the FRD body in NED, rad) from an `ATTITUDE_QUATERNION`.
pub fn attitude_euler(q: &ATTITUDE_QUATERNION_DATA) -> ATTITUDE_DATA {
    let uq = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(f64::from(q.q1), f64::from(q.q2), f64::from(q.q3), f64::from(q.q4)));
    let (roll, pitch, yaw) = uq.euler_angles();
    ATTITUDE_DATA { time_boot_ms: q.time_boot_ms, roll: roll as f32, pitch: pitch as f32, yaw: yaw as f32, rollspeed: q.rollspeed, pitchspeed: q.pitchspeed, yawspeed: q.yawspeed }
}

/// `LOCAL_POSITION_NED` and `ATTITUDE_QUATERNION` of the simulated drone, stamped on the
/// autopilot's clock (booted `boot_ns` before the game).
/// `body`: the full attitude and body rates, where the vehicle model has them (else level
/// at its yaw, not turning).
pub fn vehicle_state(pose: &ArenaPose, s: &DroneState, body: Option<&sim_plant::BodyAttitude>, boot_ns: i64) -> (LOCAL_POSITION_NED_DATA, ATTITUDE_QUATERNION_DATA) {
    let p = f32s(&pose.ned_of(&s.pos));
    let v = f32s(&pose.rotate(&s.vel));
    let q = pose.convert_attitude(&body.map_or_else(|| UnitQuaternion::from_euler_angles(0.0, 0.0, s.yaw), |b| b.attitude)).coords;
    let r = body.map_or([0.0; 3], |b| f32s(&ArenaPose::convert_body(&b.rates)));
    let t = boot_ms(s.t + boot_ns as f64 * 1e-9);
    (
        LOCAL_POSITION_NED_DATA { time_boot_ms: t, x: p[0], y: p[1], z: p[2], vx: v[0], vy: v[1], vz: v[2] },
        ATTITUDE_QUATERNION_DATA { time_boot_ms: t, q1: q.w as f32, q2: q.x as f32, q3: q.y as f32, q4: q.z as f32, rollspeed: r[0], pitchspeed: r[1], yawspeed: r[2], ..Default::default() },
    )
}

/// ArduPilot's answer to a TIMESYNC request (`tc1` 0): its boot clock in ns as `tc1`, the
/// request's `ts1` mirrored (ArduPilot's GCS_Common.cpp, handle_timesync);
/// none to an answer.
pub fn timesync_answer(m: &TIMESYNC_DATA, boot_clock_ns: i64) -> Option<TIMESYNC_DATA> {
    (m.tc1 == 0).then_some(TIMESYNC_DATA { tc1: boot_clock_ns, ts1: m.ts1 })
}

#[cfg(test)]
mod tests {
    use super::*;
    use flight_supervisor::{StackCommand, VehicleMode};
    use mavlink_bridge::wire::{command_long, position_target, view_from};
    use PositionTargetTypemask as T;

    /// The planner's tracking setpoint (xy velocity, z position) becomes a whole velocity
    /// target: ArduPilot ignores a partial group whole. Worked by hand with the default pose (map
    /// = ENU): vx_map 1 -> east 1 (vy_ned), vy_map 2 -> north 2 (vx_ned); z error 0.5 m at
    /// gain 1.5 -> climb 0.75 m/s (vz_ned -0.75).
    /// The emulated ArduPilot reports a rigid body's full attitude and body rates, and the
    /// bridge's reading of them gives back the plant's own odometry of the body.
    #[test]
    fn a_tilted_turning_body_reads_back_through_the_bridge() {
        let pose = ArenaPose { origin_ned: [12.0, -7.5, 0.0], x_heading: 1.2 };
        let body = sim_plant::BodyAttitude { attitude: UnitQuaternion::from_euler_angles(-0.25, 0.15, -2.0), rates: nalgebra::Vector3::new(-0.2, 0.6, -0.1) };
        let s = DroneState { t: 3.0, pos: nalgebra::Vector3::new(4.0, 5.0, 1.5), vel: nalgebra::Vector3::new(-1.0, 0.5, 0.2), yaw: -2.0 };
        let (lp, att) = vehicle_state(&pose, &s, Some(&body), 7_000_000_000);
        let m = mavlink_bridge::wire::odometry_from_local(&pose, &lp, &att, 0).unwrap();
        let ours = crate::convert::odometry_msg_with_attitude(&s, &body.attitude, &body.rates);
        crate::test_support::assert_same_body_odometry(&m, &ours);
    }

    #[test]
    fn mixed_setpoints_become_whole_velocity_targets() {
        let pose = ArenaPose::default();
        let sp = TrajectorySetpoint { t: 1.24, position: [None, None, Some(1.5)], velocity: [Some(1.0), Some(2.0), None], yaw: None };
        let now = DroneState { t: 1.22, pos: Vector3::new(3.0, 3.0, 1.0), vel: Vector3::zeros(), yaw: 0.0 };
        let m = position_target(&pose, &sp, boot_ms(sp.t), Some(&now), 1.5, (1, 1));
        assert_eq!(m.time_boot_ms, 1240);
        assert_eq!(m.type_mask.bits(), 1 | 2 | 4 | 64 | 128 | 256 | 1024 | 2048, "position, accel, yaw and yaw rate ignored: {:#06x}", m.type_mask.bits());
        assert_eq!((m.vx, m.vy, m.vz), (2.0, 1.0, -0.75));
        let back = target_from(&pose, &m).unwrap();
        assert!(back.position.iter().all(Option::is_none));
        assert!((back.velocity[2].unwrap() - 0.75).abs() < 1e-6);
        // A whole position target (hold): position only, mask 3576 as ArduPilot documents it.
        let hold = TrajectorySetpoint::hold(2.0, Vector3::new(4.0, 5.0, 1.5));
        let m = position_target(&pose, &hold, boot_ms(hold.t), Some(&now), 1.5, (1, 1));
        assert_eq!(m.type_mask.bits(), 3576);
        assert_eq!((m.x, m.y, m.z), (5.0, 4.0, -1.5));
    }

    #[test]
    fn the_autopilot_ignores_partial_groups_and_refuses_other_frames() {
        let pose = ArenaPose::default();
        let mut m = position_target(&pose, &TrajectorySetpoint::hold(2.0, Vector3::new(4.0, 5.0, 1.5)), 2000, None, 1.5, (1, 1));
        // Position with z ignored, velocity given: ArduCopter takes it as a velocity target
        // (any ignore bit drops the whole position group).
        m.type_mask |= T::POSITION_TARGET_TYPEMASK_Z_IGNORE;
        m.type_mask.remove(T::POSITION_TARGET_TYPEMASK_VX_IGNORE | T::POSITION_TARGET_TYPEMASK_VY_IGNORE | T::POSITION_TARGET_TYPEMASK_VZ_IGNORE);
        (m.vx, m.vy, m.vz) = (0.5, 0.0, 0.0);
        let sp = target_from(&pose, &m).unwrap();
        assert_eq!(sp.position, [None; 3], "the partial position group is ignored whole");
        assert!(sp.velocity.iter().all(Option::is_some));
        // Position with z ignored and no velocity: nothing to fly.
        m.type_mask |= T::POSITION_TARGET_TYPEMASK_VX_IGNORE;
        assert!(target_from(&pose, &m).unwrap_err().contains("neither position nor velocity"));
        m.type_mask.remove(T::POSITION_TARGET_TYPEMASK_Z_IGNORE);
        m.type_mask |= T::POSITION_TARGET_TYPEMASK_VY_IGNORE | T::POSITION_TARGET_TYPEMASK_VZ_IGNORE;
        m.coordinate_frame = MavFrame::MAV_FRAME_GLOBAL;
        assert!(target_from(&pose, &m).is_err());
    }

    /// ArduCopter streams nothing it was not asked for; an interval or a group rate starts a
    /// message, worked by hand at 50 Hz steps (20 ms).
    #[test]
    #[allow(deprecated)]
    fn the_emulated_ardupilot_streams_only_what_was_asked_for() {
        use mavlink::dialects::common::MavDataStream;
        const MS: i64 = 1_000_000;
        let mut s = Streams::default();
        assert!(s.due(0).is_empty(), "nothing unrequested");
        // LOCAL_POSITION_NED every 100 ms, asked while step 0 waited: step 0 is sent again
        // with it, then steps 100 ms, 200 ms, ... carry it.
        assert_eq!(s.set_interval(32.0, 100_000.0, 0.0, 0), MavResult::MAV_RESULT_ACCEPTED);
        assert_eq!(s.due(0), [ids::LOCAL_POSITION_NED]);
        assert_eq!(s.due(0), [ids::LOCAL_POSITION_NED], "a re-sent step sends its streams again");
        let on: Vec<i64> = (1..=10).map(|k| k * 20 * MS).filter(|&t| !s.due(t).is_empty()).collect();
        assert_eq!(on, [100 * MS, 200 * MS]);
        // The groups: ALL starts SYS_STATUS, ATTITUDE and LOCAL_POSITION_NED at its rate, never
        // ATTITUDE_QUATERNION or EXTENDED_SYS_STATE; the interval set above overrides the group.
        let all = MavStreamRequest { req_message_rate: 2, target_system: 1, target_component: 1, req_stream_id: MavDataStream::MAV_DATA_STREAM_ALL, start_stop: 1 };
        s.request_stream(&all, 220 * MS);
        assert_eq!((s.interval_ns(ids::ATTITUDE), s.interval_ns(ids::SYS_STATUS)), (Some(500 * MS), Some(500 * MS)));
        assert_eq!((s.interval_ns(ids::ATTITUDE_QUATERNION), s.interval_ns(ids::EXTENDED_SYS_STATE)), (None, None));
        assert_eq!(s.interval_ns(ids::LOCAL_POSITION_NED), Some(100 * MS));
        assert_eq!(s.due(220 * MS), [ids::SYS_STATUS, ids::ATTITUDE], "the group's messages start at once");
        // 0 puts it back to its group's rate; -1 stops it whatever the group.
        assert_eq!(s.set_interval(32.0, 0.0, 0.0, 240 * MS), MavResult::MAV_RESULT_ACCEPTED);
        assert_eq!(s.interval_ns(ids::LOCAL_POSITION_NED), Some(500 * MS));
        assert_eq!(s.set_interval(30.0, -1.0, 0.0, 240 * MS), MavResult::MAV_RESULT_ACCEPTED);
        assert_eq!(s.interval_ns(ids::ATTITUDE), None);
        // Only an interval starts the ungrouped ones.
        assert_eq!(s.set_interval(31.0, 20_000.0, 0.0, 260 * MS), MavResult::MAV_RESULT_ACCEPTED);
        assert!(s.due(260 * MS).contains(&ids::ATTITUDE_QUATERNION));
        // Refused as ArduPilot refuses them: a message it cannot send (GLOBAL_POSITION_INT is
        // not emulated), an interval below -1, param3 set.
        for (id, us, p3) in [(33.0, 20_000.0, 0.0), (32.0, -2.0, 0.0), (32.0, 20_000.0, 1.0)] {
            assert_eq!(s.set_interval(id, us, p3, 280 * MS), MavResult::MAV_RESULT_DENIED, "{id} {us} {p3}");
        }
        // A group stopped: its messages stop unless an interval holds them.
        let stop = MavStreamRequest { start_stop: 0, ..all };
        s.request_stream(&stop, 300 * MS);
        assert_eq!((s.interval_ns(ids::SYS_STATUS), s.interval_ns(ids::LOCAL_POSITION_NED), s.interval_ns(ids::ATTITUDE_QUATERNION)), (None, None, Some(20 * MS)));
    }

    /// ArduPilot's routing, by hand: system 2 takes broadcasts and what is addressed to it
    /// (to any component it routes to no one else), not what is addressed to system 1.
    #[test]
    fn the_emulated_ardupilot_takes_what_is_addressed_to_it() {
        let to = |s: u8, c: u8| MavMessage::COMMAND_LONG(MavCommand { target_system: s, target_component: c, ..command_long(StackCommand::Arm, (s, c)) });
        assert!(addressed_to(&to(2, 1), 2) && addressed_to(&to(2, 0), 2) && addressed_to(&to(0, 0), 2) && addressed_to(&to(0, 7), 2));
        assert!(addressed_to(&to(2, 154), 2), "a component it routes to no one else: handled itself");
        assert!(!addressed_to(&to(1, 1), 2), "another vehicle's command");
        let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA::default());
        assert!(addressed_to(&hb, 2), "a message without a target is for everyone");
    }

    #[test]
    fn commands_map_to_copter_modes() {
        let c = command_long(StackCommand::Offboard, (1, 1));
        assert_eq!((c.command, c.param1, c.param2), (MavCmd::MAV_CMD_DO_SET_MODE, 1.0, 4.0));
        assert_eq!(command_from(&c), Ok(AutopilotCommand::SetMode(AutopilotMode::Offboard)));
        let t = command_long(StackCommand::Takeoff(1.6), (1, 1));
        assert_eq!(command_from(&t), Ok(AutopilotCommand::Takeoff(Some(1.6f32 as f64))));
        assert_eq!(command_from(&command_long(StackCommand::Land, (1, 1))), Ok(AutopilotCommand::SetMode(AutopilotMode::Land)));
        // The hold is BRAKE (17 in ArduCopter's mode.h), which reads no sticks.
        let h = command_long(StackCommand::Hold, (1, 1));
        assert_eq!((h.command, h.param2), (MavCmd::MAV_CMD_DO_SET_MODE, 17.0));
        assert_eq!(command_from(&h), Ok(AutopilotCommand::SetMode(AutopilotMode::Hold)));
        for mode in [copter_mode::BRAKE, copter_mode::LOITER] {
            let hb = HEARTBEAT_DATA { custom_mode: mode, base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED, ..Default::default() };
            let v = view_from(&hb, 3.0);
            assert!(v.armed && v.mode == VehicleMode::Hold, "mode {mode}");
        }
    }
}
