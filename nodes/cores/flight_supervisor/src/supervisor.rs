//! The vehicle supervisor: the game's flight state machine around the planner's three
//! phases, run by each flight-stack bridge.
//!
//! pre-flight checks -> arm -> take off to cruise altitude -> (offboard) -> game -> land at
//! game end or on command -> disarm. In the game the planner's setpoints are flown as they
//! come. Failsafes (estimate stale, setpoints stale, offboard lost, geofence at the arena
//! edge, ceiling, battery low) put the vehicle in the flight stack's own hold mode, then
//! land it after `hold_s`, and disarm it on the ground. Every transition is returned, with
//! its reason, for the bridge to log and publish.
//!
//! Time is the caller's (the bridge's clock, game time under `/clock`); the supervisor
//! keeps no clock of its own. Commands are repeated every `command_retry_s` until the
//! vehicle reports the state they ask for.

use game_model::TrajectorySetpoint;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Parameters of the supervisor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SupervisorParams {
    /// Take-off altitude above the arena floor, m (the planner's cruise altitude).
    pub takeoff_altitude: f64,
    /// Land this long before the game's end (its clock starts when the vehicle is first
    /// heard), so the vehicle is down when the game stops, s.
    pub land_margin_s: f64,
    /// A vehicle state older than this is a lost link, s.
    pub vehicle_timeout_s: f64,
    /// An arena estimate older than this in the game is a failsafe, s.
    pub estimate_timeout_s: f64,
    /// A planner setpoint older than this in the game is a failsafe, s.
    pub setpoint_timeout_s: f64,
    /// After a failsafe, hold this long, then land, s.
    pub hold_s: f64,
    /// The geofence: the arena square grown by this margin, m.
    pub geofence_margin: f64,
    /// Above this altitude over the floor: failsafe, m.
    pub ceiling: f64,
    /// Below this battery fraction (0..1): failsafe.
    pub battery_low: f64,
    /// Repeat an unanswered command after this long, s.
    pub command_retry_s: f64,
    /// Give up a start-up step (arm, take off, mode switch) after this long and land, s.
    pub step_timeout_s: f64,
    /// The stack takes off in its guided mode (ArduPilot: GUIDED, then arm, then take off);
    /// otherwise it takes off in its own take-off mode and switches to offboard after (PX4).
    pub guided_takeoff: bool,
}

impl Default for SupervisorParams {
    fn default() -> Self {
        SupervisorParams {
            takeoff_altitude: 1.5,
            land_margin_s: 5.0,
            vehicle_timeout_s: 1.0,
            estimate_timeout_s: 1.0,
            setpoint_timeout_s: 1.0,
            hold_s: 3.0,
            geofence_margin: 1.5,
            ceiling: 3.5,
            battery_low: 0.2,
            command_retry_s: 0.5,
            step_timeout_s: 15.0,
            guided_takeoff: false,
        }
    }
}

impl SupervisorParams {
    pub fn validate(&self) -> Result<(), String> {
        let checks = [
            ("takeoff_altitude", self.takeoff_altitude, 0.2, 50.0),
            ("land_margin_s", self.land_margin_s, 0.0, 600.0),
            ("vehicle_timeout_s", self.vehicle_timeout_s, 0.05, 60.0),
            ("estimate_timeout_s", self.estimate_timeout_s, 0.05, 60.0),
            ("setpoint_timeout_s", self.setpoint_timeout_s, 0.05, 60.0),
            ("hold_s", self.hold_s, 0.0, 600.0),
            ("geofence_margin", self.geofence_margin, 0.0, 100.0),
            ("ceiling", self.ceiling, 0.5, 500.0),
            ("battery_low", self.battery_low, 0.0, 1.0),
            ("command_retry_s", self.command_retry_s, 0.01, 60.0),
            ("step_timeout_s", self.step_timeout_s, 0.5, 600.0),
        ];
        for (name, v, lo, hi) in checks {
            if !(lo..=hi).contains(&v) {
                return Err(format!("supervisor.{name} = {v} is outside [{lo}, {hi}]"));
            }
        }
        if self.ceiling <= self.takeoff_altitude {
            return Err(format!("supervisor.ceiling ({}) must be above takeoff_altitude ({})", self.ceiling, self.takeoff_altitude));
        }
        Ok(())
    }
}

/// The flight stack's mode, as far as the supervisor cares.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum VehicleMode {
    /// Following external setpoints: PX4 Offboard, ArduPilot GUIDED.
    Offboard,
    /// The stack's own position hold: PX4 Hold (AUTO_LOITER), ArduPilot LOITER/BRAKE.
    Hold,
    /// The stack's take-off mode (PX4 AUTO_TAKEOFF).
    Takeoff,
    /// The stack's landing mode (PX4 AUTO_LAND, ArduPilot LAND).
    Land,
    /// Anything else (manual, stabilised, return, ...).
    Other,
}

/// The vehicle as the flight stack last reported it.
#[derive(Clone, Debug, PartialEq)]
pub struct VehicleView {
    /// When the last status was received (the caller's clock), s.
    pub heard: f64,
    pub armed: bool,
    pub mode: VehicleMode,
    /// The stack's land detector says landed.
    pub landed: bool,
    /// Remaining battery, 0..1, when the stack reports it.
    pub battery: Option<f64>,
}

/// A command to the flight stack; each bridge turns it into its wire form.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StackCommand {
    Arm,
    Disarm,
    /// Take off to this altitude above the take-off point, m.
    Takeoff(f64),
    /// Switch to following external setpoints (PX4 Offboard, ArduPilot GUIDED).
    Offboard,
    Hold,
    Land,
}

/// Where the supervisor is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum FlightState {
    /// Waiting for the vehicle, its position and a fresh arena estimate.
    Preflight,
    /// ArduPilot order: switching to GUIDED before arming.
    Guided,
    Arming,
    TakingOff,
    /// PX4 order: switching to offboard after the take-off.
    Offboarding,
    /// Flying the planner's setpoints.
    Game,
    /// A failsafe: the stack's hold mode, until `hold_s` has passed.
    Hold,
    Landing,
    /// On the ground after a landing: disarming.
    Disarming,
    /// Disarmed after the flight; nothing more is sent.
    Done,
}

impl FlightState {
    pub fn name(self) -> &'static str {
        match self {
            FlightState::Preflight => "preflight",
            FlightState::Guided => "guided",
            FlightState::Arming => "arming",
            FlightState::TakingOff => "taking_off",
            FlightState::Offboarding => "offboarding",
            FlightState::Game => "game",
            FlightState::Hold => "hold",
            FlightState::Landing => "landing",
            FlightState::Disarming => "disarming",
            FlightState::Done => "done",
        }
    }
}

/// Why a transition happened.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Reason {
    /// The normal sequence went on.
    Sequence,
    GameOver,
    /// A land request from outside (the bridge's land service or shutdown).
    Commanded,
    EstimateStale,
    SetpointStale,
    /// The stack left offboard on its own (PX4 COM_OF_LOSS_T, ArduPilot GUID_TIMEOUT, a pilot).
    OffboardLost,
    Geofence,
    Ceiling,
    BatteryLow,
    /// A start-up step did not complete within `step_timeout_s`.
    StepTimeout,
    /// The vehicle disarmed without being asked.
    Disarmed,
}

impl Reason {
    pub fn name(self) -> &'static str {
        match self {
            Reason::Sequence => "sequence",
            Reason::GameOver => "game_over",
            Reason::Commanded => "commanded",
            Reason::EstimateStale => "estimate_stale",
            Reason::SetpointStale => "setpoint_stale",
            Reason::OffboardLost => "offboard_lost",
            Reason::Geofence => "geofence",
            Reason::Ceiling => "ceiling",
            Reason::BatteryLow => "battery_low",
            Reason::StepTimeout => "step_timeout",
            Reason::Disarmed => "disarmed",
        }
    }
}

/// A state change, for the log and the status topic.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transition {
    pub t: f64,
    pub from: FlightState,
    pub to: FlightState,
    pub reason: Reason,
}

/// What the supervisor knows at a tick.
#[derive(Clone, Debug, Default)]
pub struct Inputs<'a> {
    pub vehicle: Option<&'a VehicleView>,
    /// The vehicle's position in `map` and when it was received, s.
    pub position: Option<(f64, Vector3<f64>)>,
    /// When the last arena estimate was received, s.
    pub estimate: Option<f64>,
    /// The planner's latest setpoint (in `map`) and when it was received, s.
    pub setpoint: Option<(f64, &'a TrajectorySetpoint)>,
}

/// What to send at a tick.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Outputs {
    pub commands: Vec<StackCommand>,
    /// The setpoint to stream (in `map`), if any.
    pub setpoint: Option<TrajectorySetpoint>,
    pub transitions: Vec<Transition>,
}

/// What the game's rules fix for the supervisor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GameLimits {
    /// Arena side, m: the fence is [-margin, size + margin] on x and y.
    pub arena_size: f64,
    /// Game length, s.
    pub duration: f64,
}

/// The vehicle supervisor.
#[derive(Clone, Debug)]
pub struct Supervisor {
    params: SupervisorParams,
    limits: GameLimits,
    /// When the vehicle was first heard: the game clock's start.
    clock_start: Option<f64>,
    state: FlightState,
    reason: Reason,
    since: f64,
    /// When a command of the current state was last sent.
    sent: Option<f64>,
    /// Where to hold in the start-up states and failsafes (set on entry).
    hold_at: Option<Vector3<f64>>,
    land_requested: Option<Reason>,
}

impl Supervisor {
    pub fn new(params: SupervisorParams, limits: GameLimits) -> Supervisor {
        Supervisor { params, limits, clock_start: None, state: FlightState::Preflight, reason: Reason::Sequence, since: 0.0, sent: None, hold_at: None, land_requested: None }
    }

    pub fn state(&self) -> FlightState {
        self.state
    }

    /// Why the current state was entered.
    pub fn reason(&self) -> Reason {
        self.reason
    }

    /// When the current state was entered, s.
    pub fn since(&self) -> f64 {
        self.since
    }

    pub fn params(&self) -> &SupervisorParams {
        &self.params
    }

    /// Asks for a landing (taken at the next tick): `GameOver` from the referee's signal,
    /// `Commanded` from an operator.
    pub fn request_land(&mut self, reason: Reason) {
        self.land_requested.get_or_insert(reason);
    }

    fn enter(&mut self, t: f64, to: FlightState, reason: Reason, out: &mut Outputs) {
        out.transitions.push(Transition { t, from: self.state, to, reason });
        self.state = to;
        self.reason = reason;
        self.since = t;
        self.sent = None;
    }

    /// Sends `cmd` now if it has not been sent in this state or its retry time is up.
    fn command(&mut self, t: f64, cmd: StackCommand, out: &mut Outputs) {
        // (A tick period's rounding must not skip a retry.)
        if self.sent.is_none_or(|s| t - s >= self.params.command_retry_s - 1e-6) {
            out.commands.push(cmd);
            self.sent = Some(t);
        }
    }

    /// A failsafe of the game, by priority, if one holds.
    fn failsafe(&self, t: f64, v: &VehicleView, inp: &Inputs) -> Option<Reason> {
        let p = &self.params;
        let stale = |at: Option<f64>, limit: f64| at.is_none_or(|a| t - a > limit);
        if v.mode != VehicleMode::Offboard {
            return Some(Reason::OffboardLost);
        }
        if let Some((_, pos)) = inp.position {
            let fence = -p.geofence_margin..=self.limits.arena_size + p.geofence_margin;
            if !fence.contains(&pos.x) || !fence.contains(&pos.y) {
                return Some(Reason::Geofence);
            }
            if pos.z > p.ceiling {
                return Some(Reason::Ceiling);
            }
        }
        if v.battery.is_some_and(|b| b < p.battery_low) {
            return Some(Reason::BatteryLow);
        }
        if stale(inp.estimate, p.estimate_timeout_s) {
            return Some(Reason::EstimateStale);
        }
        if stale(inp.setpoint.map(|s| s.0), p.setpoint_timeout_s) {
            return Some(Reason::SetpointStale);
        }
        None
    }

    /// One tick at time `t`.
    pub fn tick(&mut self, t: f64, inp: &Inputs) -> Outputs {
        let mut out = Outputs::default();
        let p = self.params.clone();
        let link = inp.vehicle.filter(|v| t - v.heard <= p.vehicle_timeout_s);
        if link.is_some() && self.clock_start.is_none() {
            self.clock_start = Some(t);
        }
        let game_over = self.clock_start.is_some_and(|s| t - s >= self.limits.duration - p.land_margin_s);
        let here = inp.position.map(|(_, pos)| pos);
        // Streamed in every state but the game: hold where the vehicle is, or where the
        // state began.
        let hold = |at: Option<Vector3<f64>>| at.or(here).map(|pos| TrajectorySetpoint::hold(t, pos));
        if let Some(v) = link {
            let airborne_states = [FlightState::TakingOff, FlightState::Offboarding, FlightState::Game, FlightState::Hold];
            if !v.armed && airborne_states.contains(&self.state) && t - self.since > p.command_retry_s {
                self.enter(t, FlightState::Done, Reason::Disarmed, &mut out);
            }
            // A stack that disarms itself on touchdown (ArduPilot LAND) ends the landing.
            if !v.armed && self.state == FlightState::Landing && v.landed {
                let reason = self.reason;
                self.enter(t, FlightState::Done, reason, &mut out);
            }
        }
        if let Some(reason) = self.land_requested.filter(|_| ![FlightState::Landing, FlightState::Disarming, FlightState::Done].contains(&self.state)) {
            self.land_requested = None;
            let to = if self.state == FlightState::Preflight || link.is_some_and(|v| !v.armed) { FlightState::Done } else { FlightState::Landing };
            self.enter(t, to, reason, &mut out);
        }
        let timed_out = t - self.since > p.step_timeout_s;
        match self.state {
            FlightState::Preflight => {
                if let (Some(v), Some(_)) = (link, here) {
                    let fresh = inp.estimate.is_some_and(|e| t - e <= p.estimate_timeout_s);
                    if fresh && !v.armed {
                        let next = if p.guided_takeoff { FlightState::Guided } else { FlightState::Arming };
                        self.enter(t, next, Reason::Sequence, &mut out);
                        self.hold_at = here;
                    }
                }
            }
            FlightState::Guided => {
                if link.is_some_and(|v| v.mode == VehicleMode::Offboard) {
                    self.enter(t, FlightState::Arming, Reason::Sequence, &mut out);
                } else if timed_out {
                    self.enter(t, FlightState::Done, Reason::StepTimeout, &mut out);
                } else {
                    self.command(t, StackCommand::Offboard, &mut out);
                }
            }
            FlightState::Arming => {
                if link.is_some_and(|v| v.armed) {
                    self.enter(t, FlightState::TakingOff, Reason::Sequence, &mut out);
                    // The stream asks for the take-off's altitude above where it began (a
                    // stack taking off in its guided mode flies it).
                    self.hold_at = here.map(|h| Vector3::new(h.x, h.y, p.takeoff_altitude));
                } else if timed_out {
                    self.enter(t, FlightState::Done, Reason::StepTimeout, &mut out);
                } else {
                    self.command(t, StackCommand::Arm, &mut out);
                }
            }
            FlightState::TakingOff => {
                let up = here.is_some_and(|pos| pos.z >= p.takeoff_altitude - 0.15);
                if up {
                    let next = if link.is_some_and(|v| v.mode == VehicleMode::Offboard) { FlightState::Game } else { FlightState::Offboarding };
                    self.enter(t, next, Reason::Sequence, &mut out);
                } else if timed_out {
                    self.enter(t, FlightState::Landing, Reason::StepTimeout, &mut out);
                } else {
                    self.command(t, StackCommand::Takeoff(p.takeoff_altitude), &mut out);
                }
            }
            FlightState::Offboarding => {
                if link.is_some_and(|v| v.mode == VehicleMode::Offboard) {
                    self.enter(t, FlightState::Game, Reason::Sequence, &mut out);
                } else if timed_out {
                    self.enter(t, FlightState::Landing, Reason::StepTimeout, &mut out);
                } else {
                    self.hold_at = self.hold_at.filter(|h| h.z > 0.5).or(here);
                    self.command(t, StackCommand::Offboard, &mut out);
                }
            }
            FlightState::Game => {
                let fs = match link {
                    Some(v) => self.failsafe(t, v, inp),
                    None => Some(Reason::OffboardLost),
                };
                if let Some(reason) = fs {
                    self.hold_at = here;
                    self.enter(t, FlightState::Hold, reason, &mut out);
                } else if game_over {
                    self.enter(t, FlightState::Landing, Reason::GameOver, &mut out);
                } else {
                    out.setpoint = inp.setpoint.map(|(_, sp)| TrajectorySetpoint { t, ..sp.clone() });
                }
            }
            FlightState::Hold => {
                if t - self.since >= p.hold_s {
                    let reason = self.reason;
                    self.enter(t, FlightState::Landing, reason, &mut out);
                } else if link.is_none_or(|v| v.mode != VehicleMode::Hold) {
                    self.command(t, StackCommand::Hold, &mut out);
                }
            }
            FlightState::Landing => {
                if link.is_some_and(|v| v.landed) {
                    let reason = self.reason;
                    self.enter(t, FlightState::Disarming, reason, &mut out);
                } else if link.is_none_or(|v| v.mode != VehicleMode::Land) {
                    self.command(t, StackCommand::Land, &mut out);
                }
            }
            FlightState::Disarming => {
                if link.is_some_and(|v| !v.armed) {
                    let reason = self.reason;
                    self.enter(t, FlightState::Done, reason, &mut out);
                } else {
                    self.command(t, StackCommand::Disarm, &mut out);
                }
            }
            FlightState::Done => {}
        }
        // Outside the game the stream holds still (a stack flies it only in offboard, and a
        // lockstep plant steps on it).
        if out.setpoint.is_none() {
            out.setpoint = hold(self.hold_at);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LIMITS: GameLimits = GameLimits { arena_size: 20.0, duration: 600.0 };

    /// A vehicle that does what it is told at once (the bridges' plants are tested apart).
    struct Obedient {
        v: VehicleView,
        pos: Vector3<f64>,
        /// ArduPilot: take-off happens in GUIDED.
        guided: bool,
    }

    impl Obedient {
        fn new() -> Self {
            Obedient { v: VehicleView { heard: 0.0, armed: false, mode: VehicleMode::Other, landed: true, battery: Some(1.0) }, pos: Vector3::new(10.0, 10.0, 0.0), guided: false }
        }
        fn obey(&mut self, t: f64, out: &Outputs, takeoff_alt: f64) {
            self.v.heard = t;
            for c in &out.commands {
                match c {
                    StackCommand::Arm => self.v.armed = true,
                    StackCommand::Disarm => self.v.armed = false,
                    StackCommand::Takeoff(_) => {
                        if !self.guided {
                            self.v.mode = VehicleMode::Takeoff;
                        }
                        self.pos.z = takeoff_alt;
                        self.v.landed = false;
                    }
                    StackCommand::Offboard => self.v.mode = VehicleMode::Offboard,
                    StackCommand::Hold => self.v.mode = VehicleMode::Hold,
                    StackCommand::Land => {
                        self.v.mode = VehicleMode::Land;
                        self.pos.z = 0.0;
                        self.v.landed = true;
                    }
                }
            }
        }
    }

    /// Runs ticks at 10 Hz from `t0` to `t1`; `feed` says whether the estimate and the
    /// setpoints are fresh at t. Returns the transitions.
    fn fly(s: &mut Supervisor, veh: &mut Obedient, t0: f64, t1: f64, feed: impl Fn(f64) -> bool, mut last: f64) -> (Vec<Transition>, f64) {
        let sp = TrajectorySetpoint::hold(0.0, Vector3::new(10.0, 10.0, 1.5));
        let mut all = Vec::new();
        let mut t = t0;
        while t < t1 {
            if feed(t) {
                last = t;
            }
            let v = veh.v.clone();
            let inp = Inputs { vehicle: Some(&v), position: Some((t, veh.pos)), estimate: Some(last), setpoint: Some((last, &sp)) };
            let out = s.tick(t, &inp);
            veh.obey(t, &out, s.params().takeoff_altitude);
            all.extend(out.transitions);
            t += 0.1;
        }
        (all, last)
    }

    fn states(tr: &[Transition]) -> Vec<(FlightState, Reason)> {
        tr.iter().map(|t| (t.to, t.reason)).collect()
    }

    #[test]
    fn px4_order_flies_the_game_then_lands_and_disarms_at_game_end() {
        let params = SupervisorParams { land_margin_s: 1.0, ..SupervisorParams::default() };
        let mut s = Supervisor::new(params, GameLimits { duration: 6.0, ..LIMITS });
        let mut veh = Obedient::new();
        let (tr, _) = fly(&mut s, &mut veh, 0.0, 10.0, |_| true, 0.0);
        use FlightState::*;
        assert_eq!(states(&tr), vec![(Arming, Reason::Sequence), (TakingOff, Reason::Sequence), (Offboarding, Reason::Sequence), (Game, Reason::Sequence), (Landing, Reason::GameOver), (Disarming, Reason::GameOver), (Done, Reason::GameOver)]);
        assert!(!veh.v.armed, "left armed");
        let over = tr.iter().find(|t| t.to == Landing).unwrap().t;
        assert!((over - 5.0).abs() < 0.11, "landing began at {over}, 1 s before the 6 s game's end");
    }

    #[test]
    fn guided_order_switches_mode_before_arming() {
        let mut s = Supervisor::new(SupervisorParams { guided_takeoff: true, ..SupervisorParams::default() }, LIMITS);
        let mut veh = Obedient { guided: true, ..Obedient::new() };
        let (tr, _) = fly(&mut s, &mut veh, 0.0, 2.0, |_| true, 0.0);
        use FlightState::*;
        assert_eq!(states(&tr)[..4], [(Guided, Reason::Sequence), (Arming, Reason::Sequence), (TakingOff, Reason::Sequence), (Game, Reason::Sequence)]);
    }

    #[test]
    fn a_stale_estimate_holds_then_lands_after_hold_s() {
        let mut s = Supervisor::new(SupervisorParams::default(), LIMITS);
        let mut veh = Obedient::new();
        let (_, last) = fly(&mut s, &mut veh, 0.0, 5.0, |_| true, 0.0);
        assert_eq!(s.state(), FlightState::Game);
        let (tr, _) = fly(&mut s, &mut veh, 5.0, 15.0, |_| false, last);
        let hold = tr.iter().find(|t| t.to == FlightState::Hold).expect("no hold");
        assert_eq!(hold.reason, Reason::EstimateStale);
        assert!(hold.t - last > 1.0 && hold.t - last < 1.2, "held {} s after the last estimate", hold.t - last);
        let land = tr.iter().find(|t| t.to == FlightState::Landing).expect("no landing");
        assert!((land.t - hold.t - 3.0).abs() < 0.11);
        assert_eq!(s.state(), FlightState::Done);
        assert!(!veh.v.armed);
    }

    #[test]
    fn leaving_the_fence_or_offboard_is_a_failsafe() {
        for (name, breach) in [("geofence", 0), ("ceiling", 1), ("offboard", 2), ("battery", 3)] {
            let mut s = Supervisor::new(SupervisorParams::default(), LIMITS);
            let mut veh = Obedient::new();
            let (_, last) = fly(&mut s, &mut veh, 0.0, 5.0, |_| true, 0.0);
            match breach {
                0 => veh.pos.x = 22.0,
                1 => veh.pos.z = 4.0,
                2 => veh.v.mode = VehicleMode::Hold,
                _ => veh.v.battery = Some(0.1),
            }
            let (tr, _) = fly(&mut s, &mut veh, 5.0, 5.3, |_| true, last);
            let want = [Reason::Geofence, Reason::Ceiling, Reason::OffboardLost, Reason::BatteryLow][breach];
            assert_eq!(states(&tr).first(), Some(&(FlightState::Hold, want)), "{name}");
        }
    }

    /// The fence is the 20 m arena grown by `geofence_margin` (1.5 m) on x and on y:
    /// [-1.5, 21.5] m each way. Past it on any of the four sides is a failsafe; inside the
    /// margin on both axes is not.
    #[test]
    fn the_geofence_holds_on_every_side_of_the_arena() {
        assert_eq!((SupervisorParams::default().geofence_margin, LIMITS.arena_size), (1.5, 20.0));
        for (x, y, out) in [(21.6, 10.0, true), (-1.6, 10.0, true), (10.0, 21.6, true), (10.0, -1.6, true), (21.4, -1.4, false), (-1.4, 21.4, false)] {
            let mut s = Supervisor::new(SupervisorParams::default(), LIMITS);
            let mut veh = Obedient::new();
            let (_, last) = fly(&mut s, &mut veh, 0.0, 5.0, |_| true, 0.0);
            veh.pos.x = x;
            veh.pos.y = y;
            let (tr, _) = fly(&mut s, &mut veh, 5.0, 5.3, |_| true, last);
            let held = states(&tr).first() == Some(&(FlightState::Hold, Reason::Geofence));
            assert_eq!(held, out, "drone at ({x}, {y}): {:?}", states(&tr));
        }
    }

    #[test]
    fn a_vehicle_that_never_arms_is_given_up_and_a_land_request_lands() {
        let mut s = Supervisor::new(SupervisorParams::default(), LIMITS);
        let v = VehicleView { heard: 0.0, armed: false, mode: VehicleMode::Other, landed: true, battery: None };
        let pos = Some((0.0, Vector3::new(1.0, 1.0, 0.0)));
        let mut arms = 0;
        let mut t = 0.0;
        while t < 20.0 {
            let v = VehicleView { heard: t, ..v.clone() };
            let out = s.tick(t, &Inputs { vehicle: Some(&v), position: pos, estimate: Some(t), setpoint: None });
            arms += out.commands.iter().filter(|c| **c == StackCommand::Arm).count();
            t += 0.1;
        }
        assert_eq!(s.state(), FlightState::Done);
        assert_eq!(s.reason(), Reason::StepTimeout);
        assert!((29..=31).contains(&arms), "arm retried {arms} times in 15 s at 0.5 s");

        let mut s = Supervisor::new(SupervisorParams::default(), LIMITS);
        let mut veh = Obedient::new();
        let (_, last) = fly(&mut s, &mut veh, 0.0, 5.0, |_| true, 0.0);
        s.request_land(Reason::Commanded);
        let (tr, _) = fly(&mut s, &mut veh, 5.0, 6.0, |_| true, last);
        assert_eq!(states(&tr)[0], (FlightState::Landing, Reason::Commanded));
        assert!(!veh.v.armed);
    }
}
