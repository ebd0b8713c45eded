//! The aerial robot as the plant sees it: a 3-D point vehicle that follows position /
//! velocity setpoints through its own position loop, with speed and acceleration limits
//! and a first-order velocity response. "Setpoint in, state out", like an autopilot in
//! offboard mode, so a rigid-body model or a real flight stack can take its place.

use nalgebra::{Vector2, Vector3};

use game_model::rules::DroneRules;
use game_model::{DroneState, TrajectorySetpoint};

/// A vehicle model: how the drone's body moves under a setpoint. The world keeps the body
/// (`Drone`: position, velocity, yaw, what contacts, collisions and the sensor see) and
/// hands it to its model each step; a model with more state of its own (a rigid-body
/// quadrotor's attitude, rates and rotor speeds) keeps it inside itself. Adding one is
/// adding a type here (and its name to [`VehicleModelName`]): the world does not change.
pub trait VehicleModel: Send + Sync + std::fmt::Debug {
    /// The model's name, as the plant's `vehicle_model` parameter spells it.
    fn name(&self) -> &'static str;
    /// Advances `body` by `dt` following `sp`. `floor` is the height of what is below the
    /// drone (ground, or a robot's top plate).
    fn step(&mut self, body: &mut Drone, rules: &DroneRules, sp: &TrajectorySetpoint, dt: f64, floor: f64);
    fn boxed_clone(&self) -> Box<dyn VehicleModel>;
    /// The body's full attitude and rates, for a model that has them (none: the body is
    /// level and turns about z only, at its yaw).
    fn attitude(&self) -> Option<BodyAttitude> {
        None
    }
}

/// A rigid body's attitude (body FLU to world, z up) and body rates (FLU, rad/s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyAttitude {
    pub attitude: nalgebra::UnitQuaternion<f64>,
    pub rates: Vector3<f64>,
}

impl Clone for Box<dyn VehicleModel> {
    fn clone(&self) -> Self {
        self.boxed_clone()
    }
}

/// The vehicle models there are.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VehicleModelName {
    /// [`PointVehicle`]: a setpoint-following point with speed and acceleration limits.
    #[default]
    Point,
    /// [`crate::quadrotor::Quadrotor`]: a rigid-body quad X with rotors, motors, drag and
    /// an on-board cascaded controller.
    Quadrotor,
}

impl VehicleModelName {
    /// The name as the plant's `vehicle_model` parameter spells it.
    pub fn as_str(self) -> &'static str {
        match self {
            VehicleModelName::Point => "point",
            VehicleModelName::Quadrotor => "quadrotor",
        }
    }

    /// The model, with the quadrotor's airframe `quad` (unused by the point) and its wind
    /// gusts drawn from the game's `seed`.
    pub fn instantiate(self, quad: &crate::quadrotor::QuadrotorParams, seed: u64) -> Box<dyn VehicleModel> {
        match self {
            VehicleModelName::Point => Box::new(PointVehicle),
            VehicleModelName::Quadrotor => Box::new(crate::quadrotor::Quadrotor::new(quad.clone(), game_model::rng::stream(seed, game_model::rng::Stream::Wind, 0))),
        }
    }
}

/// The point vehicle (the paper's simulation and the default): the body follows position /
/// velocity setpoints through a position loop, with speed and acceleration limits and a
/// first-order velocity response ([`Drone::step`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PointVehicle;

impl VehicleModel for PointVehicle {
    fn name(&self) -> &'static str {
        "point"
    }
    fn step(&mut self, body: &mut Drone, rules: &DroneRules, sp: &TrajectorySetpoint, dt: f64, floor: f64) {
        body.step(rules, sp, dt, floor);
    }
    fn boxed_clone(&self) -> Box<dyn VehicleModel> {
        Box::new(*self)
    }
}

/// The velocity a vehicle's position loop asks for at `pos`: per axis the setpoint's
/// feed-forward plus `gains` times the position error (the altitude target no higher than
/// `z_max`); an axis with neither is held still, a non-finite field counts as missing; within
/// the rules' horizontal and vertical speeds.
pub fn setpoint_velocity(pos: &Vector3<f64>, rules: &DroneRules, sp: &TrajectorySetpoint, gains: [f64; 3], z_max: f64) -> Vector3<f64> {
    let mut v = Vector3::zeros();
    for i in 0..3 {
        let ff = sp.velocity[i].filter(|x| x.is_finite()).unwrap_or(0.0);
        let target = sp.position[i].filter(|x| x.is_finite()).map(|x| if i == 2 { x.min(z_max) } else { x });
        let fb = target.map(|x| gains[i] * (x - pos[i])).unwrap_or(0.0);
        v[i] = ff + fb;
    }
    let n = Vector2::new(v.x, v.y).norm();
    if n > rules.max_horizontal_speed {
        let s = rules.max_horizontal_speed / n;
        v.x *= s;
        v.y *= s;
    }
    v.z = v.z.clamp(-rules.max_vertical_speed, rules.max_vertical_speed);
    v
}

/// The drone's body as the world sees it.
#[derive(Clone, Debug, PartialEq)]
pub struct Drone {
    pub pos: Vector3<f64>,
    pub vel: Vector3<f64>,
    pub yaw: f64,
}

impl Drone {
    pub fn landed_at(xy: Vector2<f64>) -> Drone {
        Drone { pos: Vector3::new(xy.x, xy.y, 0.0), vel: Vector3::zeros(), yaw: 0.0 }
    }

    pub fn state(&self, t: f64) -> DroneState {
        DroneState { t, pos: self.pos, vel: self.vel, yaw: self.yaw }
    }

    /// Commanded velocity for a setpoint: feed-forward plus the position loop; an axis
    /// with neither is held still. Non-finite fields count as missing.
    pub fn commanded_velocity(&self, rules: &DroneRules, sp: &TrajectorySetpoint) -> Vector3<f64> {
        setpoint_velocity(&self.pos, rules, sp, [rules.position_gain; 3], f64::INFINITY)
    }

    /// Advances by `dt`. `floor` is the height of what is below the drone (ground, or a
    /// robot's top plate).
    pub fn step(&mut self, rules: &DroneRules, sp: &TrajectorySetpoint, dt: f64, floor: f64) {
        let v_cmd = self.commanded_velocity(rules, sp);
        let mut a = (v_cmd - self.vel) / rules.velocity_time_constant;
        let an = a.norm();
        if an > rules.max_acceleration {
            a *= rules.max_acceleration / an;
        }
        self.vel += a * dt;
        self.pos += self.vel * dt;
        if self.pos.z <= floor {
            self.pos.z = floor;
            if self.vel.z < 0.0 {
                self.vel.z = 0.0;
            }
            // Standing on the ground: no sliding unless it is taking off.
            if floor == 0.0 && v_cmd.z <= 0.0 {
                self.vel.x = 0.0;
                self.vel.y = 0.0;
            }
        }
        if self.pos.z > rules.max_altitude {
            self.pos.z = rules.max_altitude;
            self.vel.z = self.vel.z.min(0.0);
        }
        if let Some(yaw) = sp.yaw.filter(|y| y.is_finite()) {
            let err = game_model::wrap_pi(yaw - self.yaw);
            self.yaw = game_model::wrap_pi(self.yaw + err * (dt / rules.velocity_time_constant).min(1.0));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use game_model::Rules;

    #[test]
    fn reaches_a_position_setpoint_within_limits() {
        let rules = Rules::paper().drone;
        let mut d = Drone::landed_at(Vector2::new(0.0, 0.0));
        let sp = TrajectorySetpoint::hold(0.0, Vector3::new(10.0, 0.0, 1.5));
        let mut vmax: f64 = 0.0;
        for _ in 0..1000 {
            d.step(&rules, &sp, 0.02, 0.0);
            vmax = vmax.max(Vector2::new(d.vel.x, d.vel.y).norm());
        }
        assert!((d.pos - Vector3::new(10.0, 0.0, 1.5)).norm() < 0.01, "{:?}", d.pos);
        assert!(vmax <= rules.max_horizontal_speed + 1e-9);
    }

    #[test]
    fn nan_setpoint_fields_are_ignored() {
        let rules = Rules::paper().drone;
        let mut d = Drone::landed_at(Vector2::new(1.0, 1.0));
        let sp = TrajectorySetpoint { t: 0.0, position: [Some(f64::NAN), None, Some(1.0)], velocity: [None, Some(f64::INFINITY), None], yaw: Some(f64::NAN) };
        for _ in 0..200 {
            d.step(&rules, &sp, 0.02, 0.0);
        }
        assert!(d.pos.iter().all(|x| x.is_finite()));
        assert!((d.pos.z - 1.0).abs() < 0.05);
        assert!((d.pos.x - 1.0).abs() < 1e-9);
    }
}
