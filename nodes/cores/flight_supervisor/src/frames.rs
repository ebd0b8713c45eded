//! The arena's `map` frame against a flight stack's local frame.
//!
//! `map` is REP 103 ENU-like: x along the arena's first edge, y 90 deg counter-clockwise
//! from it seen from above, z up, origin at a corner. PX4 and ArduPilot fly in a local NED
//! frame (x north, y east, z down) whose origin is the EKF origin; bodies are FRD there and
//! FLU in ROS (REP 103). Where the arena lies in NED is configuration: the NED position of
//! the arena's origin and the heading of its x axis (clockwise from north). With the
//! default heading of 90 deg (x east) `map` is plain ENU about the NED origin.

use std::f64::consts::FRAC_PI_2;

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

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
        Ok(())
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
