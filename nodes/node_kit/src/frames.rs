//! The frames of the node set, in one place: their names (REP 105 `map`, `odom`,
//! `base_link`), the arena's `map` frame against a flight stack's local NED frame
//! ([`ArenaPose`]), and odometry as a flight stack gives it (NED world, FRD body) turned into
//! `/drone/odom` ([`NedOdometry`]).
//!
//! `map` is REP 103 ENU-like: x along the arena's first edge, y 90 deg counter-clockwise
//! from it seen from above, z up, origin at a corner. PX4 and ArduPilot fly in a local NED
//! frame (x north, y east, z down) whose origin is the EKF origin; bodies are FRD there and
//! FLU in ROS (REP 103). Where the arena lies in NED is configuration: the NED position of
//! the arena's origin and the heading of its x axis (clockwise from north). With the
//! default heading of 90 deg (x east) `map` is plain ENU about the NED origin.

use std::f64::consts::FRAC_PI_2;

use nalgebra::{Matrix3, Quaternion as NQuaternion, Rotation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use shepherd_msgs::geometry_msgs::msg::{Point, Quaternion, Vector3 as MVector3};
use shepherd_msgs::nav_msgs::msg::Odometry;
use shepherd_msgs::std_msgs::msg::Header;

use crate::convert::ConvertError;

/// The arena frame (REP-105 `map`; ENU).
pub const FRAME: &str = "map";
/// REP-105 `odom`: the drone's odometry frame. Here the flight stack's odometry does not
/// drift against the arena, so `map` -> `odom` is the identity (on `/tf_static`).
pub const ODOM_FRAME: &str = "odom";
/// REP-105 `base_link`: the drone's body.
pub const BASE_FRAME: &str = "base_link";
/// Frames whose data the nodes can read as `map` data (the transform between them is known:
/// the identity).
pub const MAP_FRAMES: [&str; 2] = [FRAME, ODOM_FRAME];

/// Where the arena's `map` frame lies in the flight stack's local NED frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ArenaPose {
    /// Position of the arena's origin corner in local NED, m.
    pub origin_ned: [f64; 3],
    /// Heading of the arena's x axis: clockwise from north, rad (pi/2: x points east).
    pub x_heading: f64,
}

impl Default for ArenaPose {
    fn default() -> Self {
        ArenaPose { origin_ned: [0.0; 3], x_heading: FRAC_PI_2 }
    }
}

/// FRD body axes in FLU body axes (and back: the matrix is its own inverse).
fn frd_flu() -> Matrix3<f64> {
    Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0))
}

impl ArenaPose {
    /// Rotation taking NED components to `map` components. Symmetric and orthogonal, so it
    /// also takes `map` components to NED: x_map = n cos h + e sin h, y_map = n sin h - e cos h,
    /// z_map = -d.
    fn rotation(&self) -> Matrix3<f64> {
        let (s, c) = self.x_heading.sin_cos();
        Matrix3::new(c, s, 0.0, s, -c, 0.0, 0.0, 0.0, -1.0)
    }

    fn origin(&self) -> Vector3<f64> {
        Vector3::from(self.origin_ned)
    }

    /// A `map` point in local NED.
    pub fn ned_of(&self, p_map: &Vector3<f64>) -> Vector3<f64> {
        self.origin() + self.rotation() * p_map
    }

    /// A local NED point in `map`.
    pub fn map_of(&self, p_ned: &Vector3<f64>) -> Vector3<f64> {
        self.rotation() * (p_ned - self.origin())
    }

    /// A vector (velocity, acceleration) between the frames: the same rotation both ways.
    pub fn rotate(&self, v: &Vector3<f64>) -> Vector3<f64> {
        self.rotation() * v
    }

    /// A heading in NED (clockwise from north) as a `map` yaw (counter-clockwise from the
    /// arena's x axis), and back: yaw_map = x_heading - yaw_ned, wrapped to (-pi, pi].
    pub fn convert_yaw(&self, yaw: f64) -> f64 {
        game_model::wrap_pi(self.x_heading - yaw)
    }

    /// The attitude of an FRD body in NED (PX4's `q`, w first) as that of the FLU body in
    /// `map` (REP 103), and back: R_map_flu = R_map_ned R_ned_frd R_frd_flu.
    pub fn convert_attitude(&self, q: &UnitQuaternion<f64>) -> UnitQuaternion<f64> {
        let r = self.rotation() * q.to_rotation_matrix().into_inner() * frd_flu();
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r))
    }

    /// Body rates (or a body-frame velocity) between FRD and FLU.
    pub fn convert_body(v: &Vector3<f64>) -> Vector3<f64> {
        frd_flu() * v
    }

    /// The local NED frame's pose in `map` (for TF `map` -> the NED frame): its origin and
    /// its axes' rotation.
    pub fn ned_frame_in_map(&self) -> (Vector3<f64>, UnitQuaternion<f64>) {
        let r = Rotation3::from_matrix_unchecked(self.rotation());
        (self.map_of(&Vector3::zeros()), UnitQuaternion::from_rotation_matrix(&r))
    }

    pub fn validate(&self) -> Result<(), String> {
        if self.origin_ned.iter().chain([&self.x_heading]).any(|x| !x.is_finite()) {
            return Err(format!("arena_pose must be finite, got origin_ned {:?} and x_heading {}", self.origin_ned, self.x_heading));
        }
        if let Some(x) = self.origin_ned.iter().find(|x| x.abs() > MAX_POSITION_M) {
            return Err(format!("arena_pose.origin_ned {:?}: {x} m is farther from the flight stack's origin than {MAX_POSITION_M} m", self.origin_ned));
        }
        if self.x_heading.abs() > std::f64::consts::TAU {
            return Err(format!("arena_pose.x_heading {} rad: must be within +-2 pi", self.x_heading));
        }
        Ok(())
    }
}

fn f64s(v: &[f32; 3]) -> Vector3<f64> {
    Vector3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2]))
}

/// The farthest a flight stack's local position may be from its origin, m (a vehicle
/// 100 km out is a wrong frame or a corrupt message).
pub const MAX_POSITION_M: f64 = 100_000.0;
/// The fastest a flight stack's velocity may be, m/s.
pub const MAX_SPEED_M_S: f64 = 1_000.0;

/// Stamps from 0 (a simulation's first instant) up to this, ns (the year 2096); a larger
/// one is a saturated or corrupt clock (`time_usec = u64::MAX`).
pub const MAX_STAMP_NS: i64 = 4_000_000_000_000_000_000;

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
        // Finite is not enough: 1e38 m is a float, not a position (hostile probe).
        for (what, v, limit) in [("position", &self.position, MAX_POSITION_M), ("velocity", &self.velocity, MAX_SPEED_M_S)] {
            if let Some((i, x)) = v.iter().enumerate().find(|(_, x)| f64::from(x.abs()) > limit) {
                return Err(ConvertError::Implausible { msg: m, field: format!("{what}[{i}]"), value: f64::from(*x), limit });
            }
        }
        if !(0..MAX_STAMP_NS).contains(&self.stamp_ns) {
            return Err(ConvertError::BadStamp { msg: m, stamp_ns: self.stamp_ns });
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn close(a: &Vector3<f64>, b: &Vector3<f64>) -> bool {
        (a - b).norm() < 1e-12
    }

    /// Worked by hand: with x east (the default), map is ENU, so (x, y, z) = (e, n, -d).
    /// Finite but absurd values from a flight stack (1e38 m, a stamp of 0 or of
    /// u64::MAX us) and an arena pose far out are refused, naming the field.
    #[test]
    fn implausible_odometry_and_arena_poses_are_refused() {
        let good = || NedOdometry { msg: "test", stamp_ns: 1_000, position: [1.0, 2.0, -1.0], q: [1.0, 0.0, 0.0, 0.0], velocity: [0.5, 0.0, 0.0], body_velocity: false, rates: [0.0; 3], variances: None };
        let pose = ArenaPose::default();
        assert!(good().to_odometry(&pose).is_ok());
        let e = NedOdometry { position: [1e38, 0.0, 0.0], ..good() }.to_odometry(&pose).unwrap_err().to_string();
        assert!(e.contains("position[0]") && e.contains("beyond"), "{e}");
        let e = NedOdometry { velocity: [0.0, 0.0, -5e3], ..good() }.to_odometry(&pose).unwrap_err().to_string();
        assert!(e.contains("velocity[2]"), "{e}");
        assert!(NedOdometry { stamp_ns: 0, ..good() }.to_odometry(&pose).is_ok(), "a simulation starts at 0");
        for stamp_ns in [-5, i64::MAX, MAX_STAMP_NS] {
            let e = NedOdometry { stamp_ns, ..good() }.to_odometry(&pose).unwrap_err().to_string();
            assert!(e.contains("is not a time"), "{e}");
        }
        let e = ArenaPose { origin_ned: [1e300, 6.0, 0.0], x_heading: 0.0 }.validate().unwrap_err();
        assert!(e.contains("arena_pose.origin_ned"), "{e}");
        let e = ArenaPose { origin_ned: [0.0; 3], x_heading: 1e10 }.validate().unwrap_err();
        assert!(e.contains("arena_pose.x_heading"), "{e}");
        assert!(ArenaPose { origin_ned: [-4000.0, 250.0, 3.0], x_heading: -3.0 }.validate().is_ok());
    }

    #[test]
    fn default_pose_is_enu_about_the_ned_origin() {
        let p = ArenaPose::default();
        assert!(close(&p.ned_of(&Vector3::new(3.0, 4.0, 2.0)), &Vector3::new(4.0, 3.0, -2.0)));
        assert!((p.convert_yaw(0.0) - FRAC_PI_2).abs() < 1e-12, "heading north is yaw +90 deg in ENU");
        assert!((p.convert_yaw(FRAC_PI_2)).abs() < 1e-12, "heading east is yaw 0 in ENU");
    }

    /// An arena whose x axis points north, with its corner 10 m north and 5 m east of the
    /// EKF origin, 1 m below it: the arena's y axis then points west.
    #[test]
    fn a_rotated_offset_arena() {
        let p = ArenaPose { origin_ned: [10.0, 5.0, 1.0], x_heading: 0.0 };
        assert!(close(&p.ned_of(&Vector3::new(2.0, 3.0, 1.5)), &Vector3::new(12.0, 2.0, -0.5)));
        assert!(close(&p.map_of(&Vector3::new(12.0, 2.0, -0.5)), &Vector3::new(2.0, 3.0, 1.5)));
        assert!(close(&p.rotate(&Vector3::new(1.0, 0.0, 0.0)), &Vector3::new(1.0, 0.0, 0.0)));
        assert!(close(&p.rotate(&Vector3::new(0.0, 1.0, 0.0)), &Vector3::new(0.0, -1.0, 0.0)), "east is -y");
        let (o, q) = p.ned_frame_in_map();
        assert!(close(&o, &Vector3::new(-10.0, 5.0, 1.0)));
        assert!(close(&(q * Vector3::new(0.0, 0.0, 1.0)), &Vector3::new(0.0, 0.0, -1.0)), "NED down is map -z");
    }

    /// Attitude: a level FRD body heading east in NED is a level FLU body at ENU yaw 0; a
    /// body pitched nose up by 10 deg stays pitched nose up (roll and pitch survive).
    #[test]
    fn attitude_converts_with_roll_and_pitch() {
        let p = ArenaPose::default();
        let east = UnitQuaternion::from_euler_angles(0.0, 0.0, FRAC_PI_2);
        assert!(p.convert_attitude(&east).angle() < 1e-12);
        let pitched = UnitQuaternion::from_euler_angles(0.0, 10f64.to_radians(), FRAC_PI_2);
        let nose = p.convert_attitude(&pitched) * Vector3::new(1.0, 0.0, 0.0);
        assert!(close(&nose, &Vector3::new(10f64.to_radians().cos(), 0.0, 10f64.to_radians().sin())), "nose {nose:?}");
        let rolled = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0);
        let back = p.convert_attitude(&p.convert_attitude(&rolled));
        assert!(back.angle_to(&rolled) < 1e-12);
        for yaw in [-PI + 0.1, -1.0, 0.0, 2.0] {
            assert!((p.convert_yaw(p.convert_yaw(yaw)) - yaw).abs() < 1e-12);
        }
    }
}
