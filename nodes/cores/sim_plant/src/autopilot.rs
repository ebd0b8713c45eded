//! A flight stack's behaviour around the simulated drone, so the bridges run end to end
//! here: arming rules, modes (hold, take-off, land, offboard/guided), the land detector,
//! and the loss of the external setpoint stream. Two rule sets, from the stacks' docs:
//!
//! PX4 (v1.15 to 1.18): offboard is available while an `OffboardControlMode` with a control
//! flag set came within `COM_OF_LOSS_T` (default 1 s) and, for position or velocity control,
//! the local position is valid (commander's offboardCheck.cpp; the docs' "more than 2 Hz" is
//! the rate that keeps it so); PX4 arms in or switches to offboard only then, and losing it
//! starts the offboard-loss failsafe, whose action `COM_OBL_RC_ACT` we configure to Hold
//! (with no RC, PX4 cannot go to Position mode). Arming without RC (rcAndDataLinkCheck.cpp):
//! no RC is a lost RC signal unless `COM_RC_IN_MODE` is 4 (stick input disabled), and a lost
//! RC signal, or `NAV_DLL_ACT` > 0, requires a ground-station link, without which arming is
//! refused ("No connection to the ground control station"). The vehicle here has neither RC
//! nor a ground station, so it flies with `COM_RC_IN_MODE` 4 and `NAV_DLL_ACT` 0, as a real
//! one must. <https://docs.px4.io/main/en/advanced_config/land_detector.html>: landing
//! is detected after the vehicle stays on the ground for the trigger time, and
//! `COM_DISARM_LAND` (default 2 s; zero or negative disables it, in every mode) disarms it
//! after touchdown; we run with it disabled, so the head-block touchdowns of the game keep
//! the vehicle armed, offboard setpoints above the ground lift it off again, and after the
//! final landing the supervisor disarms it. `COM_DISARM_PRFLT` (default 10 s)
//! disarms a vehicle armed on the ground that does not take off.
//! <https://docs.px4.io/v1.16/en/flight_modes_mc/takeoff.html>: Takeoff climbs to
//! `MIS_TAKEOFF_ALT` (default 2.5 m) above the current altitude when `VEHICLE_CMD_NAV_TAKEOFF`
//! gives no altitude (param7 NaN; a finite one is AMSL, navigator/takeoff.cpp), then holds
//! (Hold mode);
//! <https://docs.px4.io/main/en/flight_modes_mc/land.html>: Land descends at
//! `MPC_LAND_SPEED` (default 0.7 m/s).
//!
//! ArduPilot Copter, <https://ardupilot.org/copter/docs/ac2_guidedmode.html> and
//! <https://ardupilot.org/dev/docs/copter-commands-in-guided-mode.html>: in GUIDED the vehicle
//! arms, takes off with `MAV_CMD_NAV_TAKEOFF` (position targets do not lift a landed
//! vehicle: a landed vehicle stays at ground idle), then follows
//! `SET_POSITION_TARGET_LOCAL_NED`; a velocity target not renewed for `GUID_TIMEOUT`
//! (default 3 s) is zeroed, so the vehicle stops where it is, staying in GUIDED (position
//! targets do not time out; ArduCopter mode_guided.cpp).
//! <https://ardupilot.org/copter/docs/arming_the_motors.html>: `DISARM_DELAY` (default 10 s,
//! 0 disables) disarms a landed vehicle; we run with it at 0 for the head-block touchdowns,
//! and take off again with `MAV_CMD_NAV_TAKEOFF` after each.
//! <https://ardupilot.org/copter/docs/land-mode.html>: LAND descends at `LAND_SPEED`
//! (default 0.5 m/s) and disarms on touchdown.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use game_model::TrajectorySetpoint;

use crate::Drone;

/// Which flight-stack firmware the autopilot emulates (its rules).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Firmware {
    Px4,
    Ardupilot,
}

/// The parameters of the emulated stack that the game depends on, named as the stack names
/// them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AutopilotParams {
    /// PX4 COM_RC_IN_MODE: 4 disables stick input (no RC needed); 0..3 and 5, 6 expect RC
    /// or a joystick, whose absence then requires a ground-station link to arm.
    pub com_rc_in_mode: u8,
    /// PX4 NAV_DLL_ACT: the data-link-loss action; above 0 a ground-station link is required.
    pub nav_dll_act: u8,
    /// Whether an RC receiver (or a joystick over MAVLink) gives stick input.
    pub rc: bool,
    /// Whether a ground station's MAVLink link is up (the uXRCE-DDS agent is not one).
    pub gcs_link: bool,
    /// PX4 COM_SPOOLUP_TIME: after arming the vehicle does not move for this long, s.
    pub spoolup_s: f64,
    /// PX4 MPC_TKO_RAMP_T: a take-off from the ground (detected landed) ramps the upward
    /// speed limit over this long, s (0: no ramp).
    pub takeoff_ramp_s: f64,
    /// PX4 MPC_TKO_SPEED: the take-off climb rate the ramp ends at, m/s.
    pub takeoff_speed: f64,
    /// PX4 MPC_Z_VEL_P_ACC: the ramp starts at -g / this (pressing down), 1/s.
    pub z_vel_p_acc: f64,
    /// PX4 COM_OF_LOSS_T / ArduPilot GUID_TIMEOUT: the external stream's loss time, s.
    pub stream_loss_s: f64,
    /// PX4 COM_DISARM_LAND / ArduPilot DISARM_DELAY: disarm this long after touchdown, s;
    /// negative (PX4) or zero (ArduPilot): never.
    pub disarm_land_s: f64,
    /// PX4 COM_DISARM_PRFLT: disarm when armed on the ground this long without taking off, s;
    /// zero or negative (-1 in PX4's parameter reference) disables it.
    pub disarm_preflight_s: f64,
    /// Land detector trigger time: on the ground, not climbing, this long, s.
    pub land_trigger_s: f64,
    /// PX4 MIS_TAKEOFF_ALT: take-off altitude when the command gives none, m.
    pub takeoff_alt: f64,
    /// PX4 MPC_LAND_SPEED / ArduPilot LAND_SPEED, m/s.
    pub land_speed: f64,
    /// Take-off and hold climb/position accuracy: within this the climb is done, m.
    pub acceptance: f64,
    /// The battery at power-on, 0..1 (PX4 battery_status.remaining, MAVLink
    /// SYS_STATUS.battery_remaining / 100).
    pub battery_start: f64,
    /// Armed time that empties a full battery, s (a linear model: the game's loads are alike).
    pub endurance_s: f64,
}

impl Default for AutopilotParams {
    fn default() -> Self {
        AutopilotParams::for_stack(Firmware::Px4)
    }
}

impl AutopilotParams {
    /// The documented defaults, but for the land-disarm time, which the game needs disabled,
    /// and PX4's COM_RC_IN_MODE (default 3), 4 as a vehicle with no RC needs it.
    pub fn for_stack(stack: Firmware) -> AutopilotParams {
        let (com_rc_in_mode, nav_dll_act, rc, gcs_link) = (4, 0, false, false);
        let (takeoff_speed, z_vel_p_acc) = (1.5, 4.0);
        match stack {
            Firmware::Px4 => AutopilotParams { com_rc_in_mode, nav_dll_act, rc, gcs_link, spoolup_s: 1.0, takeoff_ramp_s: 3.0, takeoff_speed, z_vel_p_acc, stream_loss_s: 1.0, disarm_land_s: -1.0, disarm_preflight_s: 10.0, land_trigger_s: 1.0, takeoff_alt: 2.5, land_speed: 0.7, acceptance: 0.1, battery_start: 1.0, endurance_s: 1200.0 },
            Firmware::Ardupilot => AutopilotParams { com_rc_in_mode, nav_dll_act, rc, gcs_link, spoolup_s: 0.0, takeoff_ramp_s: 0.0, takeoff_speed, z_vel_p_acc, stream_loss_s: 3.0, disarm_land_s: 0.0, disarm_preflight_s: 10.0, land_trigger_s: 1.0, takeoff_alt: 2.5, land_speed: 0.5, acceptance: 0.1, battery_start: 1.0, endurance_s: 1200.0 },
        }
    }

    pub fn validate(&self) -> Result<(), String> {
        let checks = [
            ("com_rc_in_mode", f64::from(self.com_rc_in_mode), 0.0, 6.0),
            ("nav_dll_act", f64::from(self.nav_dll_act), 0.0, 7.0),
            ("spoolup_s", self.spoolup_s, 0.0, 30.0),
            ("takeoff_ramp_s", self.takeoff_ramp_s, 0.0, 5.0),
            ("takeoff_speed", self.takeoff_speed, 0.1, 10.0),
            ("z_vel_p_acc", self.z_vel_p_acc, 0.5, 15.0),
            ("stream_loss_s", self.stream_loss_s, 0.05, 60.0),
            ("disarm_land_s", self.disarm_land_s, -1.0, 600.0),
            ("disarm_preflight_s", self.disarm_preflight_s, -1.0, 600.0),
            ("land_trigger_s", self.land_trigger_s, 0.0, 10.0),
            ("takeoff_alt", self.takeoff_alt, 0.2, 100.0),
            ("land_speed", self.land_speed, 0.05, 5.0),
            ("acceptance", self.acceptance, 0.01, 2.0),
            ("battery_start", self.battery_start, 0.0, 1.0),
            ("endurance_s", self.endurance_s, 1.0, 1e6),
        ];
        for (name, v, lo, hi) in checks {
            if !(lo..=hi).contains(&v) {
                return Err(format!("autopilot.{name} = {v} is outside [{lo}, {hi}]"));
            }
        }
        Ok(())
    }
}

/// The stack's flight mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Mode {
    /// On the ground, not flying anything (PX4: Position mode with no RC; ArduPilot: STABILIZE).
    Idle,
    /// PX4 Hold (AUTO_LOITER), ArduPilot LOITER.
    Hold,
    /// PX4 AUTO_TAKEOFF. (ArduPilot takes off inside GUIDED.)
    Takeoff,
    Land,
    /// PX4 Offboard, ArduPilot GUIDED.
    Offboard,
}

/// A command as the stack receives it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Command {
    Arm,
    Disarm,
    /// Take off to this altitude above the ground (None: the stack's default).
    Takeoff(Option<f64>),
    SetMode(Mode),
}

/// Why a command was refused (the stack's ack says "denied" or "temporarily rejected").
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Refusal {
    #[error("offboard needs an OffboardControlMode with a control flag set in the last {0} s (COM_OF_LOSS_T) and a valid local position")]
    NoOffboardStream(f64),
    #[error("No connection to the ground control station: with no RC a data link is required unless COM_RC_IN_MODE is 4 (it is {com_rc_in_mode}), and NAV_DLL_ACT {nav_dll_act} > 0 requires one")]
    NoDataLink { com_rc_in_mode: u8, nav_dll_act: u8 },
    #[error("refused while disarmed")]
    Disarmed,
    #[error("refused while flying")]
    InAir,
    #[error("take-off needs the guided mode (ArduPilot) or a disarmed-to-armed vehicle on the ground")]
    NotOnGround,
    #[error("command {0} is not supported")]
    Unsupported(u32),
}

/// The emulated flight stack.
#[derive(Clone, Debug)]
pub struct Autopilot {
    stack: Firmware,
    params: AutopilotParams,
    pub armed: bool,
    pub mode: Mode,
    /// The land detector's output.
    pub landed: bool,
    /// PX4: when the last OffboardControlMode with a control flag set came.
    last_ocm: Option<f64>,
    /// PX4: the local position estimate is valid (the simulated estimator's always is).
    local_position_valid: bool,
    /// PX4: when the take-off ramp began (its state machine's rampup; none in flight).
    ramp_from: Option<f64>,
    last_target: Option<TrajectorySetpoint>,
    last_target_t: f64,
    armed_at: f64,
    on_ground_since: Option<f64>,
    /// Where hold, take-off and land fly to.
    anchor: Vector3<f64>,
    /// ArduPilot: the GUIDED target timed out: holding where it was.
    stream_lost: bool,
    /// Set on a failsafe, for the status report.
    pub failsafe: bool,
    /// Armed time so far, s (drains the battery).
    armed_s: f64,
    last_update: f64,
}

impl Autopilot {
    pub fn new(stack: Firmware, params: AutopilotParams, drone: &Drone) -> Autopilot {
        Autopilot {
            stack,
            params,
            armed: false,
            mode: Mode::Idle,
            landed: true,
            last_ocm: None,
            local_position_valid: true,
            ramp_from: None,
            last_target: None,
            last_target_t: f64::NEG_INFINITY,
            armed_at: 0.0,
            on_ground_since: Some(0.0),
            anchor: drone.pos,
            stream_lost: false,
            failsafe: false,
            armed_s: 0.0,
            last_update: 0.0,
        }
    }

    /// The battery's charge left, 0..1.
    pub fn battery(&self) -> f64 {
        (self.params.battery_start - self.armed_s / self.params.endurance_s).max(0.0)
    }

    /// PX4's offboard signal at t: a recent `OffboardControlMode` with a control flag, and a
    /// valid local position.
    fn offboard_available(&self, t: f64) -> bool {
        self.last_ocm.is_some_and(|at| t < at + self.params.stream_loss_s) && self.local_position_valid
    }

    /// PX4: an `OffboardControlMode` received at t; `controls`: one of its control flags is set
    /// (one with none is no offboard signal).
    pub fn heartbeat(&mut self, t: f64, controls: bool) {
        if controls {
            self.last_ocm = Some(t);
        }
    }

    /// PX4's RC and data-link arming check (rcAndDataLinkCheck.cpp).
    fn data_link_check(&self) -> Result<(), Refusal> {
        let p = &self.params;
        let rc_signal_lost = !p.rc && p.com_rc_in_mode != 4;
        if (rc_signal_lost || p.nav_dll_act > 0) && !p.gcs_link {
            return Err(Refusal::NoDataLink { com_rc_in_mode: p.com_rc_in_mode, nav_dll_act: p.nav_dll_act });
        }
        Ok(())
    }

    /// An external setpoint (PX4 TrajectorySetpoint, ArduPilot position target), in the world frame.
    pub fn target(&mut self, t: f64, sp: TrajectorySetpoint) {
        self.last_target = Some(sp);
        self.last_target_t = t;
        self.stream_lost = false;
    }

    /// A command at t; Ok when the stack accepts it.
    pub fn command(&mut self, t: f64, cmd: Command, drone: &Drone) -> Result<(), Refusal> {
        let streaming = self.offboard_available(t);
        match cmd {
            Command::Arm => {
                if self.stack == Firmware::Px4 && !self.armed {
                    self.data_link_check()?;
                }
                if self.stack == Firmware::Px4 && self.mode == Mode::Offboard && !streaming {
                    return Err(Refusal::NoOffboardStream(self.params.stream_loss_s));
                }
                if !self.armed {
                    self.armed = true;
                    self.armed_at = t;
                }
            }
            Command::Disarm => {
                if self.armed && !self.landed {
                    return Err(Refusal::InAir);
                }
                self.armed = false;
                self.mode = Mode::Idle;
            }
            Command::Takeoff(alt) => {
                if !self.armed {
                    return Err(Refusal::Disarmed);
                }
                let alt = alt.filter(|a| a.is_finite() && *a > 0.0).unwrap_or(self.params.takeoff_alt);
                match self.stack {
                    Firmware::Px4 => {
                        self.mode = Mode::Takeoff;
                        // A take-off under way keeps its ramp: the command repeated (as the
                        // supervisor repeats it until the vehicle is up) does not restart it.
                        if drone.pos.z <= 0.02 && self.ramp_from.is_none() {
                            self.ramp_from = Some(self.ramp_start(t));
                        }
                    }
                    Firmware::Ardupilot if self.mode != Mode::Offboard => return Err(Refusal::NotOnGround),
                    Firmware::Ardupilot => self.last_target = None,
                }
                self.anchor = Vector3::new(drone.pos.x, drone.pos.y, alt);
                self.landed = false;
                self.on_ground_since = None;
            }
            Command::SetMode(Mode::Offboard) => {
                if self.stack == Firmware::Px4 && !streaming {
                    return Err(Refusal::NoOffboardStream(self.params.stream_loss_s));
                }
                self.mode = Mode::Offboard;
                self.failsafe = false;
            }
            Command::SetMode(m) => {
                if !self.armed && m != Mode::Idle {
                    return Err(Refusal::Disarmed);
                }
                self.anchor = match m {
                    Mode::Land => Vector3::new(drone.pos.x, drone.pos.y, 0.0),
                    _ => drone.pos,
                };
                self.mode = m;
            }
        }
        Ok(())
    }

    /// PX4: a take-off wanted at t ramps once the motors have spooled up.
    fn ramp_start(&self, t: f64) -> f64 {
        t.max(self.armed_at + self.params.spoolup_s)
    }

    /// What the drone flies this step (in the world frame).
    pub fn control(&self, t: f64, drone: &Drone) -> TrajectorySetpoint {
        let down = |xy: Vector3<f64>, speed: f64| TrajectorySetpoint { t, position: [Some(xy.x), Some(xy.y), None], velocity: [None, None, Some(-speed)], yaw: None };
        if !self.armed {
            return down(drone.pos, 0.5);
        }
        let sp = self.flown(t, drone, &down);
        // PX4's take-off (mc_pos_control Takeoff.cpp): idle until spooled up and the ramp
        // begins; then the upward speed limit ramps from -g / MPC_Z_VEL_P_ACC to
        // MPC_TKO_SPEED over MPC_TKO_RAMP_T, the climb closing the altitude error at
        // MPC_Z_P (1/s).
        match self.ramp_from {
            Some(r) if self.stack == Firmware::Px4 && t < r => down(drone.pos, 0.5),
            Some(r) if self.stack == Firmware::Px4 && t < r + self.params.takeoff_ramp_s => {
                let v0 = -9.81 / self.params.z_vel_p_acc;
                let limit = v0 + (self.params.takeoff_speed - v0) * (t - r) / self.params.takeoff_ramp_s;
                let z = sp.position[2].unwrap_or(drone.pos.z + sp.velocity[2].unwrap_or(0.0));
                let vz = (z - drone.pos.z).min(limit);
                TrajectorySetpoint { t, position: [sp.position[0], sp.position[1], None], velocity: [sp.velocity[0], sp.velocity[1], Some(vz)], yaw: sp.yaw }
            }
            _ => sp,
        }
    }

    /// The mode's setpoint of an armed vehicle.
    fn flown(&self, t: f64, drone: &Drone, down: &dyn Fn(Vector3<f64>, f64) -> TrajectorySetpoint) -> TrajectorySetpoint {
        match self.mode {
            Mode::Idle => down(drone.pos, 0.5),
            Mode::Hold | Mode::Takeoff => TrajectorySetpoint::hold(t, self.anchor),
            Mode::Land => down(self.anchor, self.params.land_speed),
            Mode::Offboard => match &self.last_target {
                // ArduPilot: a landed vehicle in GUIDED stays down until a take-off command,
                // and a timed-out target becomes a stop where the vehicle was.
                _ if self.stack == Firmware::Ardupilot && self.landed => down(drone.pos, 0.5),
                _ if self.stream_lost => TrajectorySetpoint::hold(t, self.anchor),
                Some(sp) => TrajectorySetpoint { t, ..sp.clone() },
                None => TrajectorySetpoint::hold(t, self.anchor),
            },
        }
    }

    /// After the world stepped to t: the land detector, mode completion, auto-disarm and
    /// the stream-loss failsafe.
    pub fn update(&mut self, t: f64, drone: &Drone) {
        if self.armed {
            self.armed_s += (t - self.last_update).max(0.0);
        }
        self.last_update = t;
        let on_ground = drone.pos.z <= 0.02 && drone.vel.z.abs() < 0.1;
        let climbing = match self.mode {
            Mode::Takeoff => true,
            Mode::Offboard if !(self.stack == Firmware::Ardupilot && self.landed) => self.last_target.as_ref().is_some_and(|sp| sp.position[2].is_some_and(|z| z > 0.05) || sp.velocity[2].is_some_and(|v| v > 0.0)),
            _ => false,
        };
        // PX4's take-off state machine: a climb wanted while detected landed starts the ramp
        // (once spooled up); it ends when the ramp time has run.
        if self.stack == Firmware::Px4 && self.params.takeoff_ramp_s > 0.0 {
            if self.armed && self.landed && climbing && self.ramp_from.is_none() {
                self.ramp_from = Some(self.ramp_start(t));
            }
            if self.ramp_from.is_some_and(|r| t >= r + self.params.takeoff_ramp_s) || !self.armed {
                self.ramp_from = None;
            }
        }
        if on_ground && !climbing {
            let since = *self.on_ground_since.get_or_insert(t);
            if t - since >= self.params.land_trigger_s {
                self.landed = true;
            }
        } else {
            self.on_ground_since = None;
            if !on_ground {
                self.landed = false;
            }
        }
        if self.mode == Mode::Takeoff && (drone.pos.z - self.anchor.z).abs() <= self.params.acceptance {
            self.mode = Mode::Hold;
        }
        if self.armed && self.landed {
            let since = self.on_ground_since.unwrap_or(t);
            // PX4: COM_DISARM_LAND <= 0 disables the disarm on landing in every mode, Land
            // included (the supervisor disarms). ArduPilot: LAND always disarms on
            // touchdown; elsewhere DISARM_DELAY > 0 does.
            let delay = match self.stack {
                Firmware::Px4 => (self.params.disarm_land_s > 0.0).then_some(self.params.disarm_land_s),
                Firmware::Ardupilot if self.mode == Mode::Land => Some(0.0),
                Firmware::Ardupilot => (self.params.disarm_land_s > 0.0).then_some(self.params.disarm_land_s),
            };
            let never_flew = self.params.disarm_preflight_s > 0.0 && self.mode != Mode::Land && t - self.armed_at >= self.params.disarm_preflight_s && since <= self.armed_at + 1e-9;
            if delay.is_some_and(|d| t - since >= d) || never_flew {
                self.armed = false;
                self.mode = Mode::Idle;
            }
        }
        if self.mode == Mode::Offboard && self.armed && !self.stream_lost {
            let last = match self.stack {
                Firmware::Px4 => self.last_ocm.unwrap_or(f64::NEG_INFINITY),
                // GUID_TIMEOUT applies to velocity targets only.
                Firmware::Ardupilot if self.last_target.as_ref().is_some_and(|sp| sp.velocity.iter().any(Option::is_some)) => self.last_target_t,
                Firmware::Ardupilot => f64::INFINITY,
            };
            if t - last > self.params.stream_loss_s {
                self.failsafe = true;
                self.anchor = drone.pos;
                match self.stack {
                    Firmware::Px4 => self.mode = Mode::Hold,
                    Firmware::Ardupilot => self.stream_lost = true,
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use game_model::Rules;
    use nalgebra::Vector2;

    /// Flies the drone under the autopilot for `secs` at 50 Hz, calling `each(t, ap)` first.
    fn run(ap: &mut Autopilot, d: &mut Drone, t0: f64, secs: f64, mut each: impl FnMut(f64, &mut Autopilot)) -> f64 {
        let rules = Rules::paper().drone;
        let mut t = t0;
        for _ in 0..(secs * 50.0).round() as usize {
            each(t, ap);
            let sp = ap.control(t, d);
            d.step(&rules, &sp, 0.02, 0.0);
            t += 0.02;
            ap.update(t, d);
        }
        t
    }

    #[test]
    fn px4_refuses_offboard_without_the_stream_and_fails_safe_when_it_stops() {
        let mut d = Drone::landed_at(Vector2::new(1.0, 1.0));
        let mut ap = Autopilot::new(Firmware::Px4, AutopilotParams::for_stack(Firmware::Px4), &d);
        assert_eq!(ap.command(0.0, Command::SetMode(Mode::Offboard), &d), Err(Refusal::NoOffboardStream(1.0)));
        let t = run(&mut ap, &mut d, 0.0, 1.0, |t, ap| ap.heartbeat(t, true));
        ap.command(t, Command::Arm, &d).unwrap();
        ap.command(t, Command::Takeoff(Some(1.5)), &d).unwrap();
        let t = run(&mut ap, &mut d, t, 8.0, |t, ap| ap.heartbeat(t, true));
        assert_eq!(ap.mode, Mode::Hold, "take-off ends in Hold");
        assert!((d.pos.z - 1.5).abs() < 0.15, "z {}", d.pos.z);
        ap.command(t, Command::SetMode(Mode::Offboard), &d).unwrap();
        let target = TrajectorySetpoint::hold(t, Vector3::new(3.0, 1.0, 1.5));
        let t = run(&mut ap, &mut d, t, 5.0, |t, ap| {
            ap.heartbeat(t, true);
            ap.target(t, target.clone());
        });
        assert!((d.pos.x - 3.0).abs() < 0.1, "offboard flew to x {}", d.pos.x);
        // The stream stops: after COM_OF_LOSS_T (1 s), and not before, Hold.
        let stop = t;
        let mut left = None;
        run(&mut ap, &mut d, t, 2.0, |t, ap| {
            if ap.mode != Mode::Offboard && left.is_none() {
                left = Some(t - stop);
            }
        });
        let left = left.expect("stayed in offboard");
        assert!((0.99..1.1).contains(&left), "left offboard {left} s after the stream stopped");
        assert_eq!(ap.mode, Mode::Hold);
        assert!(ap.failsafe);
    }

    #[test]
    fn touchdown_keeps_px4_armed_and_land_mode_lands_for_the_supervisor_to_disarm() {
        let mut d = Drone::landed_at(Vector2::new(1.0, 1.0));
        let mut ap = Autopilot::new(Firmware::Px4, AutopilotParams::for_stack(Firmware::Px4), &d);
        let t = run(&mut ap, &mut d, 0.0, 1.0, |t, ap| ap.heartbeat(t, true));
        ap.command(t, Command::SetMode(Mode::Offboard), &d).unwrap();
        ap.command(t, Command::Arm, &d).unwrap();
        let up = TrajectorySetpoint::hold(t, Vector3::new(1.0, 1.0, 1.0));
        // Spool-up (1 s) and the take-off ramp (lift-off about 2.9 s after arming) first.
        let t = run(&mut ap, &mut d, t, 7.0, |t, ap| {
            ap.heartbeat(t, true);
            ap.target(t, up.clone());
        });
        assert!(d.pos.z > 0.9 && !ap.landed);
        let touch = TrajectorySetpoint { t, position: [Some(1.0), Some(1.0), None], velocity: [None, None, Some(-0.5)], yaw: None };
        let t = run(&mut ap, &mut d, t, 6.0, |t, ap| {
            ap.heartbeat(t, true);
            ap.target(t, touch.clone());
        });
        assert!(ap.landed && ap.armed, "landed {} armed {}", ap.landed, ap.armed);
        let t = run(&mut ap, &mut d, t, 4.0, |t, ap| {
            ap.heartbeat(t, true);
            ap.target(t, up.clone());
        });
        assert!(d.pos.z > 0.9, "took off again from a touchdown: z {}", d.pos.z);
        ap.command(t, Command::SetMode(Mode::Land), &d).unwrap();
        let t = run(&mut ap, &mut d, t, 6.0, |t, ap| ap.heartbeat(t, true));
        assert!(ap.landed && ap.armed, "COM_DISARM_LAND < 0: Land mode lands and stays armed");
        ap.command(t, Command::Disarm, &d).unwrap();
        assert!(!ap.armed);
    }

    #[test]
    fn ardupilot_needs_guided_and_a_takeoff_command_and_stops_when_targets_stop() {
        let mut d = Drone::landed_at(Vector2::new(1.0, 1.0));
        let mut ap = Autopilot::new(Firmware::Ardupilot, AutopilotParams::for_stack(Firmware::Ardupilot), &d);
        assert_eq!(ap.command(0.0, Command::SetMode(Mode::Hold), &d), Err(Refusal::Disarmed));
        ap.command(0.0, Command::Arm, &d).unwrap();
        assert_eq!(ap.command(0.0, Command::Takeoff(Some(1.5)), &d), Err(Refusal::NotOnGround));
        ap.command(0.0, Command::SetMode(Mode::Offboard), &d).unwrap();
        let target = TrajectorySetpoint { velocity: [Some(0.0); 3], ..TrajectorySetpoint::hold(0.0, Vector3::new(3.0, 1.0, 1.5)) };
        let t = run(&mut ap, &mut d, 0.0, 2.0, |t, ap| ap.target(t, target.clone()));
        assert!(d.pos.z < 0.05, "a position target lifted a landed GUIDED vehicle");
        ap.command(t, Command::Takeoff(Some(1.5)), &d).unwrap();
        let t = run(&mut ap, &mut d, t, 6.0, |t, ap| ap.target(t, target.clone()));
        assert!((d.pos - Vector3::new(3.0, 1.0, 1.5)).norm() < 0.15, "at {:?}", d.pos);
        let stop = d.pos;
        run(&mut ap, &mut d, t, 5.0, |_, _| {});
        assert_eq!(ap.mode, Mode::Offboard, "GUID_TIMEOUT stops the vehicle in GUIDED");
        assert!(ap.failsafe && (d.pos - stop).norm() < 0.3);
    }

    #[test]
    fn an_armed_vehicle_that_never_takes_off_disarms_and_one_in_the_air_refuses_disarm() {
        let mut d = Drone::landed_at(Vector2::new(1.0, 1.0));
        let mut ap = Autopilot::new(Firmware::Px4, AutopilotParams::for_stack(Firmware::Px4), &d);
        ap.command(0.0, Command::Arm, &d).unwrap();
        run(&mut ap, &mut d, 0.0, 11.0, |_, _| {});
        assert!(!ap.armed, "COM_DISARM_PRFLT");
        ap.command(11.0, Command::Arm, &d).unwrap();
        ap.command(11.0, Command::Takeoff(None), &d).unwrap();
        let t = run(&mut ap, &mut d, 11.0, 3.0, |_, _| {});
        assert_eq!(ap.command(t, Command::Disarm, &d), Err(Refusal::InAir));
    }

    /// PX4's parameter reference: COM_DISARM_PRFLT -1 disables the auto-disarm of a vehicle
    /// armed on the ground; it stays armed a minute later.
    #[test]
    fn a_negative_com_disarm_prflt_never_disarms_a_vehicle_waiting_on_the_ground() {
        let mut d = Drone::landed_at(Vector2::new(1.0, 1.0));
        let params = AutopilotParams { disarm_preflight_s: -1.0, ..AutopilotParams::for_stack(Firmware::Px4) };
        assert!(params.validate().is_ok());
        let mut ap = Autopilot::new(Firmware::Px4, params, &d);
        ap.command(0.0, Command::Arm, &d).unwrap();
        run(&mut ap, &mut d, 0.0, 60.0, |_, _| {});
        assert!(ap.armed, "COM_DISARM_PRFLT = -1 disables the pre-flight disarm");
    }

    /// PX4 with no RC and no ground station (rcAndDataLinkCheck.cpp): at its default
    /// COM_RC_IN_MODE 3 the missing RC requires a data link and arming is refused, naming
    /// it; at 4 (stick input disabled) it arms; NAV_DLL_ACT > 0 requires the link again; a
    /// ground-station link satisfies both.
    #[test]
    fn px4_arms_without_rc_only_with_com_rc_in_mode_4_or_a_ground_station() {
        let d = Drone::landed_at(Vector2::new(1.0, 1.0));
        let with = |f: &dyn Fn(&mut AutopilotParams)| {
            let mut p = AutopilotParams::for_stack(Firmware::Px4);
            f(&mut p);
            Autopilot::new(Firmware::Px4, p, &d).command(0.0, Command::Arm, &d)
        };
        let refused = with(&|p| p.com_rc_in_mode = 3);
        assert_eq!(refused, Err(Refusal::NoDataLink { com_rc_in_mode: 3, nav_dll_act: 0 }));
        assert!(refused.unwrap_err().to_string().contains("No connection to the ground control station"));
        assert_eq!(with(&|_| {}), Ok(()), "COM_RC_IN_MODE 4");
        assert!(with(&|p| p.nav_dll_act = 2).is_err(), "NAV_DLL_ACT 2 (Return) needs the link");
        assert_eq!(with(&|p| {
            p.com_rc_in_mode = 3;
            p.gcs_link = true;
        }), Ok(()));
        assert_eq!(with(&|p| {
            p.com_rc_in_mode = 3;
            p.rc = true;
        }), Ok(()), "with RC, no link is needed");
        // ArduPilot has its own rules.
        let mut ap = AutopilotParams::for_stack(Firmware::Ardupilot);
        ap.com_rc_in_mode = 3;
        assert_eq!(Autopilot::new(Firmware::Ardupilot, ap, &d).command(0.0, Command::Arm, &d), Ok(()));
    }

    /// PX4's offboard signal (offboardCheck.cpp): one OffboardControlMode with a control flag
    /// within COM_OF_LOSS_T is enough (no count of messages); one with no flag set is none;
    /// and it is lost COM_OF_LOSS_T after the last.
    #[test]
    fn px4_offboard_takes_a_recent_control_mode_with_a_flag() {
        let d = Drone::landed_at(Vector2::new(1.0, 1.0));
        let mut ap = Autopilot::new(Firmware::Px4, AutopilotParams::for_stack(Firmware::Px4), &d);
        ap.heartbeat(0.0, false);
        assert_eq!(ap.command(0.1, Command::SetMode(Mode::Offboard), &d), Err(Refusal::NoOffboardStream(1.0)), "no control flag: no signal");
        ap.heartbeat(0.2, true);
        assert_eq!(ap.command(0.25, Command::SetMode(Mode::Offboard), &d), Ok(()), "a single recent message");
        ap.command(0.3, Command::SetMode(Mode::Idle), &d).unwrap();
        assert_eq!(ap.command(1.25, Command::SetMode(Mode::Offboard), &d), Err(Refusal::NoOffboardStream(1.0)), "1.05 s after it: lost");
    }

    /// PX4's take-off (Takeoff.cpp, COM_SPOOLUP_TIME 1 s, MPC_TKO_RAMP_T 3 s, MPC_TKO_SPEED
    /// 1.5 m/s, MPC_Z_VEL_P_ACC 4): armed and told to take off at 0 s, the vehicle idles
    /// through the spool-up, then its upward speed limit ramps from -9.81 / 4 = -2.45 m/s,
    /// crossing 0 at 1 + 3 * 2.45 / 3.95 = 2.86 s: it leaves the ground only then. After a
    /// touchdown detected as landed, an offboard climb ramps again (no spool-up: still armed).
    #[test]
    fn px4_spools_up_and_ramps_every_take_off() {
        let mut d = Drone::landed_at(Vector2::new(1.0, 1.0));
        let mut ap = Autopilot::new(Firmware::Px4, AutopilotParams::for_stack(Firmware::Px4), &d);
        ap.command(0.0, Command::Arm, &d).unwrap();
        ap.command(0.0, Command::Takeoff(Some(1.5)), &d).unwrap();
        // The take-off command repeated every second (as the supervisor repeats it until the
        // vehicle is up) does not restart the ramp.
        let z_at = |t_end: f64, ap: &mut Autopilot, d: &mut Drone, t0: f64| -> f64 {
            let still = d.clone();
            run(ap, d, t0, t_end - t0, |t, ap| {
                ap.heartbeat(t, true);
                if (t * 50.0).round() as i64 % 50 == 0 && t < 4.0 {
                    ap.command(t, Command::Takeoff(Some(1.5)), &still).unwrap();
                }
            });
            d.pos.z
        };
        assert!(z_at(1.0, &mut ap, &mut d, 0.0) < 1e-6, "spooling up");
        assert!(z_at(2.8, &mut ap, &mut d, 1.0) < 0.01, "the ramp's limit is still below 0");
        assert!(z_at(3.6, &mut ap, &mut d, 2.8) > 0.02, "lifted off once the limit passed 0");
        let z = z_at(10.0, &mut ap, &mut d, 3.6);
        assert!((z - 1.5).abs() < 0.15 && ap.mode == Mode::Hold, "z {z}, {:?}", ap.mode);
        // Offboard, down to the ground (a head block) until detected landed, then up again.
        ap.command(10.0, Command::SetMode(Mode::Offboard), &d).unwrap();
        let ground = TrajectorySetpoint::hold(10.0, Vector3::new(1.0, 1.0, 0.0));
        let t = run(&mut ap, &mut d, 10.0, 5.0, |t, ap| {
            ap.heartbeat(t, true);
            ap.target(t, ground.clone());
        });
        assert!(ap.landed && ap.armed, "touched down, detected landed, still armed");
        let up = TrajectorySetpoint::hold(t, Vector3::new(1.0, 1.0, 1.5));
        let fly = |secs: f64, ap: &mut Autopilot, d: &mut Drone, t0: f64| {
            let up = up.clone();
            run(ap, d, t0, secs, move |t, ap| {
                ap.heartbeat(t, true);
                ap.target(t, up.clone());
            })
        };
        let t1 = fly(1.8, &mut ap, &mut d, t);
        assert!(d.pos.z < 0.01, "the ramp again: still on the ground 1.8 s into it, z {}", d.pos.z);
        fly(2.0, &mut ap, &mut d, t1);
        assert!(d.pos.z > 0.1, "and climbing after it, z {}", d.pos.z);
    }
}
