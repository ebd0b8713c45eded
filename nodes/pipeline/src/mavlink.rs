//! The autopilot's side of the MAVLink wire, as the ArduPilot-like plant
//! (`sim_plant interface:=mavlink`) speaks it: position targets and commands read as
//! ArduPilot Copter reads them, heartbeats, state and acks written as it writes them.
//! Written apart from the node set's side (`mavlink_bridge::wire`), whose messages and
//! transport it shares, so each side checks the other.

use game_model::{DroneState, TrajectorySetpoint};
use mavlink::dialects::common::{
    MavAutopilot, MavCmd, MavFrame, MavLandedState, MavModeFlag, MavResult, MavState, MavType, PositionTargetTypemask, ATTITUDE_QUATERNION_DATA, COMMAND_ACK_DATA, COMMAND_LONG_DATA, EXTENDED_SYS_STATE_DATA, HEARTBEAT_DATA, LOCAL_POSITION_NED_DATA,
    SET_POSITION_TARGET_LOCAL_NED_DATA, SYS_STATUS_DATA,
};
use nalgebra::{UnitQuaternion, Vector3};
use node_kit::frames::ArenaPose;
use sim_plant::{Autopilot, AutopilotCommand, AutopilotMode, Refusal};

pub use mavlink_bridge::wire::{boot_ms, copter_mode, f32s, Link, MavCommand, MavHeader, MavMessage, MavTarget, FORCE_MAGIC};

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
    let group = |bits: [T; 3], what: &str| -> Result<bool, String> {
        let ignored = bits.iter().filter(|b| m.type_mask.contains(**b)).count();
        match ignored {
            0 => Ok(true),
            3 => Ok(false),
            _ => Err(format!("type_mask {:#06x} gives {what} for some axes only", m.type_mask.bits())),
        }
    };
    let pos = group([T::POSITION_TARGET_TYPEMASK_X_IGNORE, T::POSITION_TARGET_TYPEMASK_Y_IGNORE, T::POSITION_TARGET_TYPEMASK_Z_IGNORE], "position")?;
    let vel = group([T::POSITION_TARGET_TYPEMASK_VX_IGNORE, T::POSITION_TARGET_TYPEMASK_VY_IGNORE, T::POSITION_TARGET_TYPEMASK_VZ_IGNORE], "velocity")?;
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
            copter_mode::LOITER => Ok(AutopilotCommand::SetMode(AutopilotMode::Hold)),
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
        AutopilotMode::Hold => copter_mode::LOITER,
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

/// `LOCAL_POSITION_NED` and `ATTITUDE_QUATERNION` of the simulated drone.
pub fn vehicle_state(pose: &ArenaPose, s: &DroneState) -> (LOCAL_POSITION_NED_DATA, ATTITUDE_QUATERNION_DATA) {
    let p = f32s(&pose.ned_of(&s.pos));
    let v = f32s(&pose.rotate(&s.vel));
    let q = pose.convert_attitude(&UnitQuaternion::from_euler_angles(0.0, 0.0, s.yaw)).coords;
    let t = boot_ms(s.t);
    (
        LOCAL_POSITION_NED_DATA { time_boot_ms: t, x: p[0], y: p[1], z: p[2], vx: v[0], vy: v[1], vz: v[2] },
        ATTITUDE_QUATERNION_DATA { time_boot_ms: t, q1: q.w as f32, q2: q.x as f32, q3: q.y as f32, q4: q.z as f32, rollspeed: 0.0, pitchspeed: 0.0, yawspeed: 0.0, ..Default::default() },
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use flight_supervisor::{StackCommand, VehicleMode};
    use mavlink_bridge::wire::{command_long, position_target, view_from};
    use PositionTargetTypemask as T;

    /// The planner's tracking setpoint (xy velocity, z position) becomes a whole velocity
    /// target: ArduPilot takes no partial groups. Worked by hand with the default pose (map
    /// = ENU): vx_map 1 -> east 1 (vy_ned), vy_map 2 -> north 2 (vx_ned); z error 0.5 m at
    /// gain 1.5 -> climb 0.75 m/s (vz_ned -0.75).
    #[test]
    fn mixed_setpoints_become_whole_velocity_targets() {
        let pose = ArenaPose::default();
        let sp = TrajectorySetpoint { t: 1.24, position: [None, None, Some(1.5)], velocity: [Some(1.0), Some(2.0), None], yaw: None };
        let now = DroneState { t: 1.22, pos: Vector3::new(3.0, 3.0, 1.0), vel: Vector3::zeros(), yaw: 0.0 };
        let m = position_target(&pose, &sp, Some(&now), 1.5);
        assert_eq!(m.time_boot_ms, 1240);
        assert_eq!(m.type_mask.bits(), 1 | 2 | 4 | 64 | 128 | 256 | 1024 | 2048, "position, accel, yaw and yaw rate ignored: {:#06x}", m.type_mask.bits());
        assert_eq!((m.vx, m.vy, m.vz), (2.0, 1.0, -0.75));
        let back = target_from(&pose, &m).unwrap();
        assert!(back.position.iter().all(Option::is_none));
        assert!((back.velocity[2].unwrap() - 0.75).abs() < 1e-6);
        // A whole position target (hold): position only, mask 3576 as ArduPilot documents it.
        let hold = TrajectorySetpoint::hold(2.0, Vector3::new(4.0, 5.0, 1.5));
        let m = position_target(&pose, &hold, Some(&now), 1.5);
        assert_eq!(m.type_mask.bits(), 3576);
        assert_eq!((m.x, m.y, m.z), (5.0, 4.0, -1.5));
    }

    #[test]
    fn the_autopilot_refuses_partial_groups_and_other_frames() {
        let pose = ArenaPose::default();
        let mut m = position_target(&pose, &TrajectorySetpoint::hold(2.0, Vector3::new(4.0, 5.0, 1.5)), None, 1.5);
        m.type_mask |= T::POSITION_TARGET_TYPEMASK_Z_IGNORE;
        assert!(target_from(&pose, &m).unwrap_err().contains("some axes only"));
        m.type_mask.remove(T::POSITION_TARGET_TYPEMASK_Z_IGNORE);
        m.coordinate_frame = MavFrame::MAV_FRAME_GLOBAL;
        assert!(target_from(&pose, &m).is_err());
    }

    #[test]
    fn commands_map_to_copter_modes() {
        let c = command_long(StackCommand::Offboard);
        assert_eq!((c.command, c.param1, c.param2), (MavCmd::MAV_CMD_DO_SET_MODE, 1.0, 4.0));
        assert_eq!(command_from(&c), Ok(AutopilotCommand::SetMode(AutopilotMode::Offboard)));
        let t = command_long(StackCommand::Takeoff(1.6));
        assert_eq!(command_from(&t), Ok(AutopilotCommand::Takeoff(Some(1.6f32 as f64))));
        assert_eq!(command_from(&command_long(StackCommand::Land)), Ok(AutopilotCommand::SetMode(AutopilotMode::Land)));
        let hb = HEARTBEAT_DATA { custom_mode: copter_mode::LOITER, base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED, ..Default::default() };
        let v = view_from(&hb, 3.0);
        assert!(v.armed && v.mode == VehicleMode::Hold);
    }
}
