//! PX4 over uXRCE-DDS (px4_msgs, the v1.16 layouts vendored in `msgs/upstream/px4_msgs`):
//! the conversions between the node set's messages and PX4's, for both sides of the wire:
//! `px4_bridge` (ours) and `sim_plant`'s PX4 interface (PX4's).
//!
//! PX4's conventions (<https://docs.px4.io/main/en/ros2/user_guide.html>): local NED world
//! frame, FRD body, quaternions w first, timestamps in microseconds (on the agent's clock
//! when uXRCE-DDS time sync is on, PX4's default), NaN for a setpoint field not controlled.

use flight_supervisor::{ArenaPose, StackCommand, VehicleMode, VehicleView};
use game_model::{DroneState, TrajectorySetpoint};
use nalgebra::{Quaternion as NQuaternion, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use shepherd_msgs::geometry_msgs::msg::{Point, Quaternion, Vector3 as MVector3};
use shepherd_msgs::nav_msgs::msg::Odometry;
use shepherd_msgs::px4_msgs::msg as px4;
use shepherd_msgs::std_msgs::msg::Header;
use sim_plant::{Autopilot, AutopilotCommand, AutopilotMode};

use crate::convert::{ConvertError, BASE_FRAME, ODOM_FRAME};

/// PX4's custom main mode numbers (px4_custom_mode.h), as `VEHICLE_CMD_DO_SET_MODE` param2.
pub const MAIN_MODE_AUTO: f32 = 4.0;
pub const MAIN_MODE_OFFBOARD: f32 = 6.0;
/// AUTO sub-modes, as param3.
pub const AUTO_TAKEOFF: f32 = 2.0;
pub const AUTO_LOITER: f32 = 3.0;
pub const AUTO_LAND: f32 = 6.0;

/// Which PX4 release is on the other side: it decides the topic names (1.16 versions
/// `vehicle_status` as `vehicle_status_v1`). Written `v1.15` or `v1.16` (a string, so that
/// `-p px4_version:=v1.16` needs no quoting).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Px4Version {
    #[serde(rename = "v1.15")]
    V1_15,
    #[serde(rename = "v1.16")]
    V1_16,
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

/// The ack result for an autopilot's answer.
pub fn ack_result(r: &Result<(), sim_plant::Refusal>) -> u8 {
    match r {
        Ok(()) => px4::VehicleCommandAck::VEHICLE_CMD_RESULT_ACCEPTED,
        Err(sim_plant::Refusal::Unsupported(_)) => px4::VehicleCommandAck::VEHICLE_CMD_RESULT_UNSUPPORTED,
        Err(sim_plant::Refusal::NoOffboardStream(_)) => px4::VehicleCommandAck::VEHICLE_CMD_RESULT_TEMPORARILY_REJECTED,
        Err(_) => px4::VehicleCommandAck::VEHICLE_CMD_RESULT_DENIED,
    }
}

fn f32s(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn f64s(v: &[f32; 3]) -> Vector3<f64> {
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

/// `/fmu/in/vehicle_command` for a supervisor command (to system 1, component 1, as PX4's
/// offboard example addresses it).
pub fn vehicle_command(t: f64, cmd: StackCommand) -> px4::VehicleCommand {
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
        target_system: 1,
        target_component: 1,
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

/// Odometry as a flight stack gives it: NED world, FRD body, w-first quaternion.
pub struct NedOdometry {
    /// The message it came in, for errors.
    pub msg: &'static str,
    pub stamp_ns: i64,
    pub position: [f32; 3],
    pub q: [f32; 4],
    pub velocity: [f32; 3],
    /// The velocity is in the FRD body (else in NED).
    pub body_velocity: bool,
    /// FRD body rates (NaN: unknown).
    pub rates: [f32; 3],
    /// Position (NED), orientation and velocity variances, diagonal.
    pub variances: Option<[[f32; 3]; 3]>,
}

impl NedOdometry {
    /// `/drone/odom`: REP 105 `odom` -> `base_link`, ENU/FLU, twist in the body.
    pub fn to_odometry(&self, pose: &ArenaPose) -> Result<Odometry, ConvertError> {
        let m = self.msg;
        let bad = |field: String, value: f32| ConvertError::NonFinite { msg: m, field, value: f64::from(value) };
        for (i, x) in self.position.iter().enumerate() {
            if !x.is_finite() {
                return Err(bad(format!("position[{i}]"), *x));
            }
        }
        for (i, x) in self.velocity.iter().enumerate() {
            if !x.is_finite() {
                return Err(bad(format!("velocity[{i}]"), *x));
            }
        }
        for (i, x) in self.q.iter().enumerate() {
            if !x.is_finite() {
                return Err(bad(format!("q[{i}]"), *x));
            }
        }
        let q = NQuaternion::new(f64::from(self.q[0]), f64::from(self.q[1]), f64::from(self.q[2]), f64::from(self.q[3]));
        let norm = q.norm();
        if !(0.5..=1.5).contains(&norm) {
            return Err(ConvertError::NotUnit { msg: m, field: "q", norm });
        }
        let att = pose.convert_attitude(&UnitQuaternion::from_quaternion(q));
        let body_vel = if self.body_velocity { ArenaPose::convert_body(&f64s(&self.velocity)) } else { att.inverse() * pose.rotate(&f64s(&self.velocity)) };
        let rates = if self.rates.iter().all(|x| x.is_finite()) { ArenaPose::convert_body(&f64s(&self.rates)) } else { Vector3::zeros() };
        let p = pose.map_of(&f64s(&self.position));
        let mut o = Odometry { header: Header { stamp: shepherd_msgs::builtin_interfaces::msg::Time::from_nanos(self.stamp_ns), frame_id: ODOM_FRAME.into() }, child_frame_id: BASE_FRAME.into(), ..Odometry::default() };
        o.pose.pose.position = Point { x: p.x, y: p.y, z: p.z };
        let c = att.coords;
        o.pose.pose.orientation = Quaternion { x: c.x, y: c.y, z: c.z, w: c.w };
        o.twist.twist.linear = MVector3 { x: body_vel.x, y: body_vel.y, z: body_vel.z };
        o.twist.twist.angular = MVector3 { x: rates.x, y: rates.y, z: rates.z };
        if let Some([pv, ov, vv]) = &self.variances {
            // Diagonal variances through the frame rotation: var_out_i = sum_j R_ij^2 var_j.
            let rot_var = |v: &[f32; 3], r: &dyn Fn(&Vector3<f64>) -> Vector3<f64>| -> [f64; 3] {
                let mut out = [0.0; 3];
                for (j, var) in v.iter().enumerate() {
                    let var = if var.is_finite() { f64::from(*var) } else { 0.0 };
                    let col = r(&Vector3::from_fn(|i, _| if i == j { 1.0 } else { 0.0 }));
                    for (i, o) in out.iter_mut().enumerate() {
                        *o += col[i] * col[i] * var;
                    }
                }
                out
            };
            let (pv, ov, vv) = (rot_var(pv, &|e| pose.rotate(e)), rot_var(ov, &ArenaPose::convert_body), rot_var(vv, &ArenaPose::convert_body));
            for i in 0..3 {
                o.pose.covariance[i * 7] = pv[i];
                o.pose.covariance[(i + 3) * 7] = ov[i];
                o.twist.covariance[i * 7] = vv[i];
            }
        }
        Ok(o)
    }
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

// --- PX4's side (the PX4-like plant) ---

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
pub fn vehicle_odometry(pose: &ArenaPose, s: &DroneState) -> px4::VehicleOdometry {
    let att = pose.convert_attitude(&UnitQuaternion::from_euler_angles(0.0, 0.0, s.yaw));
    let c = att.coords;
    px4::VehicleOdometry {
        timestamp: micros(s.t),
        timestamp_sample: micros(s.t),
        pose_frame: px4::VehicleOdometry::POSE_FRAME_NED,
        position: f32s(&pose.ned_of(&s.pos)),
        q: [c.w as f32, c.x as f32, c.y as f32, c.z as f32],
        velocity_frame: px4::VehicleOdometry::VELOCITY_FRAME_NED,
        velocity: f32s(&pose.rotate(&s.vel)),
        angular_velocity: [0.0; 3],
        position_variance: [1e-4; 3],
        orientation_variance: [1e-4; 3],
        velocity_variance: [1e-3; 3],
        reset_counter: 0,
        quality: 100,
    }
}

/// PX4's `vehicle_status` of the emulated autopilot.
pub fn vehicle_status(t: f64, ap: &Autopilot) -> px4::VehicleStatus {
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
        system_id: 1,
        component_id: 1,
        pre_flight_checks_pass: true,
        ..Default::default()
    }
}

pub fn command_ack(t: f64, m: &px4::VehicleCommand, result: u8) -> px4::VehicleCommandAck {
    px4::VehicleCommandAck { timestamp: micros(t), command: m.command, result, target_system: m.source_system, target_component: m.source_component, from_external: false, ..Default::default() }
}

#[cfg(test)]
mod tests {
    use super::*;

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

    #[test]
    fn commands_round_trip_through_the_autopilot_reading() {
        for cmd in [StackCommand::Arm, StackCommand::Disarm, StackCommand::Takeoff(1.5), StackCommand::Offboard, StackCommand::Hold, StackCommand::Land] {
            let m = vehicle_command(1.0, cmd);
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
