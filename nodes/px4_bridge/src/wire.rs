//! The PX4 wire, uXRCE-DDS (px4_msgs, the v1.16 layouts vendored in `msgs/upstream/px4_msgs`):
//! PX4's conventions and the node set's side of the conversions (what `px4_bridge` sends
//! and reads). PX4's own side (the PX4-like plant's) is written apart, in `sim_plant`'s
//! node (`pipeline::px4`), so each side checks the other.
//!
//! PX4's conventions (<https://docs.px4.io/main/en/ros2/user_guide.html>): local NED world
//! frame, FRD body, quaternions w first, timestamps in microseconds (on the agent's clock
//! when uXRCE-DDS time sync is on, PX4's default), NaN for a setpoint field not controlled.

use flight_supervisor::{StackCommand, VehicleMode, VehicleView};
use node_kit::frames::{ArenaPose, NedOdometry};
use game_model::TrajectorySetpoint;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use shepherd_msgs::nav_msgs::msg::Odometry;
use shepherd_msgs::px4_msgs::msg as px4;
use shepherd_msgs::px4_msgs_1_18::msg as px4_1_18;

use node_kit::convert::ConvertError;

/// PX4's custom main mode numbers (px4_custom_mode.h), as `VEHICLE_CMD_DO_SET_MODE` param2.
pub const MAIN_MODE_AUTO: f32 = 4.0;
pub const MAIN_MODE_OFFBOARD: f32 = 6.0;
/// AUTO sub-modes, as param3.
pub const AUTO_TAKEOFF: f32 = 2.0;
pub const AUTO_LOITER: f32 = 3.0;
pub const AUTO_LAND: f32 = 6.0;

/// Which PX4 release is on the other side: it decides the topic names and layouts. PX4
/// publishes a message whose `MESSAGE_VERSION` is N > 0 as `<topic>_vN`
/// (PX4/px4_msgs, `release/1.16` .. `release/1.18`, msgs/upstream/README.md):
///
/// | release | status | battery | command ack |
/// |---|---|---|---|
/// | 1.15 | `vehicle_status` (1.16 layout read as a prefix) | not read (another layout) | `vehicle_command_ack` |
/// | 1.16 | `vehicle_status_v1` | `battery_status` (v0) | `vehicle_command_ack` |
/// | 1.17 | `vehicle_status_v1` (same fields) | `battery_status_v1` | `vehicle_command_ack` |
/// | 1.18 | `vehicle_status_v4` | `battery_status_v1` | `vehicle_command_ack_v1` (same fields) |
///
/// Written `v1.15` .. `v1.18` (a string, so that `-p px4_version:=v1.18` needs no quoting).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Px4Version {
    #[serde(rename = "v1.15")]
    V1_15,
    #[serde(rename = "v1.16")]
    V1_16,
    #[serde(rename = "v1.17")]
    V1_17,
    #[serde(rename = "v1.18")]
    V1_18,
}

/// Copies the fields two layouts of a message share (same names, same types), leaving the
/// fields only the target has at their defaults.
macro_rules! carry {
    ($m:expr => $to:path { $($f:ident),* $(,)? }) => {{
        let m = $m;
        $to { $($f: m.$f.clone()),*, ..Default::default() }
    }}
}

/// The fields 1.16's `vehicle_status` (v1) and 1.18's (v4) share: every one but 1.16's
/// `failure_detector_status` (1.18 adds `nav_state_display`, `accepts_offboard_setpoints`
/// and `traffic_avoidance_system_present`, and moves the fields after `executor_in_charge`).
macro_rules! status_fields {
    ($m:expr => $to:path) => {
        carry!($m => $to { armed_time, arming_state, calibration_enabled, can_set_nav_states_mask, component_id, executor_in_charge, failsafe, failsafe_and_user_took_over, failsafe_defer_state, gcs_connection_lost, gcs_connection_lost_counter, high_latency_data_link_lost, hil_state, in_transition_mode, in_transition_to_fw, is_vtol, is_vtol_tailsitter, latest_arming_reason, latest_disarming_reason, nav_state, nav_state_timestamp, nav_state_user_intention, open_drone_id_system_healthy, open_drone_id_system_present, parachute_system_healthy, parachute_system_present, power_input_valid, pre_flight_checks_pass, rc_calibration_in_progress, safety_button_available, safety_off, system_id, system_type, takeoff_time, timestamp, usb_connected, valid_nav_states_mask, vehicle_type })
    };
}

/// The fields 1.16's `battery_status` (v0) and 1.17/1.18's (v1) share: all but
/// `serial_number`, which v1 dropped (and it moved `faults`).
macro_rules! battery_fields {
    ($m:expr => $to:path) => {
        carry!($m => $to { average_time_to_empty, capacity, cell_count, connected, current_a, current_average_a, cycle_count, discharged_mah, estimation_covariance_norm, faults, full_charge_capacity_wh, id, interface_error, internal_resistance_estimate, is_powering_off, is_required, manufacture_date, max_cell_voltage_delta, max_error, nominal_voltage, ocv_estimate, ocv_estimate_filtered, over_discharge_count, prediction_error, priority, remaining, remaining_capacity_wh, scale, source, state_of_health, temperature, time_remaining_s, timestamp, volt_based_soc_estimate, voltage_cell_v, voltage_prediction, voltage_v, warning })
    };
}

/// 1.18's `vehicle_status` (v4) as the 1.16 layout the bridge reads.
pub fn status_from_v4(m: &px4_1_18::VehicleStatus) -> px4::VehicleStatus {
    status_fields!(m => px4::VehicleStatus)
}

/// A status in 1.18's layout (v4), as PX4 1.18 publishes it.
pub fn status_to_v4(m: &px4::VehicleStatus) -> px4_1_18::VehicleStatus {
    status_fields!(m => px4_1_18::VehicleStatus)
}

/// 1.17/1.18's `battery_status` (v1) as the 1.16 layout the bridge reads.
pub fn battery_from_v1(m: &px4_1_18::BatteryStatus) -> px4::BatteryStatus {
    battery_fields!(m => px4::BatteryStatus)
}

/// A battery status in 1.17/1.18's layout (v1).
pub fn battery_to_v1(m: &px4::BatteryStatus) -> px4_1_18::BatteryStatus {
    battery_fields!(m => px4_1_18::BatteryStatus)
}

/// 1.18's `vehicle_command_ack` (v1: the same fields, one more result constant).
pub fn ack_from_v1(m: &px4_1_18::VehicleCommandAck) -> px4::VehicleCommandAck {
    carry!(m => px4::VehicleCommandAck { command, from_external, result, result_param1, result_param2, target_component, target_system, timestamp })
}

/// An ack as PX4 1.18 publishes it (v1).
pub fn ack_to_v1(m: &px4::VehicleCommandAck) -> px4_1_18::VehicleCommandAck {
    carry!(m => px4_1_18::VehicleCommandAck { command, from_external, result, result_param1, result_param2, target_component, target_system, timestamp })
}

/// Game seconds as PX4 microseconds (0 for times before the epoch).
pub fn micros(t: f64) -> u64 {
    (t * 1e6).round().max(0.0) as u64
}

pub fn seconds_of(us: u64) -> f64 {
    us as f64 * 1e-6
}

/// A PX4 stamp (us) as game nanoseconds, the lockstep key.
pub fn micros_to_nanos(us: u64) -> i64 {
    i64::try_from(us).unwrap_or(i64::MAX / 1000).saturating_mul(1000)
}

/// A vector as PX4's float32 triple.
pub fn f32s(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

/// PX4's float32 triple as a vector.
pub fn f64s(v: &[f32; 3]) -> Vector3<f64> {
    Vector3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2]))
}

/// A `map` setpoint's axes in NED. An axis pair that mixes controlled and free components
/// cannot be rotated: x and y go together (NaN unless both are set), z on its own.
fn axes_ned(pose: &ArenaPose, v: [Option<f64>; 3], point: bool) -> [f32; 3] {
    let full = Vector3::new(v[0].unwrap_or(0.0), v[1].unwrap_or(0.0), v[2].unwrap_or(0.0));
    let r = if point { pose.ned_of(&full) } else { pose.rotate(&full) };
    let xy = v[0].is_some() && v[1].is_some();
    [if xy { r.x as f32 } else { f32::NAN }, if xy { r.y as f32 } else { f32::NAN }, if v[2].is_some() { r.z as f32 } else { f32::NAN }]
}

/// `/fmu/in/trajectory_setpoint` for a `map` setpoint (NaN where not controlled).
pub fn trajectory_setpoint(pose: &ArenaPose, sp: &TrajectorySetpoint) -> px4::TrajectorySetpoint {
    px4::TrajectorySetpoint {
        timestamp: micros(sp.t),
        position: axes_ned(pose, sp.position, true),
        velocity: axes_ned(pose, sp.velocity, false),
        acceleration: [f32::NAN; 3],
        jerk: [f32::NAN; 3],
        yaw: sp.yaw.map_or(f32::NAN, |y| pose.convert_yaw(y) as f32),
        yawspeed: f32::NAN,
    }
}

/// `/fmu/in/offboard_control_mode`: position and/or velocity control, as the setpoint has
/// them (position only when there is none yet).
pub fn offboard_control_mode(t: f64, sp: Option<&px4::TrajectorySetpoint>) -> px4::OffboardControlMode {
    let any = |v: &[f32; 3]| v.iter().any(|x| x.is_finite());
    let (position, velocity) = sp.map_or((true, false), |s| (any(&s.position), any(&s.velocity)));
    px4::OffboardControlMode { timestamp: micros(t), position, velocity, ..Default::default() }
}

/// `/fmu/in/vehicle_command` for a supervisor command, to PX4's `target` (system,
/// component); from system 1, component 1, external, as PX4's offboard example sends it.
pub fn vehicle_command(t: f64, cmd: StackCommand, target: (u8, u8)) -> px4::VehicleCommand {
    let (command, p) = match cmd {
        StackCommand::Arm => (px4::VehicleCommand::VEHICLE_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0]),
        StackCommand::Disarm => (px4::VehicleCommand::VEHICLE_CMD_COMPONENT_ARM_DISARM, [0.0, 0.0, 0.0]),
        // param7 NaN: PX4 climbs MIS_TAKEOFF_ALT above where it is (a finite param7 is AMSL).
        StackCommand::Takeoff(_) => (px4::VehicleCommand::VEHICLE_CMD_NAV_TAKEOFF, [f32::NAN, 0.0, 0.0]),
        StackCommand::Offboard => (px4::VehicleCommand::VEHICLE_CMD_DO_SET_MODE, [1.0, MAIN_MODE_OFFBOARD, 0.0]),
        StackCommand::Hold => (px4::VehicleCommand::VEHICLE_CMD_DO_SET_MODE, [1.0, MAIN_MODE_AUTO, AUTO_LOITER]),
        StackCommand::Land => (px4::VehicleCommand::VEHICLE_CMD_NAV_LAND, [0.0, 0.0, 0.0]),
    };
    let takeoff = matches!(cmd, StackCommand::Takeoff(_));
    px4::VehicleCommand {
        timestamp: micros(t),
        param1: if takeoff { 0.0 } else { p[0] },
        param2: p[1],
        param3: p[2],
        param4: f32::NAN,
        param5: f64::NAN,
        param6: f64::NAN,
        param7: if takeoff { f32::NAN } else { 0.0 },
        command: u32::from(command),
        target_system: target.0,
        target_component: target.1,
        source_system: 1,
        source_component: 1,
        confirmation: 0,
        from_external: true,
    }
}

/// `/drone/odom` (REP 105: `odom` -> `base_link`, ENU and FLU, twist in the body) from PX4's
/// `vehicle_odometry` (NED world, FRD body, w-first quaternion), stamped with its sample time.
pub fn odometry_from(pose: &ArenaPose, m: &px4::VehicleOdometry) -> Result<Odometry, ConvertError> {
    const M: &str = "px4_msgs/VehicleOdometry";
    if m.pose_frame != px4::VehicleOdometry::POSE_FRAME_NED {
        return Err(ConvertError::BadCode { msg: M, field: "pose_frame (only NED: an FRD world has no known heading)", code: m.pose_frame });
    }
    let body_velocity = match m.velocity_frame {
        px4::VehicleOdometry::VELOCITY_FRAME_NED => false,
        px4::VehicleOdometry::VELOCITY_FRAME_BODY_FRD => true,
        code => return Err(ConvertError::BadCode { msg: M, field: "velocity_frame (NED or BODY_FRD)", code }),
    };
    let stamp = if m.timestamp_sample > 0 { m.timestamp_sample } else { m.timestamp };
    let variances = Some([m.position_variance, m.orientation_variance, m.velocity_variance]);
    NedOdometry { msg: M, stamp_ns: micros_to_nanos(stamp), position: m.position, q: m.q, velocity: m.velocity, body_velocity, rates: m.angular_velocity, variances }.to_odometry(pose)
}

/// The supervisor's view of PX4 from `vehicle_status` (received at `heard`); landed comes
/// from the odometry (`vehicle_status` does not carry it).
pub fn view_from(m: &px4::VehicleStatus, heard: f64, landed: bool) -> VehicleView {
    let mode = match m.nav_state {
        px4::VehicleStatus::NAVIGATION_STATE_OFFBOARD => VehicleMode::Offboard,
        px4::VehicleStatus::NAVIGATION_STATE_AUTO_LOITER => VehicleMode::Hold,
        px4::VehicleStatus::NAVIGATION_STATE_AUTO_TAKEOFF => VehicleMode::Takeoff,
        px4::VehicleStatus::NAVIGATION_STATE_AUTO_LAND => VehicleMode::Land,
        _ => VehicleMode::Other,
    };
    VehicleView { heard, armed: m.arming_state == px4::VehicleStatus::ARMING_STATE_ARMED, mode, landed, battery: None }
}

/// The charge left from PX4's `battery_status` (None when PX4 does not know it: -1).
pub fn battery_from(m: &px4::BatteryStatus) -> Option<f64> {
    (m.connected && m.remaining.is_finite() && (0.0..=1.0).contains(&m.remaining)).then_some(f64::from(m.remaining))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// PX4's battery_status.msg: `remaining` is the charge left from 0 to 1, and -1 when PX4
    /// does not know it; a battery not connected has none. Only a known charge of a
    /// connected battery is the vehicle's.
    #[test]
    fn battery_charge_is_read_only_when_px4_knows_it() {
        let b = |connected, remaining| px4::BatteryStatus { connected, remaining, ..Default::default() };
        for ok in [0.0f32, 0.5, 1.0] {
            assert_eq!(battery_from(&b(true, ok)), Some(f64::from(ok)));
        }
        for bad in [-1.0f32, -0.01, 1.01, 1.5, f32::NAN, f32::INFINITY] {
            assert_eq!(battery_from(&b(true, bad)), None, "remaining {bad}");
        }
        assert_eq!(battery_from(&b(false, 0.5)), None, "not connected");
    }

    #[test]
    fn odometry_goes_to_enu_flu_with_body_twist() {
        let pose = ArenaPose::default();
        // Heading north (NED yaw 0), moving north at 2 m/s, 1 m up.
        let m = px4::VehicleOdometry { timestamp: 5_000_000, timestamp_sample: 4_990_000, pose_frame: 1, position: [10.0, 2.0, -1.0], q: [1.0, 0.0, 0.0, 0.0], velocity_frame: 1, velocity: [2.0, 0.0, 0.0], angular_velocity: [0.0, 0.0, 0.5], ..Default::default() };
        let o = odometry_from(&pose, &m).unwrap();
        assert_eq!((o.header.stamp.sec, o.header.stamp.nanosec), (4, 990_000_000));
        let p = &o.pose.pose.position;
        assert!((p.x - 2.0).abs() < 1e-9 && (p.y - 10.0).abs() < 1e-9 && (p.z - 1.0).abs() < 1e-9);
        let q = &o.pose.pose.orientation;
        let yaw = 2.0 * q.z.atan2(q.w);
        assert!((yaw - std::f64::consts::FRAC_PI_2).abs() < 1e-9, "north is ENU yaw 90 deg, got {yaw}");
        let v = &o.twist.twist.linear;
        assert!((v.x - 2.0).abs() < 1e-9 && v.y.abs() < 1e-9 && v.z.abs() < 1e-9, "body-forward 2 m/s, got {v:?}");
        assert!((o.twist.twist.angular.z + 0.5).abs() < 1e-9, "FRD yaw rate +0.5 (clockwise) is FLU -0.5");
        let mut frd = m.clone();
        frd.pose_frame = 2;
        assert!(odometry_from(&pose, &frd).is_err());
        let mut nan = m;
        nan.q[0] = f32::NAN;
        assert!(odometry_from(&pose, &nan).unwrap_err().to_string().contains("q[0]"));
    }
}
