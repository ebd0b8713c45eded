//! PX4's side of the uXRCE-DDS wire, as the PX4-like plant (`sim_plant interface:=px4`)
//! speaks it: setpoints and commands read as PX4 reads them, odometry and status written as
//! PX4 writes them. Written apart from the node set's side (`px4_bridge::wire`), whose
//! conventions it shares, so each side checks the other.

use game_model::{DroneState, TrajectorySetpoint};
use nalgebra::UnitQuaternion;
use node_kit::convert::ConvertError;
use node_kit::frames::ArenaPose;
use shepherd_msgs::px4_msgs::msg as px4;
use sim_plant::{Autopilot, AutopilotCommand, AutopilotMode};

pub use px4_bridge::wire::{f32s, f64s, micros, micros_to_nanos, seconds_of, Px4Version, AUTO_LAND, AUTO_LOITER, AUTO_TAKEOFF, MAIN_MODE_AUTO, MAIN_MODE_OFFBOARD};

/// The ack result for an autopilot's answer.
pub fn ack_result(r: &Result<(), sim_plant::Refusal>) -> u8 {
    match r {
        Ok(()) => px4::VehicleCommandAck::VEHICLE_CMD_RESULT_ACCEPTED,
        Err(sim_plant::Refusal::Unsupported(_)) => px4::VehicleCommandAck::VEHICLE_CMD_RESULT_UNSUPPORTED,
        Err(sim_plant::Refusal::NoOffboardStream(_)) => px4::VehicleCommandAck::VEHICLE_CMD_RESULT_TEMPORARILY_REJECTED,
        Err(_) => px4::VehicleCommandAck::VEHICLE_CMD_RESULT_DENIED,
    }
}

/// PX4's `battery_status` of the emulated autopilot.
pub fn battery_status(t: f64, ap: &Autopilot) -> px4::BatteryStatus {
    px4::BatteryStatus { timestamp: micros(t), connected: true, remaining: ap.battery() as f32, time_remaining_s: f32::NAN, temperature: f32::NAN, id: 1, ..Default::default() }
}

/// A `map` setpoint from PX4's trajectory setpoint (NaN: not controlled; an infinite field
/// is refused).
pub fn setpoint_from(pose: &ArenaPose, m: &px4::TrajectorySetpoint) -> Result<TrajectorySetpoint, ConvertError> {
    const M: &str = "px4_msgs/TrajectorySetpoint";
    for (name, v) in [("position", &m.position), ("velocity", &m.velocity)] {
        if let Some(i) = v.iter().position(|x| x.is_infinite()) {
            return Err(ConvertError::NonFinite { msg: M, field: format!("{name}[{i}]"), value: f64::from(v[i]) });
        }
    }
    let back = |v: &[f32; 3], point: bool| -> [Option<f64>; 3] {
        let full = f64s(&v.map(|x| if x.is_nan() { 0.0 } else { x }));
        let r = if point { pose.map_of(&full) } else { pose.rotate(&full) };
        let xy = v[0].is_finite() && v[1].is_finite();
        [xy.then_some(r.x), xy.then_some(r.y), v[2].is_finite().then_some(r.z)]
    };
    let yaw = m.yaw.is_finite().then(|| pose.convert_yaw(f64::from(m.yaw)));
    Ok(TrajectorySetpoint { t: seconds_of(m.timestamp), position: back(&m.position, true), velocity: back(&m.velocity, false), yaw })
}

/// A PX4 vehicle command as the autopilot takes it; an unsupported one gives the ack result.
pub fn command_from(m: &px4::VehicleCommand, home_amsl: f64) -> Result<AutopilotCommand, u8> {
    let c = |id: u16| u32::from(id);
    match m.command {
        x if x == c(px4::VehicleCommand::VEHICLE_CMD_COMPONENT_ARM_DISARM) => Ok(if m.param1 >= 0.5 { AutopilotCommand::Arm } else { AutopilotCommand::Disarm }),
        x if x == c(px4::VehicleCommand::VEHICLE_CMD_NAV_TAKEOFF) => Ok(AutopilotCommand::Takeoff(m.param7.is_finite().then(|| f64::from(m.param7) - home_amsl))),
        x if x == c(px4::VehicleCommand::VEHICLE_CMD_NAV_LAND) => Ok(AutopilotCommand::SetMode(AutopilotMode::Land)),
        x if x == c(px4::VehicleCommand::VEHICLE_CMD_DO_SET_MODE) => match (m.param2, m.param3) {
            (p, _) if p == MAIN_MODE_OFFBOARD => Ok(AutopilotCommand::SetMode(AutopilotMode::Offboard)),
            (p, s) if p == MAIN_MODE_AUTO && s == AUTO_LOITER => Ok(AutopilotCommand::SetMode(AutopilotMode::Hold)),
            (p, s) if p == MAIN_MODE_AUTO && s == AUTO_LAND => Ok(AutopilotCommand::SetMode(AutopilotMode::Land)),
            (p, s) if p == MAIN_MODE_AUTO && s == AUTO_TAKEOFF => Ok(AutopilotCommand::Takeoff(None)),
            _ => Err(px4::VehicleCommandAck::VEHICLE_CMD_RESULT_UNSUPPORTED),
        },
        _ => Err(px4::VehicleCommandAck::VEHICLE_CMD_RESULT_UNSUPPORTED),
    }
}

/// PX4's `vehicle_odometry` of the simulated drone: NED position and velocity, the FRD
/// body's attitude (w first), stamped with the game time.
/// `body`: the full attitude and body rates, where the vehicle model has them (else level
/// at its yaw, not turning).
pub fn vehicle_odometry(pose: &ArenaPose, s: &DroneState, body: Option<&sim_plant::BodyAttitude>) -> px4::VehicleOdometry {
    let att = pose.convert_attitude(&body.map_or_else(|| UnitQuaternion::from_euler_angles(0.0, 0.0, s.yaw), |b| b.attitude));
    let rates = body.map_or([0.0; 3], |b| f32s(&ArenaPose::convert_body(&b.rates)));
    let c = att.coords;
    px4::VehicleOdometry {
        timestamp: micros(s.t),
        timestamp_sample: micros(s.t),
        pose_frame: px4::VehicleOdometry::POSE_FRAME_NED,
        position: f32s(&pose.ned_of(&s.pos)),
        q: [c.w as f32, c.x as f32, c.y as f32, c.z as f32],
        velocity_frame: px4::VehicleOdometry::VELOCITY_FRAME_NED,
        velocity: f32s(&pose.rotate(&s.vel)),
        angular_velocity: rates,
        position_variance: [1e-4; 3],
        orientation_variance: [1e-4; 3],
        velocity_variance: [1e-3; 3],
        reset_counter: 0,
        quality: 100,
    }
}

/// PX4's `vehicle_status` of the emulated autopilot.
/// `system_id`: the emulated PX4's MAV_SYS_ID (its component is 1, the autopilot).
pub fn vehicle_status(t: f64, ap: &Autopilot, system_id: u8) -> px4::VehicleStatus {
    let nav_state = match ap.mode {
        AutopilotMode::Idle => px4::VehicleStatus::NAVIGATION_STATE_POSCTL,
        AutopilotMode::Hold => px4::VehicleStatus::NAVIGATION_STATE_AUTO_LOITER,
        AutopilotMode::Takeoff => px4::VehicleStatus::NAVIGATION_STATE_AUTO_TAKEOFF,
        AutopilotMode::Land => px4::VehicleStatus::NAVIGATION_STATE_AUTO_LAND,
        AutopilotMode::Offboard => px4::VehicleStatus::NAVIGATION_STATE_OFFBOARD,
    };
    px4::VehicleStatus {
        timestamp: micros(t),
        arming_state: if ap.armed { px4::VehicleStatus::ARMING_STATE_ARMED } else { px4::VehicleStatus::ARMING_STATE_DISARMED },
        nav_state,
        nav_state_user_intention: nav_state,
        vehicle_type: px4::VehicleStatus::VEHICLE_TYPE_ROTARY_WING,
        failsafe: ap.failsafe,
        system_id,
        component_id: 1,
        pre_flight_checks_pass: true,
        ..Default::default()
    }
}

/// PX4's land detector as it publishes it (`vehicle_land_detected`): landed, and the stages
/// before it (maybe landed, ground contact) with it.
pub fn land_detected(t: f64, ap: &Autopilot) -> px4::VehicleLandDetected {
    px4::VehicleLandDetected { timestamp: micros(t), landed: ap.landed, maybe_landed: ap.landed, ground_contact: ap.landed, at_rest: ap.landed, ..Default::default() }
}

/// Whether PX4 (MAV_SYS_ID `system_id`) takes a vehicle command: one addressed to its system
/// or to all (`target_system` 0); it ignores, and does not answer, one for another vehicle.
pub fn for_this_vehicle(m: &px4::VehicleCommand, system_id: u8) -> bool {
    m.target_system == 0 || m.target_system == system_id
}

pub fn command_ack(t: f64, m: &px4::VehicleCommand, result: u8) -> px4::VehicleCommandAck {
    px4::VehicleCommandAck { timestamp: micros(t), command: m.command, result, target_system: m.source_system, target_component: m.source_component, from_external: false, ..Default::default() }
}

#[cfg(test)]
mod tests {
    use super::*;
    use flight_supervisor::StackCommand;
    use px4_bridge::wire::{offboard_control_mode, trajectory_setpoint, vehicle_command};

    /// Worked by hand with the arena's x axis east and its corner at NED (0, 0, 0): a point
    /// 3 m along x, 4 m along y, 1.5 m up is 4 m north, 3 m east, 1.5 m up (d = -1.5).
    #[test]
    fn setpoints_go_to_ned_and_back() {
        let pose = ArenaPose::default();
        let sp = TrajectorySetpoint { t: 2.5, position: [Some(3.0), Some(4.0), Some(1.5)], velocity: [None, None, Some(-0.3)], yaw: Some(0.0) };
        let m = trajectory_setpoint(&pose, &sp);
        assert_eq!(m.timestamp, 2_500_000);
        assert_eq!(m.position, [4.0, 3.0, -1.5]);
        assert!(m.velocity[0].is_nan() && m.velocity[1].is_nan() && m.velocity[2] == 0.3, "{:?}", m.velocity);
        assert!((m.yaw - std::f32::consts::FRAC_PI_2).abs() < 1e-6, "ENU yaw 0 is heading east");
        assert!(m.acceleration.iter().chain(&m.jerk).all(|x| x.is_nan()) && m.yawspeed.is_nan());
        let ocm = offboard_control_mode(2.5, Some(&m));
        assert!(ocm.position && ocm.velocity && !ocm.acceleration && !ocm.attitude);
        let back = setpoint_from(&pose, &m).unwrap();
        for (got, want) in back.position.iter().zip([3.0, 4.0, 1.5]) {
            assert!((got.unwrap() - want).abs() < 1e-6, "{:?}", back.position);
        }
        assert!((back.velocity[2].unwrap() + 0.3).abs() < 1e-6 && back.velocity[0].is_none());
        let mut inf = m.clone();
        inf.velocity[1] = f32::INFINITY;
        assert!(setpoint_from(&pose, &inf).unwrap_err().to_string().contains("velocity[1]"));
    }

    /// PX4 instance 1 (MAV_SYS_ID 2) takes commands for system 2 or for all, not system 1's.
    /// The emulated PX4 reports a rigid body's full attitude and body rates, and the bridge's
    /// reading of them gives back the plant's own odometry of the body (ENU/FLU), through an
    /// arena pose that turns and shifts every axis.
    #[test]
    fn a_tilted_turning_body_reads_back_through_the_bridge() {
        let pose = ArenaPose { origin_ned: [12.0, -7.5, 0.0], x_heading: 1.2 };
        let body = sim_plant::BodyAttitude { attitude: UnitQuaternion::from_euler_angles(0.2, -0.3, 0.7), rates: nalgebra::Vector3::new(0.5, -0.4, 0.3) };
        let s = DroneState { t: 3.0, pos: nalgebra::Vector3::new(4.0, 5.0, 1.5), vel: nalgebra::Vector3::new(1.0, -0.5, 0.2), yaw: 0.7 };
        let m = px4_bridge::wire::odometry_from(&pose, &vehicle_odometry(&pose, &s, Some(&body))).unwrap();
        let ours = crate::convert::odometry_msg_with_attitude(&s, &body.attitude, &body.rates);
        crate::test_support::assert_same_body_odometry(&m, &ours);
    }

    #[test]
    fn px4_takes_only_commands_for_its_system_or_for_all() {
        let to = |s: u8| vehicle_command(1.0, StackCommand::Arm, (s, 1));
        assert!(for_this_vehicle(&to(2), 2) && for_this_vehicle(&to(0), 2));
        assert!(!for_this_vehicle(&to(1), 2));
    }

    #[test]
    fn commands_round_trip_through_the_autopilot_reading() {
        for cmd in [StackCommand::Arm, StackCommand::Disarm, StackCommand::Takeoff(1.5), StackCommand::Offboard, StackCommand::Hold, StackCommand::Land] {
            let m = vehicle_command(1.0, cmd, (1, 1));
            let want = match cmd {
                StackCommand::Arm => AutopilotCommand::Arm,
                StackCommand::Disarm => AutopilotCommand::Disarm,
                StackCommand::Takeoff(_) => AutopilotCommand::Takeoff(None),
                StackCommand::Offboard => AutopilotCommand::SetMode(AutopilotMode::Offboard),
                StackCommand::Hold => AutopilotCommand::SetMode(AutopilotMode::Hold),
                StackCommand::Land => AutopilotCommand::SetMode(AutopilotMode::Land),
            };
            assert_eq!(command_from(&m, 0.0), Ok(want), "{cmd:?}");
        }
        let odd = px4::VehicleCommand { command: 31_000, ..Default::default() };
        assert_eq!(command_from(&odd, 0.0), Err(px4::VehicleCommandAck::VEHICLE_CMD_RESULT_UNSUPPORTED));
    }
}
