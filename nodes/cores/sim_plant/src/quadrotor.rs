//! A rigid-body quadrotor behind the vehicle-model seam: a 6-DOF body driven by four rotors
//! (quadratic thrust and drag torque, first-order motor response with rotor speed limits),
//! rotor drag and body drag against the air (optionally moving: seeded wind gusts), and the
//! cascaded controller an autopilot runs on board (position -> velocity -> attitude -> body
//! rate -> rotor speeds), so the plant's interface stays "setpoint in, state out".
//!
//! Frames: the world is the arena's, x and y on the floor, z up; the body is x forward,
//! y left, z up (FLU); the attitude is the rotation from body to world.
//!
//! The default airframe is PX4's X500 (Holybro X500 class, 500 mm quad X), as PX4's
//! Gazebo model describes it (PX4/PX4-gazebo-models, `models/x500_base/model.sdf` and
//! `models/x500/model.sdf`); the controller is PX4's structure, with gains from the game's
//! drone, PX4's defaults and a real X500 tune ([`QuadControl`]). Each number's source is on
//! its field in [`QuadrotorParams::x500`] and [`QuadControl`].

use nalgebra::{Matrix3, Matrix4, Quaternion, UnitQuaternion, Vector3, Vector4};
use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use game_model::rng::SimRng;
use game_model::rules::DroneRules;
use game_model::TrajectorySetpoint;

use crate::drone::{Drone, VehicleModel};

/// Gravity, m/s^2 (as PX4's CONSTANTS_ONE_G).
pub const G: f64 = 9.80665;

/// Seeded wind: a mean wind plus gusts, each axis a first-order Gauss-Markov process
/// (standard deviation `gust_std`, correlation time `gust_time_s`), drawn once per
/// integration step from the game's seed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WindParams {
    /// Mean wind in the world frame, m/s.
    pub mean: [f64; 3],
    /// Gust standard deviation per axis, m/s (0: no gusts).
    pub gust_std: f64,
    /// Gust correlation time, s.
    pub gust_time_s: f64,
}

impl Default for WindParams {
    fn default() -> Self {
        WindParams { mean: [0.0; 3], gust_std: 0.0, gust_time_s: 2.0 }
    }
}

/// The on-board controller's gains and limits (PX4's names in the comments). Speed and
/// acceleration limits come from the game's drone rules, as for the point vehicle; the
/// position and velocity gains default to the game's drone too (`rules.drone.position_gain`
/// 1.5 1/s, 1 / `velocity_time_constant` = 5 1/s), so that the point and the quadrotor
/// answer a setpoint alike up to their dynamics. PX4's defaults (MPC_XY_P 0.95,
/// MPC_XY_VEL_P_ACC 1.8) are for a vehicle it knows nothing of: with them the planner,
/// tuned on the game's drone, overshoots the end of its cruise by over a metre.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QuadControl {
    /// Horizontal position error to velocity, 1/s (MPC_XY_P).
    pub pos_p_xy: f64,
    /// Vertical position error to velocity, 1/s (MPC_Z_P).
    pub pos_p_z: f64,
    /// Horizontal velocity PID, acceleration per velocity error: P 1/s, I 1/s^2, D on the
    /// measured acceleration (MPC_XY_VEL_P_ACC, MPC_XY_VEL_I_ACC, MPC_XY_VEL_D_ACC; D is
    /// PX4's default 0.2).
    pub vel_p_xy: f64,
    pub vel_i_xy: f64,
    pub vel_d_xy: f64,
    /// Vertical velocity PID (MPC_Z_VEL_P_ACC, MPC_Z_VEL_I_ACC 2.0 as PX4's, MPC_Z_VEL_D_ACC 0).
    pub vel_p_z: f64,
    pub vel_i_z: f64,
    pub vel_d_z: f64,
    /// Maximum tilt in flight, deg (MPC_TILTMAX_AIR, PX4's default 45).
    pub tilt_max_deg: f64,
    /// Attitude error to body rate, 1/s. Roll and pitch: 12, between PX4's default
    /// (MC_ROLL_P 6.5) and ArduPilot's tune of the Holybro X500 V2
    /// (Tools/Frame_params/Holybro-X500v2-bdshot.param: ATC_ANG_RLL_P 26.4, ATC_ANG_PIT_P
    /// 21.2), over twice the velocity loop's 5. Yaw: PX4's MC_YAW_P 2.8.
    pub att_p_rp: f64,
    pub att_p_yaw: f64,
    /// Body-rate limits, deg/s (MC_ROLLRATE_MAX = MC_PITCHRATE_MAX 220, MC_YAWRATE_MAX 200).
    pub rate_max_rp_dps: f64,
    pub rate_max_yaw_dps: f64,
    /// Body-rate error to angular acceleration, 1/s. PX4's rate gains (MC_ROLLRATE_P ...)
    /// are in normalised actuator units that depend on the airframe; these are ours: a rate
    /// loop over 3 times faster than the attitude loop, within the motors' bandwidth
    /// (1 / 0.0125 s = 80 rad/s speeding up).
    pub rate_p_rp: f64,
    pub rate_p_yaw: f64,
}

impl Default for QuadControl {
    fn default() -> Self {
        QuadControl {
            pos_p_xy: 1.5,
            pos_p_z: 1.5,
            vel_p_xy: 5.0,
            vel_i_xy: 1.0,
            vel_d_xy: 0.2,
            vel_p_z: 5.0,
            vel_i_z: 2.0,
            vel_d_z: 0.0,
            tilt_max_deg: 45.0,
            att_p_rp: 12.0,
            att_p_yaw: 2.8,
            rate_max_rp_dps: 220.0,
            rate_max_yaw_dps: 200.0,
            rate_p_rp: 40.0,
            rate_p_yaw: 10.0,
        }
    }
}

/// A quad-X airframe and its controller.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QuadrotorParams {
    /// Take-off mass, kg.
    pub mass: f64,
    /// Principal moments of inertia about body x, y, z, kg m^2.
    pub inertia: [f64; 3],
    /// Each rotor's offset along body x and along body y from the centre of mass, m (quad
    /// X: rotors at (+a, -a), (-a, +a), (+a, +a), (-a, -a), PX4's motors 1..4; 1 and 2 turn
    /// counter-clockwise seen from above, 3 and 4 clockwise).
    pub arm_xy: f64,
    /// Thrust per rotor speed squared, N/(rad/s)^2.
    pub thrust_coefficient: f64,
    /// Drag torque per unit thrust, m (torque = this * thrust, against the rotor's turn).
    pub moment_constant: f64,
    /// Motor (rotor speed) time constant speeding up and slowing down, s.
    pub motor_tau_up_s: f64,
    pub motor_tau_down_s: f64,
    /// Rotor speed limits, rad/s.
    pub rotor_speed_min: f64,
    pub rotor_speed_max: f64,
    /// Rotor drag (H-force): per rotor, -rotor speed * this * the hub's air velocity in the
    /// rotor plane, kg/rad.
    pub rotor_drag: f64,
    /// Body (parasitic) drag along body x, y, z: -c |v_air| v_air per axis, N/(m/s)^2.
    pub body_drag: [f64; 3],
    pub wind: WindParams,
    /// Integration and inner-loop step, s (the plant's step is cut into these).
    pub step_s: f64,
    pub control: QuadControl,
}

impl Default for QuadrotorParams {
    fn default() -> Self {
        QuadrotorParams::x500()
    }
}

impl QuadrotorParams {
    /// PX4's X500 (PX4/PX4-gazebo-models, `models/x500_base/model.sdf` at 008216ec,
    /// `models/x500/model.sdf` at 0f0e45da).
    pub fn x500() -> QuadrotorParams {
        QuadrotorParams {
            // base_link 2.0 kg + 4 rotor links of 0.016077 kg.
            mass: 2.0 + 4.0 * 0.016_076_923_076_923_075,
            // base_link's inertia (the rotor links add under 10 % about x and y and are left out).
            inertia: [0.021_666_666_666_666_67, 0.021_666_666_666_666_67, 0.040_000_000_000_000_01],
            // rotor_N poses (+-0.174, +-0.174, 0.06).
            arm_xy: 0.174,
            // motorConstant 8.54858e-06.
            thrust_coefficient: 8.548_58e-6,
            // momentConstant 0.016.
            moment_constant: 0.016,
            // timeConstantUp 0.0125, timeConstantDown 0.025.
            motor_tau_up_s: 0.0125,
            motor_tau_down_s: 0.025,
            // maxRotVelocity 1000; the motor model clamps at 0 below.
            rotor_speed_min: 0.0,
            rotor_speed_max: 1000.0,
            // rotorDragCoefficient 8.06428e-05 (the same law: -|w| * c * v in the rotor plane).
            rotor_drag: 8.064_28e-5,
            // The model has no body drag (an empty velocity_decay). Ours: 0.5 rho Cd A with
            // rho 1.225 kg/m^3, Cd 1.05 (a flat-faced box) and the areas of the frame's
            // collision box (0.354 x 0.354 x 0.05 m): 0.0177 m^2 side on, 0.125 m^2 from above.
            body_drag: [0.011_4, 0.011_4, 0.080_4],
            wind: WindParams::default(),
            step_s: 0.002,
            control: QuadControl::default(),
        }
    }

    /// Checks every number, naming the first that is out of range.
    pub fn check(&self) -> Result<(), String> {
        let c = &self.control;
        let positive = [
            ("mass", self.mass),
            ("inertia[0]", self.inertia[0]),
            ("inertia[1]", self.inertia[1]),
            ("inertia[2]", self.inertia[2]),
            ("arm_xy", self.arm_xy),
            ("thrust_coefficient", self.thrust_coefficient),
            ("moment_constant", self.moment_constant),
            ("motor_tau_up_s", self.motor_tau_up_s),
            ("motor_tau_down_s", self.motor_tau_down_s),
            ("rotor_speed_max", self.rotor_speed_max),
            ("step_s", self.step_s),
            ("wind.gust_time_s", self.wind.gust_time_s),
            ("control.pos_p_xy", c.pos_p_xy),
            ("control.pos_p_z", c.pos_p_z),
            ("control.vel_p_xy", c.vel_p_xy),
            ("control.vel_p_z", c.vel_p_z),
            ("control.tilt_max_deg", c.tilt_max_deg),
            ("control.att_p_rp", c.att_p_rp),
            ("control.att_p_yaw", c.att_p_yaw),
            ("control.rate_max_rp_dps", c.rate_max_rp_dps),
            ("control.rate_max_yaw_dps", c.rate_max_yaw_dps),
            ("control.rate_p_rp", c.rate_p_rp),
            ("control.rate_p_yaw", c.rate_p_yaw),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("quadrotor.{name} must be a positive number (got {v})"));
            }
        }
        let non_negative = [
            ("rotor_speed_min", self.rotor_speed_min),
            ("rotor_drag", self.rotor_drag),
            ("body_drag[0]", self.body_drag[0]),
            ("body_drag[1]", self.body_drag[1]),
            ("body_drag[2]", self.body_drag[2]),
            ("wind.gust_std", self.wind.gust_std),
            ("control.vel_i_xy", c.vel_i_xy),
            ("control.vel_d_xy", c.vel_d_xy),
            ("control.vel_i_z", c.vel_i_z),
            ("control.vel_d_z", c.vel_d_z),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("quadrotor.{name} must be a number >= 0 (got {v})"));
            }
        }
        if let Some(v) = self.wind.mean.iter().find(|v| !v.is_finite()) {
            return Err(format!("quadrotor.wind.mean must be finite (got {v})"));
        }
        if self.rotor_speed_min >= self.rotor_speed_max {
            return Err(format!("quadrotor.rotor_speed_min ({}) must be below rotor_speed_max ({})", self.rotor_speed_min, self.rotor_speed_max));
        }
        if c.tilt_max_deg >= 90.0 {
            return Err(format!("quadrotor.control.tilt_max_deg must be below 90 (got {})", c.tilt_max_deg));
        }
        if self.step_s > 0.02 {
            return Err(format!("quadrotor.step_s must be at most 0.02 s for the motors' dynamics (got {})", self.step_s));
        }
        let max_thrust = 4.0 * self.thrust_coefficient * self.rotor_speed_max.powi(2);
        if max_thrust <= self.mass * G {
            return Err(format!("quadrotor: the rotors' full thrust ({max_thrust:.2} N) does not lift the mass ({:.2} N)", self.mass * G));
        }
        Ok(())
    }

    /// Rotor positions in the body frame, PX4's motor order.
    pub fn rotor_positions(&self) -> [Vector3<f64>; 4] {
        let a = self.arm_xy;
        [Vector3::new(a, -a, 0.0), Vector3::new(-a, a, 0.0), Vector3::new(a, a, 0.0), Vector3::new(-a, -a, 0.0)]
    }

    /// Each rotor's drag torque about body z per unit thrust sign: -1 for the rotors that
    /// turn counter-clockwise seen from above (the body is pushed clockwise), +1 for the others.
    pub fn yaw_signs(&self) -> [f64; 4] {
        [-1.0, -1.0, 1.0, 1.0]
    }

    /// The rotor speed that holds the vehicle in a hover, rad/s.
    pub fn hover_rotor_speed(&self) -> f64 {
        (self.mass * G / (4.0 * self.thrust_coefficient)).sqrt()
    }
}

/// The body's full state.
#[derive(Clone, Debug, PartialEq)]
pub struct RigidState {
    /// Position, world frame, m.
    pub pos: Vector3<f64>,
    /// Velocity, world frame, m/s.
    pub vel: Vector3<f64>,
    /// Attitude, body to world.
    pub att: UnitQuaternion<f64>,
    /// Body rates, body frame, rad/s.
    pub rates: Vector3<f64>,
    /// Rotor speeds, rad/s, PX4's motor order.
    pub rotors: [f64; 4],
}

impl RigidState {
    /// At rest at `pos`, level, facing `yaw`, rotors still.
    pub fn at_rest(pos: Vector3<f64>, yaw: f64) -> RigidState {
        RigidState { pos, vel: Vector3::zeros(), att: UnitQuaternion::from_euler_angles(0.0, 0.0, yaw), rates: Vector3::zeros(), rotors: [0.0; 4] }
    }

    /// Heading: the body x axis's angle in the floor plane, rad.
    pub fn yaw(&self) -> f64 {
        let x = self.att * Vector3::x();
        x.y.atan2(x.x)
    }
}

/// The rigid body's equations of motion for a quad X.
#[derive(Clone, Debug)]
pub struct RigidBody {
    p: QuadrotorParams,
    inertia: Matrix3<f64>,
    inertia_inv: Matrix3<f64>,
    rotors: [Vector3<f64>; 4],
    yaw_signs: [f64; 4],
}

/// A state's time derivative (the attitude's as a quaternion rate).
struct Derivative {
    pos: Vector3<f64>,
    vel: Vector3<f64>,
    att: Quaternion<f64>,
    rates: Vector3<f64>,
    rotors: [f64; 4],
}

impl RigidBody {
    pub fn new(p: QuadrotorParams) -> RigidBody {
        let inertia = Matrix3::from_diagonal(&Vector3::from(p.inertia));
        let inertia_inv = Matrix3::from_diagonal(&Vector3::new(1.0 / p.inertia[0], 1.0 / p.inertia[1], 1.0 / p.inertia[2]));
        RigidBody { rotors: p.rotor_positions(), yaw_signs: p.yaw_signs(), p, inertia, inertia_inv }
    }

    pub fn params(&self) -> &QuadrotorParams {
        &self.p
    }

    /// Force (world frame) and moment (body frame) on the body, without gravity.
    pub fn wrench(&self, s: &RigidState, wind: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        let p = &self.p;
        let air_b = s.att.inverse_transform_vector(&(s.vel - wind));
        let mut force_b = Vector3::zeros();
        let mut moment_b = Vector3::zeros();
        for i in 0..4 {
            let w = s.rotors[i];
            let thrust = p.thrust_coefficient * w * w;
            let hub_air = air_b + s.rates.cross(&self.rotors[i]);
            let h = -w * p.rotor_drag * Vector3::new(hub_air.x, hub_air.y, 0.0);
            let f = Vector3::new(0.0, 0.0, thrust) + h;
            force_b += f;
            moment_b += self.rotors[i].cross(&f) + Vector3::new(0.0, 0.0, self.yaw_signs[i] * p.moment_constant * thrust);
        }
        let speed = air_b.norm();
        force_b -= speed * Vector3::new(p.body_drag[0] * air_b.x, p.body_drag[1] * air_b.y, p.body_drag[2] * air_b.z);
        (s.att * force_b, moment_b)
    }

    fn derivative(&self, s: &RigidState, cmd: &[f64; 4], wind: &Vector3<f64>) -> Derivative {
        let (force_w, moment_b) = self.wrench(s, wind);
        let acc = force_w / self.p.mass - Vector3::new(0.0, 0.0, G);
        let jw = self.inertia * s.rates;
        let rates = self.inertia_inv * (moment_b - s.rates.cross(&jw));
        let omega = Quaternion::from_imag(s.rates);
        let att = s.att.quaternion() * omega * 0.5;
        let mut rotors = [0.0; 4];
        for i in 0..4 {
            let tau = if cmd[i] >= s.rotors[i] { self.p.motor_tau_up_s } else { self.p.motor_tau_down_s };
            rotors[i] = (cmd[i] - s.rotors[i]) / tau;
        }
        Derivative { pos: s.vel, vel: acc, att, rates, rotors }
    }

    fn advanced(s: &RigidState, d: &Derivative, h: f64) -> RigidState {
        let q = s.att.quaternion() + d.att * h;
        let mut rotors = s.rotors;
        for i in 0..4 {
            rotors[i] += d.rotors[i] * h;
        }
        RigidState { pos: s.pos + d.pos * h, vel: s.vel + d.vel * h, att: UnitQuaternion::new_normalize(q), rates: s.rates + d.rates * h, rotors }
    }

    /// One classical Runge-Kutta step of `h` with the rotor speed commands held (clamped to
    /// the rotor speed limits) and the wind held.
    pub fn rk4(&self, s: &RigidState, cmd: &[f64; 4], wind: &Vector3<f64>, h: f64) -> RigidState {
        let mut c = *cmd;
        for x in &mut c {
            *x = x.clamp(self.p.rotor_speed_min, self.p.rotor_speed_max);
        }
        let k1 = self.derivative(s, &c, wind);
        let k2 = self.derivative(&Self::advanced(s, &k1, h / 2.0), &c, wind);
        let k3 = self.derivative(&Self::advanced(s, &k2, h / 2.0), &c, wind);
        let k4 = self.derivative(&Self::advanced(s, &k3, h), &c, wind);
        let q = s.att.quaternion() + (k1.att + k2.att * 2.0 + k3.att * 2.0 + k4.att) * (h / 6.0);
        let mut rotors = s.rotors;
        for i in 0..4 {
            rotors[i] = (rotors[i] + (k1.rotors[i] + 2.0 * k2.rotors[i] + 2.0 * k3.rotors[i] + k4.rotors[i]) * (h / 6.0)).clamp(self.p.rotor_speed_min, self.p.rotor_speed_max);
        }
        RigidState {
            pos: s.pos + (k1.pos + k2.pos * 2.0 + k3.pos * 2.0 + k4.pos) * (h / 6.0),
            vel: s.vel + (k1.vel + k2.vel * 2.0 + k3.vel * 2.0 + k4.vel) * (h / 6.0),
            att: UnitQuaternion::new_normalize(q),
            rates: s.rates + (k1.rates + k2.rates * 2.0 + k3.rates * 2.0 + k4.rates) * (h / 6.0),
            rotors,
        }
    }
}

/// The on-board cascade: position and velocity loops in the world frame, a tilt-limited
/// thrust vector, a quaternion attitude loop, a body-rate loop and the quad-X mixer.
#[derive(Clone, Debug)]
pub struct Controller {
    /// Integral of the velocity error, m.
    vel_integral: Vector3<f64>,
    /// The velocity at the last inner step (the D term acts on the measured acceleration, as
    /// PX4's does, not on setpoint steps).
    last_vel: Option<Vector3<f64>>,
    /// Yaw held when the setpoint gives none, rad.
    yaw_hold: Option<f64>,
    mixer_inv: Matrix4<f64>,
}

impl Controller {
    pub fn new(p: &QuadrotorParams) -> Controller {
        // [thrust, moment x, moment y, moment z] = M [f1 f2 f3 f4].
        let r = p.rotor_positions();
        let y = p.yaw_signs();
        let mut m = Matrix4::zeros();
        for i in 0..4 {
            m[(0, i)] = 1.0;
            m[(1, i)] = r[i].y;
            m[(2, i)] = -r[i].x;
            m[(3, i)] = y[i] * p.moment_constant;
        }
        let mixer_inv = m.try_inverse().expect("a quad X with a positive arm and moment constant has an invertible mixer");
        Controller { vel_integral: Vector3::zeros(), last_vel: None, yaw_hold: None, mixer_inv }
    }

    /// Forgets the integrators (on the ground, as an autopilot does while landed).
    pub fn reset(&mut self) {
        self.vel_integral = Vector3::zeros();
        self.last_vel = None;
    }

    /// The velocity setpoint: feed-forward plus the position loop per axis (an axis with
    /// neither is held still; non-finite fields count as missing), limited to the rules'
    /// speeds, and no climb at the ceiling.
    pub fn velocity_setpoint(&self, p: &QuadrotorParams, rules: &DroneRules, s: &RigidState, sp: &TrajectorySetpoint) -> Vector3<f64> {
        let gains = [p.control.pos_p_xy, p.control.pos_p_xy, p.control.pos_p_z];
        let mut v = crate::drone::setpoint_velocity(&s.pos, rules, sp, gains, rules.max_altitude);
        if s.pos.z >= rules.max_altitude {
            v.z = v.z.min(0.0);
        }
        v
    }

    /// Rotor speed commands for one inner step of `h` toward `v_sp`.
    pub fn rotor_commands(&mut self, p: &QuadrotorParams, rules: &DroneRules, s: &RigidState, v_sp: &Vector3<f64>, yaw_sp: Option<f64>, h: f64) -> [f64; 4] {
        let c = &p.control;
        let err = v_sp - s.vel;
        let d_err = self.last_vel.map(|v| (v - s.vel) / h).unwrap_or_else(Vector3::zeros);
        self.last_vel = Some(s.vel);
        let (kp, ki, kd) = (Vector3::new(c.vel_p_xy, c.vel_p_xy, c.vel_p_z), Vector3::new(c.vel_i_xy, c.vel_i_xy, c.vel_i_z), Vector3::new(c.vel_d_xy, c.vel_d_xy, c.vel_d_z));
        let acc_unlimited = kp.component_mul(&err) + ki.component_mul(&self.vel_integral) + kd.component_mul(&d_err);
        // Limits: the rules' acceleration horizontally and vertically.
        let a_max = rules.max_acceleration;
        let mut acc = acc_unlimited;
        if acc.xy().norm() > a_max {
            let k = a_max / acc.xy().norm();
            acc.x *= k;
            acc.y *= k;
        }
        acc.z = acc.z.clamp(-a_max, a_max);
        // Anti-windup by back-calculation, as PX4's velocity loop does: the error integrated
        // is less what the limits took off, in velocity units.
        let excess = acc_unlimited - acc;
        let arw = Vector3::new(excess.x / kp.x, excess.y / kp.y, excess.z / kp.z);
        self.vel_integral += (err - arw) * h;
        let mut force = p.mass * (acc + Vector3::new(0.0, 0.0, G));
        force.z = force.z.max(0.1 * p.mass * G);
        let tilt_max = c.tilt_max_deg.to_radians();
        let xy = force.xy().norm();
        if xy > force.z * tilt_max.tan() {
            let k = force.z * tilt_max.tan() / xy;
            force.x *= k;
            force.y *= k;
        }
        let yaw = match yaw_sp.filter(|y| y.is_finite()) {
            Some(y) => {
                self.yaw_hold = Some(y);
                y
            }
            None => *self.yaw_hold.get_or_insert_with(|| s.yaw()),
        };
        // Desired attitude: body z along the force, body x toward the yaw.
        let b3 = force.normalize();
        let c1 = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
        let b2 = b3.cross(&c1).normalize();
        let b1 = b2.cross(&b3);
        let r_des = nalgebra::Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[b1, b2, b3]));
        let q_des = UnitQuaternion::from_rotation_matrix(&r_des);
        let thrust = force.dot(&(s.att * Vector3::z())).max(0.0);
        // Attitude: the error rotation's vector part, shortest way round.
        let q_err = s.att.inverse() * q_des;
        let sign = if q_err.w >= 0.0 { 2.0 } else { -2.0 };
        let e = q_err.imag() * sign;
        let (rp_max, yaw_max) = (c.rate_max_rp_dps.to_radians(), c.rate_max_yaw_dps.to_radians());
        let rate_sp = Vector3::new((c.att_p_rp * e.x).clamp(-rp_max, rp_max), (c.att_p_rp * e.y).clamp(-rp_max, rp_max), (c.att_p_yaw * e.z).clamp(-yaw_max, yaw_max));
        let ang_acc = Vector3::new(c.rate_p_rp, c.rate_p_rp, c.rate_p_yaw).component_mul(&(rate_sp - s.rates));
        let j = Matrix3::from_diagonal(&Vector3::from(p.inertia));
        let moment = j * ang_acc + s.rates.cross(&(j * s.rates));
        self.mix(p, thrust, &moment)
    }

    /// Rotor forces for thrust and moments, then speeds. Roll and pitch come first: yaw is
    /// scaled back until every rotor is within its limits, and what remains is clamped.
    fn mix(&self, p: &QuadrotorParams, thrust: f64, moment: &Vector3<f64>) -> [f64; 4] {
        let (f_min, f_max) = (p.thrust_coefficient * p.rotor_speed_min.powi(2), p.thrust_coefficient * p.rotor_speed_max.powi(2));
        let base = self.mixer_inv * Vector4::new(thrust, moment.x, moment.y, 0.0);
        let yaw = self.mixer_inv * Vector4::new(0.0, 0.0, 0.0, moment.z);
        let mut k: f64 = 1.0;
        for i in 0..4 {
            let b = base[i].clamp(f_min, f_max);
            let hi = b + yaw[i];
            if hi > f_max && yaw[i] > 0.0 {
                k = k.min((f_max - b) / yaw[i]);
            } else if hi < f_min && yaw[i] < 0.0 {
                k = k.min((f_min - b) / yaw[i]);
            }
        }
        let k = k.clamp(0.0, 1.0);
        let mut out = [0.0; 4];
        for i in 0..4 {
            let f = (base[i] + k * yaw[i]).clamp(f_min, f_max);
            out[i] = (f / p.thrust_coefficient).sqrt();
        }
        out
    }
}

impl Controller {
    /// The rotor speed commands for one inner step of `h` toward the setpoint `sp`: the
    /// whole cascade, from the position loop down to the mixer.
    pub fn command(&mut self, p: &QuadrotorParams, rules: &DroneRules, s: &RigidState, sp: &TrajectorySetpoint, h: f64) -> [f64; 4] {
        let v_sp = self.velocity_setpoint(p, rules, s, sp);
        self.rotor_commands(p, rules, s, &v_sp, sp.yaw, h)
    }
}

/// The rigid body flown open loop: rotor speed command `k` held over step `k` of `h`, no
/// wind, no ground. The states after each step, the initial one first.
pub fn fly_open_loop(p: &QuadrotorParams, initial: RigidState, commands: &[[f64; 4]], h: f64) -> Vec<RigidState> {
    let body = RigidBody::new(p.clone());
    let mut out = vec![initial];
    for c in commands {
        let next = body.rk4(out.last().expect("starts with the initial state"), c, &Vector3::zeros(), h);
        out.push(next);
    }
    out
}

/// The rigid body flown by its on-board controller: setpoint `k` over step `k` of `h`, no
/// wind, no ground. The states after each step, the initial one first.
pub fn fly_closed_loop(p: &QuadrotorParams, rules: &DroneRules, initial: RigidState, setpoints: &[TrajectorySetpoint], h: f64) -> Vec<RigidState> {
    let body = RigidBody::new(p.clone());
    let mut ctrl = Controller::new(p);
    let mut out = vec![initial];
    for sp in setpoints {
        let s = out.last().expect("starts with the initial state");
        let cmd = ctrl.command(p, rules, s, sp, h);
        let next = body.rk4(s, &cmd, &Vector3::zeros(), h);
        out.push(next);
    }
    out
}

/// The quadrotor as a vehicle model: the world's body (position, velocity, yaw) stays in
/// step with the rigid body, whose attitude, rates and rotor speeds it keeps itself.
#[derive(Clone, Debug)]
pub struct Quadrotor {
    body: RigidBody,
    ctrl: Controller,
    state: Option<RigidState>,
    wind_rng: SimRng,
    gust: Vector3<f64>,
}

impl Quadrotor {
    /// A quadrotor of airframe `p` whose gusts are drawn from `wind_rng`.
    pub fn new(p: QuadrotorParams, wind_rng: SimRng) -> Quadrotor {
        let ctrl = Controller::new(&p);
        Quadrotor { body: RigidBody::new(p), ctrl, state: None, wind_rng, gust: Vector3::zeros() }
    }

    /// The rigid body's state (none before the first step).
    pub fn rigid_state(&self) -> Option<&RigidState> {
        self.state.as_ref()
    }
}

/// The wind over the next inner step of `h`: the mean plus the gusts, advanced one step
/// (first-order Gauss-Markov per axis) with draws from `rng`.
fn wind_step(w: &WindParams, rng: &mut SimRng, gust: &mut Vector3<f64>, h: f64) -> Vector3<f64> {
    if w.gust_std > 0.0 {
        let a = (-h / w.gust_time_s).exp();
        let s = w.gust_std * (1.0 - a * a).sqrt();
        for i in 0..3 {
            let n: f64 = rng.sample(StandardNormal);
            gust[i] = a * gust[i] + s * n;
        }
    }
    Vector3::from(w.mean) + *gust
}

impl VehicleModel for Quadrotor {
    fn name(&self) -> &'static str {
        "quadrotor"
    }

    fn step(&mut self, body: &mut Drone, rules: &DroneRules, sp: &TrajectorySetpoint, dt: f64, floor: f64) {
        // The world may have moved the body (a new game, a test): follow it.
        let mut s = match self.state.take() {
            Some(s) if s.pos == body.pos && s.vel == body.vel => s,
            _ => {
                self.ctrl.reset();
                RigidState { vel: body.vel, ..RigidState::at_rest(body.pos, body.yaw) }
            }
        };
        let h_max = self.body.params().step_s;
        let n = (dt / h_max).ceil().max(1.0) as usize;
        let h = dt / n as f64;
        let p = &self.body.p;
        for _ in 0..n {
            let v_sp = self.ctrl.velocity_setpoint(&p, rules, &s, sp);
            let on_ground = s.pos.z <= floor + 1e-9;
            let cmd = if on_ground && v_sp.z <= 0.0 {
                // Landed and not asked to climb: ground idle, as an autopilot's land detector
                // makes it; the integrators start again at the next take-off.
                self.ctrl.reset();
                [p.rotor_speed_min; 4]
            } else {
                self.ctrl.command(&p, rules, &s, sp, h)
            };
            let wind = wind_step(&p.wind, &mut self.wind_rng, &mut self.gust, h);
            s = self.body.rk4(&s, &cmd, &wind, h);
            if s.pos.z <= floor {
                // Ground (or a robot's top plate) contact: no sinking; while the rotors do not
                // lift the body off, it rests there level, not sliding.
                s.pos.z = floor;
                s.vel.z = s.vel.z.max(0.0);
                let (force, _) = self.body.wrench(&s, &wind);
                if force.z <= p.mass * G {
                    s.vel = Vector3::zeros();
                    s.rates = Vector3::zeros();
                    s.att = UnitQuaternion::from_euler_angles(0.0, 0.0, s.yaw());
                }
            }
        }
        body.pos = s.pos;
        body.vel = s.vel;
        body.yaw = s.yaw();
        self.state = Some(s);
    }

    fn boxed_clone(&self) -> Box<dyn VehicleModel> {
        Box::new(self.clone())
    }

    fn attitude(&self) -> Option<crate::drone::BodyAttitude> {
        self.state.as_ref().map(|s| crate::drone::BodyAttitude { attitude: s.att, rates: s.rates })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use game_model::rng::{stream, Stream};
    use game_model::Rules;
    use nalgebra::Vector2;

    fn quad() -> Quadrotor {
        Quadrotor::new(QuadrotorParams::x500(), stream(1, Stream::Wind, 0))
    }

    #[test]
    fn the_x500_is_checked_and_hovers_at_the_speed_its_thrust_gives() {
        let p = QuadrotorParams::x500();
        p.check().unwrap();
        // m g = 4 k w^2: 2.064 kg * 9.807 / (4 * 8.54858e-6), square-rooted.
        assert!((p.hover_rotor_speed() - 769.6).abs() < 0.5, "{}", p.hover_rotor_speed());
        let body = RigidBody::new(p.clone());
        let mut s = RigidState::at_rest(Vector3::new(0.0, 0.0, 5.0), 0.3);
        s.rotors = [p.hover_rotor_speed(); 4];
        for _ in 0..1000 {
            s = body.rk4(&s, &[p.hover_rotor_speed(); 4], &Vector3::zeros(), 0.002);
        }
        assert!((s.pos - Vector3::new(0.0, 0.0, 5.0)).norm() < 1e-9, "{:?}", s.pos);
        assert!((s.yaw() - 0.3).abs() < 1e-9);
    }

    #[test]
    fn a_rotor_pair_yaws_the_body_the_way_its_drag_torque_turns_it() {
        // Rotors 1 and 2 turn counter-clockwise: speeding them up turns the body clockwise.
        let p = QuadrotorParams::x500();
        let body = RigidBody::new(p.clone());
        let w = p.hover_rotor_speed();
        let mut s = RigidState::at_rest(Vector3::new(0.0, 0.0, 5.0), 0.0);
        s.rotors = [w; 4];
        let cmd = [w * 1.05, w * 1.05, w * 0.95, w * 0.95];
        for _ in 0..100 {
            s = body.rk4(&s, &cmd, &Vector3::zeros(), 0.002);
        }
        assert!(s.rates.z < -0.01, "{:?}", s.rates);
        assert!(s.rates.x.abs() < 1e-9 && s.rates.y.abs() < 1e-9, "{:?}", s.rates);
    }

    #[test]
    fn takes_off_flies_to_a_setpoint_within_the_rules_and_holds_it() {
        let rules = Rules::paper().drone;
        let mut q = quad();
        let mut d = Drone::landed_at(Vector2::new(0.0, 0.0));
        let sp = TrajectorySetpoint::hold(0.0, Vector3::new(6.0, 2.0, 1.5));
        let mut vmax: f64 = 0.0;
        let mut tilt_max: f64 = 0.0;
        for _ in 0..500 {
            q.step(&mut d, &rules, &sp, 0.02, 0.0);
            vmax = vmax.max(d.vel.xy().norm());
            let z = q.rigid_state().unwrap().att * Vector3::z();
            tilt_max = tilt_max.max(z.z.acos());
        }
        assert!((d.pos - Vector3::new(6.0, 2.0, 1.5)).norm() < 0.01, "{:?}", d.pos);
        assert!(d.vel.norm() < 0.01, "{:?}", d.vel);
        assert!(vmax <= rules.max_horizontal_speed * 1.05, "{vmax}");
        assert!(tilt_max <= 45f64.to_radians() + 1e-6, "{}", tilt_max.to_degrees());
        assert!(tilt_max > 5f64.to_radians(), "a body that flies sideways tilts: {}", tilt_max.to_degrees());
    }

    #[test]
    fn lands_and_rests_on_the_floor_without_sliding() {
        let rules = Rules::paper().drone;
        let mut q = quad();
        let mut d = Drone::landed_at(Vector2::new(3.0, 3.0));
        let up = TrajectorySetpoint::hold(0.0, Vector3::new(3.0, 3.0, 1.0));
        for _ in 0..300 {
            q.step(&mut d, &rules, &up, 0.02, 0.0);
        }
        assert!((d.pos.z - 1.0).abs() < 0.02);
        let down = TrajectorySetpoint { t: 0.0, position: [Some(3.0), Some(3.0), None], velocity: [None, None, Some(-0.8)], yaw: None };
        for _ in 0..300 {
            q.step(&mut d, &rules, &down, 0.02, 0.0);
        }
        assert_eq!(d.pos.z, 0.0);
        assert_eq!(d.vel, Vector3::zeros());
        let s = q.rigid_state().unwrap();
        assert!(s.rotors.iter().all(|&w| w < 1.0), "ground idle: {:?}", s.rotors);
        assert!((d.pos.xy() - Vector2::new(3.0, 3.0)).norm() < 0.05, "{:?}", d.pos);
    }

    #[test]
    fn gusts_push_the_body_and_the_same_seed_gives_the_same_flight() {
        let rules = Rules::paper().drone;
        let mut p = QuadrotorParams::x500();
        p.wind = WindParams { mean: [2.0, 0.0, 0.0], gust_std: 1.0, gust_time_s: 1.0 };
        let fly = |seed: u64| {
            let mut q = Quadrotor::new(p.clone(), stream(seed, Stream::Wind, 0));
            let mut d = Drone::landed_at(Vector2::new(0.0, 0.0));
            let sp = TrajectorySetpoint::hold(0.0, Vector3::new(0.0, 0.0, 1.5));
            let mut worst: f64 = 0.0;
            for k in 0..500 {
                q.step(&mut d, &rules, &sp, 0.02, 0.0);
                if k > 200 {
                    worst = worst.max(d.pos.xy().norm());
                }
            }
            (d.pos, worst)
        };
        let (a, worst) = fly(7);
        assert_eq!(a, fly(7).0);
        assert_ne!(a, fly(8).0);
        assert!(worst > 0.02, "the gusts moved the hover: {worst}");
        assert!(worst < 1.0, "the position loop holds against them: {worst}");
    }

    #[test]
    fn non_finite_setpoint_fields_are_not_controlled() {
        let rules = Rules::paper().drone;
        let mut q = quad();
        let mut d = Drone::landed_at(Vector2::new(1.0, 1.0));
        let sp = TrajectorySetpoint { t: 0.0, position: [Some(f64::NAN), None, Some(1.0)], velocity: [None, Some(f64::INFINITY), None], yaw: Some(f64::NAN) };
        for _ in 0..300 {
            q.step(&mut d, &rules, &sp, 0.02, 0.0);
        }
        let s = q.rigid_state().unwrap();
        assert!(d.pos.iter().chain(d.vel.iter()).chain(s.rotors.iter()).all(|x| x.is_finite()), "{d:?} {s:?}");
        assert!((d.pos.z - 1.0).abs() < 0.05, "{:?}", d.pos);
        assert!((d.pos.xy() - Vector2::new(1.0, 1.0)).norm() < 0.05, "held still where nothing is controlled: {:?}", d.pos);
    }

    #[test]
    fn bad_airframes_are_named() {
        let mut p = QuadrotorParams::x500();
        p.mass = 10.0;
        assert!(p.check().unwrap_err().contains("does not lift"));
        let mut p = QuadrotorParams::x500();
        p.inertia[2] = f64::NAN;
        assert!(p.check().unwrap_err().contains("inertia[2]"));
        let mut p = QuadrotorParams::x500();
        p.control.tilt_max_deg = 95.0;
        assert!(p.check().unwrap_err().contains("tilt_max_deg"));
    }
}
