//! Three-phase trajectory planner core (paper Table II, Fig. 4). For a decision "act on
//! robot i with action j, due at t^k + t_a-hat":
//!
//! - **cruise** at cruise altitude towards the target's predicted intercept point, pushed
//!   clear of obstacle robots, until the horizontal distance to the tracking reference is
//!   at most rho;
//! - **track** the reference with a PID loop (feed-forward of the target's motion) at track
//!   altitude until within eta and, when holding, until the approach must start for the
//!   action to happen at the due time (eq. 25: the drone waits, never the other way);
//! - **approach**: down onto the top pad for a top touch, or land at the point the robot
//!   will reach at the due time for a head block, until within R;
//!
//! then report the action accomplished (or failed) and climb out.
//!
//! Pure: estimate and time in, setpoint and status out.

pub mod mppi;

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use game_model::interfaces::{horizontal, ActionOutcome, ArenaEstimate, Decision, DroneState, FlightPhase, PlannerStatus, RobotEstimate, TrajectorySetpoint};
use game_model::{obstacle, Action, GroundRobot, RobotStatus, Rules};

/// PID gains on the horizontal tracking error.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PidGains {
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
    /// Bound on the integral term's contribution, m/s.
    pub integral_limit: f64,
}

/// How the landed drone tells that a head block is made.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HeadContact {
    /// The robot, at the drone and facing it, starts a reversal that is not its timer's:
    /// the contact it was sent to make.
    #[default]
    Reversal,
    /// The robot is turning, or closer than R1 (the planner before issue 17: a timer
    /// reversal or a bump nearby passes for the block).
    AnyTurn,
}

/// How the cruise flies to the intercept point.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CruiseMode {
    /// A velocity field: straight at the intercept point at cruise speed (braking at the
    /// end), pushed away from obstacle robots.
    #[default]
    Field,
    /// Path-integral control (MPPI, paper Sec. VI): sampled command sequences over the
    /// vehicle model, costed on the time to intercept and the obstacle robots' predicted
    /// paths, the arena's bounds and the ceiling (`mppi` group).
    Mppi,
}

impl CruiseMode {
    /// The name as the planner's `cruise` parameter spells it.
    pub fn as_str(self) -> &'static str {
        match self {
            CruiseMode::Field => "field",
            CruiseMode::Mppi => "mppi",
        }
    }
}

/// Planner parameters (the node's ROS parameters).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlannerParams {
    /// The cruise controller: field or mppi.
    #[serde(default)]
    pub cruise: CruiseMode,
    /// The MPPI cruise's settings (cruise: mppi).
    #[serde(default)]
    pub mppi: mppi::MppiParams,
    pub cruise_altitude: f64,
    pub track_altitude: f64,
    pub cruise_speed: f64,
    /// Cap on the tracking correction on top of the feed-forward, m/s.
    pub track_speed: f64,
    /// Braking deceleration assumed when slowing down at the end of cruise, m/s^2.
    pub cruise_braking: f64,
    /// Cruise ends within rho of the tracking reference, m (Table II).
    pub rho: f64,
    /// Track ends within eta of the reference, m (Table II).
    pub eta: f64,
    /// Approach of a top touch counts as accomplished within R of the robot, m (Table II).
    pub top_contact_radius: f64,
    /// Below this height above the top plate, descend only when aligned within this, m.
    pub top_alignment: f64,
    /// Time from the start of a head-block approach to the robot's arrival, s.
    pub head_lead: f64,
    /// How the landed drone tells that its head block is made.
    pub head_contact: HeadContact,
    /// A head block is made when the robot starts a reversal with its front this close to
    /// R1 from the landed drone (eq. 5), m.
    pub head_contact_tolerance: f64,
    /// Time from the start of a top-touch approach to the touch, s.
    pub top_lead: f64,
    pub pid: PidGains,
    /// Obstacle robots push the drone away within this horizontal distance, m.
    pub obstacle_influence: f64,
    pub repulsion_gain: f64,
    /// Closing on an obstacle robot within this distance, the drone steers around it, m.
    pub avoidance_lookahead: f64,
    /// Inside this distance of an obstacle robot the drone only moves away, m.
    pub safety_radius: f64,
    /// An approach is aborted when an obstacle robot comes this close, m.
    pub obstacle_clearance: f64,
    /// An approach not accomplished this long after its contact time has failed, s.
    pub grace: f64,
    /// Cruise and track may take this long past the due time before the action fails, s.
    pub max_flight_time: f64,
    /// Head-block touchdown: the setpoint is the floor (z = 0, never below it) with this
    /// descent speed fed forward, m/s, so the drone lands and presses on the floor as a flight
    /// stack's land detector expects (touch-and-go: it stays armed and climbs off after).
    pub touchdown_speed: f64,
    /// Wait so that the action happens at the decided time (closed loop); off when
    /// measuring the fastest possible delay (delay fit).
    pub hold: bool,
    /// A search flight (a decision with a search point) is done this long after the drone
    /// reaches its point, s.
    pub search_dwell_s: f64,
    /// Within this of the search point (horizontally) the drone has reached it, m.
    pub search_arrival_radius: f64,
    /// The safety layer's braking: inside the look-ahead, the speed closing on an obstacle
    /// robot is capped to what braking at this deceleration stops at the safety radius,
    /// m/s^2 (0: off, the published games' layer).
    pub braking_decel: f64,
}

impl Default for PlannerParams {
    fn default() -> Self {
        PlannerParams {
            cruise: CruiseMode::Field,
            mppi: mppi::MppiParams::default(),
            touchdown_speed: 0.3,
            cruise_altitude: 1.6,
            track_altitude: 1.0,
            cruise_speed: 3.0,
            track_speed: 1.5,
            cruise_braking: 2.0,
            rho: 1.5,
            eta: 0.2,
            top_contact_radius: 0.12,
            top_alignment: 0.08,
            head_lead: 2.0,
            head_contact: HeadContact::Reversal,
            head_contact_tolerance: 0.15,
            top_lead: 1.2,
            pid: PidGains { kp: 1.6, ki: 0.3, kd: 0.05, integral_limit: 0.3 },
            obstacle_influence: 2.0,
            repulsion_gain: 2.0,
            avoidance_lookahead: 2.5,
            safety_radius: 1.0,
            obstacle_clearance: 0.9,
            grace: 3.0,
            max_flight_time: 30.0,
            hold: true,
            search_dwell_s: 1.0,
            search_arrival_radius: 0.5,
            braking_decel: 0.0,
        }
    }
}

impl PlannerParams {
    pub fn validate(&self) -> Result<(), PlannerError> {
        let positive = [
            ("cruise_altitude", self.cruise_altitude),
            ("track_altitude", self.track_altitude),
            ("cruise_speed", self.cruise_speed),
            ("track_speed", self.track_speed),
            ("cruise_braking", self.cruise_braking),
            ("rho", self.rho),
            ("eta", self.eta),
            ("top_contact_radius", self.top_contact_radius),
            ("head_lead", self.head_lead),
            ("head_contact_tolerance", self.head_contact_tolerance),
            ("top_lead", self.top_lead),
            ("grace", self.grace),
            ("safety_radius", self.safety_radius),
            ("max_flight_time", self.max_flight_time),
            ("touchdown_speed", self.touchdown_speed),
            ("search_arrival_radius", self.search_arrival_radius),
        ];
        if !(self.braking_decel.is_finite() && (0.0..=100.0).contains(&self.braking_decel)) {
            return Err(PlannerError::BadParameter { name: "braking_decel".into(), value: self.braking_decel, why: "must be in [0, 100] m/s^2" });
        }
        if !(self.search_dwell_s.is_finite() && (0.0..=600.0).contains(&self.search_dwell_s)) {
            return Err(PlannerError::BadParameter { name: "search_dwell_s".into(), value: self.search_dwell_s, why: "must be in [0, 600] s" });
        }
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(PlannerError::BadParameter { name: name.into(), value: v, why: "must be a positive number" });
            }
        }
        // A flight time beyond this would make a game run for ever.
        for (name, v, max) in [("max_flight_time", self.max_flight_time, 1e6)] {
            if v > max {
                return Err(PlannerError::BadParameter { name: name.into(), value: v, why: "is beyond what a game can run" });
            }
        }
        if self.avoidance_lookahead <= self.safety_radius {
            return Err(PlannerError::BadParameter { name: "avoidance_lookahead".into(), value: self.avoidance_lookahead, why: "must exceed safety_radius" });
        }
        if self.eta >= self.rho {
            return Err(PlannerError::BadParameter { name: "eta".into(), value: self.eta, why: "must be smaller than rho" });
        }
        self.mppi.validate().map_err(|(name, value, why)| PlannerError::BadParameter { name, value, why })?;
        Ok(())
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PlannerError {
    #[error("bad planner parameter {name} = {value}: {why}")]
    BadParameter { name: String, value: f64, why: &'static str },
    #[error("decision names robot id {0}, beyond the messages' 0..=255")]
    UnknownTarget(u32),
    #[error("decision has a non-finite {0}")]
    NonFinite(&'static str),
}

#[derive(Clone, Copy, Debug, Default)]
struct Pid {
    integral: Vector2<f64>,
    last_error: Option<Vector2<f64>>,
}

impl Pid {
    fn update(&mut self, g: &PidGains, e: Vector2<f64>, dt: f64) -> Vector2<f64> {
        self.integral += e * dt;
        let i = self.integral * g.ki;
        let n = i.norm();
        if n > g.integral_limit && n > 0.0 {
            self.integral *= g.integral_limit / n;
        }
        let d = self.last_error.map(|l| (e - l) / dt).unwrap_or_else(Vector2::zeros);
        self.last_error = Some(e);
        e * g.kp + self.integral * g.ki + d * g.kd
    }
}

#[derive(Clone, Debug)]
struct ActiveAction {
    decision: Decision,
    target: u32,
    phase: FlightPhase,
    phase_started: f64,
    durations: [f64; 3],
    pid: Pid,
    /// Fixed landing point of a head-block approach and the time the robot gets there.
    landing: Option<(Vector2<f64>, f64)>,
    /// When the drone first came within eta of its reference while holding for the due
    /// time (eq. 25): the hold it then flew is the time from here to the approach.
    hold_started: Option<f64>,
    /// Time spent holding, s.
    hold: f64,
    /// The target's rotation still to go (|rad|) at the previous step of a landed head
    /// block: the contact shows as a reversal pushed while the robot is at the drone.
    turn_before: Option<f64>,
}

/// The planner.
pub struct ThreePhasePlanner {
    rules: Rules,
    params: PlannerParams,
    /// Seconds per control step (a setpoint each).
    dt: f64,
    active: Option<ActiveAction>,
    /// A search flight under way.
    search: Option<ActiveSearch>,
    /// The MPPI cruise's plan (cruise: mppi), carried from step to step.
    mppi: mppi::Mppi,
}

/// A search flight: to a point, and over it for the dwell.
#[derive(Clone, Copy, Debug)]
struct ActiveSearch {
    decision: Decision,
    point: nalgebra::Vector3<f64>,
    arrived: Option<f64>,
}

fn cap(v: Vector2<f64>, max: f64) -> Vector2<f64> {
    let n = v.norm();
    if n > max && n > 0.0 {
        v * (max / n)
    } else {
        v
    }
}

/// A head-block touchdown: the floor as the altitude setpoint, with a descent fed forward.
fn touchdown(sp: TrajectorySetpoint, speed: f64) -> TrajectorySetpoint {
    let mut sp = sp;
    sp.position[2] = Some(0.0);
    sp.velocity[2] = Some(-speed);
    sp
}

fn setpoint(t: f64, xy_pos: Option<Vector2<f64>>, xy_vel: Vector2<f64>, z: f64) -> TrajectorySetpoint {
    TrajectorySetpoint {
        t,
        position: [xy_pos.map(|p| p.x), xy_pos.map(|p| p.y), Some(z)],
        velocity: [Some(xy_vel.x), Some(xy_vel.y), None],
        yaw: None,
    }
}

impl ThreePhasePlanner {
    /// A planner flying a setpoint every `dt` seconds (the control clock's step).
    pub fn new(rules: Rules, params: PlannerParams, dt: f64) -> ThreePhasePlanner {
        ThreePhasePlanner { rules, params, dt, active: None, search: None, mppi: mppi::Mppi::default() }
    }

    pub fn params(&self) -> &PlannerParams {
        &self.params
    }

    /// Whether no action is in progress (the decider may decide).
    pub fn is_idle(&self) -> bool {
        self.active.is_none() && self.search.is_none()
    }

    /// Takes a new decision. A decision to wait leaves the planner idle. A decision that
    /// arrives while another is being flown replaces it.
    pub fn set_decision(&mut self, d: &Decision) -> Result<(), PlannerError> {
        if !d.t.is_finite() {
            return Err(PlannerError::NonFinite("decision time"));
        }
        if !d.predicted_delay.is_finite() {
            return Err(PlannerError::NonFinite("predicted delay"));
        }
        if let Some(point) = d.search {
            if !point.iter().all(|x| x.is_finite()) {
                return Err(PlannerError::NonFinite("search point"));
            }
            // Inside the arena and under the ceiling (kept 0.2 m below it).
            let size = self.rules.arena.size;
            let ceiling = (self.rules.drone.max_altitude - 0.2).max(self.params.cruise_altitude);
            let point = nalgebra::Vector3::new(point.x.clamp(0.0, size), point.y.clamp(0.0, size), point.z.clamp(self.params.cruise_altitude, ceiling));
            self.active = None;
            self.search = Some(ActiveSearch { decision: *d, point, arrived: None });
            return Ok(());
        }
        let Some(target) = d.target else {
            return Ok(());
        };
        // Track ids (an anonymous sensor's) are not the game's robot numbers: any id the
        // messages carry is taken, and a target the arena state does not hold is reported
        // gone at the next tick.
        if target > u32::from(u8::MAX) {
            return Err(PlannerError::UnknownTarget(target));
        }
        if d.action == Action::None {
            return Ok(());
        }
        self.search = None;
        self.active = Some(ActiveAction {
            decision: *d,
            target,
            phase: FlightPhase::Cruise,
            phase_started: d.t,
            durations: [0.0; 3],
            pid: Pid::default(),
            landing: None,
            hold_started: None,
            hold: 0.0,
            turn_before: None,
        });
        Ok(())
    }

    fn lead(&self, action: Action) -> f64 {
        match action {
            Action::Head => self.params.head_lead,
            _ => self.params.top_lead,
        }
    }

    /// The point the drone tracks, for game time `t`: the robot itself for a top touch;
    /// for a head block, the point in front of the robot where it will meet the landed
    /// drone (distance R1, eq. 5) at the contact time max(due, t + lead).
    fn reference(&self, model: &GroundRobot, now: f64, a: &ActiveAction, t: f64) -> (Vector2<f64>, f64) {
        let rr = &self.rules.robots;
        let due = if self.params.hold { a.decision.due_time() } else { a.decision.t };
        let t_ref = match a.decision.action {
            Action::Head => due.max(t + self.params.head_lead),
            _ => t,
        };
        let mut m = model.clone();
        if t_ref > now {
            m.advance(rr, now, t_ref);
        }
        let p = match a.decision.action {
            Action::Head => m.pos + m.direction() * self.rules.head_touch_radius(),
            _ => m.pos,
        };
        (p, t_ref)
    }

    fn repulsion(&self, arena: &ArenaEstimate, p: Vector2<f64>) -> Vector2<f64> {
        let mut v = Vector2::zeros();
        let r = self.params.obstacle_influence;
        for o in &arena.obstacles {
            // Look a little ahead: obstacles move.
            let q = obstacle::predict_position(&self.rules.obstacles, &self.rules.arena, o.pos, 0.5);
            for c in [o.pos, q] {
                let rel = p - c;
                let d = rel.norm().max(1e-3);
                if d < r {
                    v += rel / d * (self.params.repulsion_gain * (1.0 / d - 1.0 / r));
                }
            }
        }
        v
    }

    /// The safety layer on every horizontal velocity command: closing on an obstacle robot
    /// within the look-ahead, turn the closing part of the velocity into a sideways one;
    /// inside the safety radius, cancel any closing speed and push straight out.
    fn safe_velocity(&self, arena: &ArenaEstimate, p: Vector2<f64>, v: Vector2<f64>) -> Vector2<f64> {
        let pp = &self.params;
        let mut v = v;
        for o in &arena.obstacles {
            let rel = p - o.pos;
            let d = rel.norm().max(1e-6);
            let n = rel / d;
            let closing = -(v - o.vel).dot(&n);
            if d < pp.safety_radius {
                if closing > 0.0 {
                    v += n * closing;
                }
                v += n * (pp.cruise_speed * (pp.safety_radius - d) / pp.safety_radius + o.vel.norm());
            } else if d < pp.avoidance_lookahead && closing > 0.0 {
                let w = ((pp.avoidance_lookahead - d) / (pp.avoidance_lookahead - pp.safety_radius)).clamp(0.0, 1.0);
                let mut side = Vector2::new(-n.y, n.x);
                if side.dot(&v) < 0.0 {
                    side = -side;
                }
                v += (n + side) * (closing * w);
                if pp.braking_decel > 0.0 {
                    // Never close faster than braking at `braking_decel` stops at the
                    // safety radius.
                    let closing = -(v - o.vel).dot(&n);
                    let allowed = (2.0 * pp.braking_decel * (d - pp.safety_radius).max(0.0)).sqrt();
                    if closing > allowed {
                        v += n * (closing - allowed);
                    }
                }
            }
        }
        cap(v, pp.cruise_speed)
    }

    /// Whether the landed drone has made the head block it was sent for: the robot, at the
    /// drone (its front within R1 of it, plus `head_contact_tolerance`) and facing it, has
    /// just started a reversal, in the block's time window, and the reversal is not the
    /// timer's (which begins at the start of the robot's period).
    fn head_contact(&self, now: f64, p: Vector2<f64>, est: &RobotEstimate, a: &ActiveAction, t_contact: f64) -> bool {
        let pp = &self.params;
        let rr = &self.rules.robots;
        let Some(before) = a.turn_before else { return false };
        let rel = p - est.pos;
        let at_drone = rel.norm() <= self.rules.head_touch_radius() + pp.head_contact_tolerance;
        // Facing it when the reversal began: the heading before the turn now under way.
        let heading_before = est.heading + est.turn_remaining - est.turn_remaining.signum() * std::f64::consts::PI;
        let facing = game_model::wrap_pi(rel.y.atan2(rel.x) - heading_before).abs() < std::f64::consts::FRAC_PI_2;
        let pushed = est.turn_remaining.abs() - before;
        let reversal = pushed >= 0.5 * std::f64::consts::PI;
        let timer = est.time_in_period < self.dt * 2.0 + 1e-9 && est.time_in_period < rr.reversal_duration && pushed < 1.5 * std::f64::consts::PI;
        at_drone && facing && reversal && !timer && now >= t_contact - pp.head_lead
    }

    fn nearest_obstacle(&self, arena: &ArenaEstimate, p: Vector2<f64>) -> f64 {
        arena.obstacles.iter().map(|o| (o.pos - p).norm()).fold(f64::INFINITY, f64::min)
    }

    fn idle_setpoint(&self, now: f64, drone: &DroneState, arena: &ArenaEstimate) -> TrajectorySetpoint {
        let p = horizontal(&drone.pos);
        let v = self.safe_velocity(arena, p, self.repulsion(arena, p));
        setpoint(now, if v.norm() > 0.0 { None } else { Some(p) }, v, self.params.cruise_altitude)
    }

    fn status(&self, now: f64, a: Option<&ActiveAction>, outcome: ActionOutcome) -> PlannerStatus {
        match a {
            Some(a) => PlannerStatus {
                t: now,
                phase: if outcome == ActionOutcome::InProgress { a.phase } else { FlightPhase::Idle },
                target: Some(a.target),
                action: a.decision.action,
                decision_t: a.decision.t,
                due_time: a.decision.due_time(),
                phase_durations: a.durations,
                hold_duration: a.hold,
                outcome,
            },
            None => PlannerStatus {
                t: now,
                phase: FlightPhase::Idle,
                target: None,
                action: Action::None,
                decision_t: now,
                due_time: now,
                phase_durations: [0.0; 3],
                hold_duration: 0.0,
                outcome: ActionOutcome::InProgress,
            },
        }
    }

    /// One control step: the setpoint to send and the status to report.
    pub fn tick(&mut self, now: f64, drone: &DroneState, arena: &ArenaEstimate) -> (TrajectorySetpoint, PlannerStatus) {
        if let Some(mut s) = self.search.take() {
            let (sp, outcome) = self.fly_search(now, drone, arena, &mut s);
            let status = PlannerStatus {
                t: now,
                phase: if outcome == ActionOutcome::InProgress { FlightPhase::Cruise } else { FlightPhase::Idle },
                target: None,
                action: Action::None,
                decision_t: s.decision.t,
                due_time: s.decision.due_time(),
                phase_durations: [now - s.decision.t, 0.0, 0.0],
                hold_duration: 0.0,
                outcome,
            };
            if outcome == ActionOutcome::InProgress {
                self.search = Some(s);
                return (sp, status);
            }
            return (self.idle_setpoint(now, drone, arena), status);
        }
        let Some(mut a) = self.active.take() else {
            let s = self.status(now, None, ActionOutcome::InProgress);
            return (self.idle_setpoint(now, drone, arena), s);
        };
        let dt = self.dt;
        let idx = a.phase as usize - 1;
        a.durations[idx] = now - a.phase_started;
        let (sp, outcome) = self.fly(now, drone, arena, &mut a, dt);
        let status = self.status(now, Some(&a), outcome);
        if outcome == ActionOutcome::InProgress {
            self.active = Some(a);
            (sp, status)
        } else {
            (self.idle_setpoint(now, drone, arena), status)
        }
    }

    /// A search flight's step: cruise to the point at its altitude (the obstacle robots'
    /// safety layer as for any cruise), then hold over it for the dwell.
    fn fly_search(&self, now: f64, drone: &DroneState, arena: &ArenaEstimate, s: &mut ActiveSearch) -> (TrajectorySetpoint, ActionOutcome) {
        let pp = &self.params;
        let p = horizontal(&drone.pos);
        if now > s.decision.due_time() + pp.max_flight_time {
            return (setpoint(now, Some(p), Vector2::zeros(), pp.cruise_altitude), ActionOutcome::Timeout);
        }
        let to = s.point.xy() - p;
        let dist = to.norm();
        if s.arrived.is_none() && dist <= pp.search_arrival_radius && (drone.pos.z - s.point.z).abs() <= 0.3 {
            s.arrived = Some(now);
        }
        if s.arrived.is_some_and(|t0| now >= t0 + pp.search_dwell_s) {
            return (setpoint(now, Some(s.point.xy()), Vector2::zeros(), s.point.z), ActionOutcome::Accomplished);
        }
        let speed = pp.cruise_speed.min((2.0 * pp.cruise_braking * dist).sqrt());
        let v = if dist > 1e-9 { to / dist * speed } else { Vector2::zeros() };
        let v = self.safe_velocity(arena, p, v + self.repulsion(arena, p));
        (setpoint(now, None, v, s.point.z), ActionOutcome::InProgress)
    }

    fn enter(a: &mut ActiveAction, phase: FlightPhase, now: f64) {
        a.phase = phase;
        a.phase_started = now;
        a.pid = Pid::default();
    }

    fn fly(&mut self, now: f64, drone: &DroneState, arena: &ArenaEstimate, a: &mut ActiveAction, dt: f64) -> (TrajectorySetpoint, ActionOutcome) {
        let pp = &self.params;
        let rr = &self.rules.robots;
        let hold_sp = setpoint(now, Some(horizontal(&drone.pos)), Vector2::zeros(), pp.cruise_altitude);
        let Some(est) = arena.robot(a.target) else {
            return (hold_sp, ActionOutcome::TargetGone);
        };
        if est.status != RobotStatus::Active {
            return (hold_sp, ActionOutcome::TargetGone);
        }
        let due = if pp.hold { a.decision.due_time() } else { a.decision.t };
        let lead = self.lead(a.decision.action);
        if a.phase != FlightPhase::Approach && now > due + pp.max_flight_time {
            return (hold_sp, ActionOutcome::Timeout);
        }
        let model = est.to_model(&self.rules, now);
        let p = horizontal(&drone.pos);

        if a.phase == FlightPhase::Cruise {
            // Intercept: where the reference will be when the drone gets there.
            let mut aim = self.reference(&model, now, a, now).0;
            for _ in 0..3 {
                let arrival = now + (aim - p).norm() / pp.cruise_speed;
                aim = self.reference(&model, now, a, arrival).0;
            }
            let (r_now, _) = self.reference(&model, now, a, now);
            if (r_now - p).norm() <= pp.rho {
                Self::enter(a, FlightPhase::Track, now);
            } else if pp.cruise == CruiseMode::Mppi {
                if a.durations[0] == 0.0 {
                    self.mppi.reset();
                }
                // The reference at each step of the horizon (where the target's reference
                // will be then): the sampler's goal.
                let (n, h) = (pp.mppi.steps(), pp.mppi.step_s);
                let goals: Vec<Vector2<f64>> = (0..=n).map(|k| self.reference(&model, now, a, now + k as f64 * h).0).collect();
                let goal = |ahead: f64| goals[((ahead / h).round().max(0.0) as usize).min(n)];
                let obstacles: Vec<Vector2<f64>> = arena.obstacles.iter().map(|o| o.pos).collect();
                let prob = mppi::CruiseProblem { pos: drone.pos, vel: drone.vel, goal: &goal, obstacles: &obstacles, cruise_altitude: pp.cruise_altitude, cruise_speed: pp.cruise_speed, safety_radius: pp.safety_radius };
                let step = (now / dt).round().max(0.0) as u64;
                let mut planner = std::mem::take(&mut self.mppi);
                let u = planner.step(&self.rules, &pp.mppi, &prob, step).command;
                self.mppi = planner;
                // The safety layer stays the last word, as for the field.
                let v = self.safe_velocity(arena, p, u.xy());
                let mut sp = setpoint(now, None, v, pp.cruise_altitude);
                sp.velocity[2] = Some(u.z);
                return (sp, ActionOutcome::InProgress);
            } else {
                let to = aim - p;
                let dist = to.norm();
                let speed = pp.cruise_speed.min((2.0 * pp.cruise_braking * dist).sqrt());
                let v = if dist > 1e-9 { to / dist * speed } else { Vector2::zeros() };
                let v = self.safe_velocity(arena, p, v + self.repulsion(arena, p));
                return (setpoint(now, None, v, pp.cruise_altitude), ActionOutcome::InProgress);
            }
        }

        if a.phase == FlightPhase::Track {
            let (r_now, _) = self.reference(&model, now, a, now);
            let (r_next, _) = self.reference(&model, now, a, now + 0.1);
            let ff = (r_next - r_now) / 0.1;
            let e = r_now - p;
            let time_to_go = due - now;
            if e.norm() <= pp.eta && pp.hold {
                a.hold_started.get_or_insert(now);
            }
            if let Some(h) = a.hold_started {
                a.hold = now - h;
            }
            if e.norm() <= pp.eta && (!pp.hold || time_to_go <= lead) {
                Self::enter(a, FlightPhase::Approach, now);
                if a.decision.action == Action::Head {
                    let (l, t_contact) = self.reference(&model, now, a, now);
                    a.landing = Some((l, t_contact));
                }
            } else {
                let v = ff + cap(a.pid.update(&pp.pid, e, dt), pp.track_speed) + self.repulsion(arena, p);
                let v = self.safe_velocity(arena, p, v);
                return (setpoint(now, None, v, pp.track_altitude), ActionOutcome::InProgress);
            }
        }

        // Approach.
        if self.nearest_obstacle(arena, p) < pp.obstacle_clearance {
            return (hold_sp, ActionOutcome::ObstacleTooClose);
        }
        match a.decision.action {
            Action::Head => {
                let (l, t_contact) = a.landing.expect("set when the approach starts");
                let e = l - p;
                let v = cap(a.pid.update(&pp.pid, e, dt), pp.track_speed);
                // Descend once over the landing point.
                let landed = drone.pos.z <= self.rules.drone.head_block_max_altitude * 0.5;
                let made = match pp.head_contact {
                    HeadContact::Reversal => self.head_contact(now, p, est, a, t_contact),
                    HeadContact::AnyTurn => (est.turning || (est.pos - p).norm() < self.rules.head_touch_radius() - 0.05) && now >= t_contact - pp.head_lead,
                };
                if landed && made {
                    return (hold_sp, ActionOutcome::Accomplished);
                }
                a.turn_before = landed.then_some(est.turn_remaining.abs());
                if now > t_contact + pp.grace {
                    return (hold_sp, ActionOutcome::Timeout);
                }
                let sp = if landed {
                    touchdown(setpoint(now, Some(l), Vector2::zeros(), 0.0), pp.touchdown_speed)
                } else if e.norm() < 0.15 {
                    touchdown(setpoint(now, None, v, 0.0), pp.touchdown_speed)
                } else {
                    setpoint(now, None, v, pp.track_altitude.min(drone.pos.z))
                };
                (sp, ActionOutcome::InProgress)
            }
            _ => {
                let target = model.pos;
                let vel = model.velocity(rr);
                let e = target - p;
                let aligned = e.norm() <= pp.top_alignment;
                let on_top = drone.pos.z <= rr.height + 0.5 * self.rules.drone.top_touch_tolerance;
                if on_top && e.norm() <= pp.top_contact_radius {
                    return (hold_sp, ActionOutcome::Accomplished);
                }
                if now > due.max(a.phase_started + lead) + pp.grace {
                    return (hold_sp, ActionOutcome::Timeout);
                }
                let v = vel + cap(a.pid.update(&pp.pid, e, dt), pp.track_speed);
                let low = rr.height + 0.3;
                // Come down on the pad only when above it; otherwise wait just above the robot.
                let z = if aligned { rr.height - 0.1 } else { low };
                (setpoint(now, None, v, z), ActionOutcome::InProgress)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    /// The control step the tests fly at (50 Hz, the set's default).
    const DT: f64 = 1.0 / 50.0;
    use super::*;
    use game_model::rng::{stream, Stream};
    use game_model::{RobotDetection, Rules};
    use sim_plant::{Drone, GameEventKind, World};

    /// Flies one action in a world with one robot, with perfect estimates; returns the
    /// outcome, its time and the true contact events.
    fn fly(action: Action, heading: f64, drone_xy: Vector2<f64>, hold_delay: Option<f64>) -> (ActionOutcome, f64, Vec<GameEventKind>) {
        fly_cruising(CruiseMode::Field, action, heading, drone_xy, hold_delay)
    }

    fn fly_cruising(cruise: CruiseMode, action: Action, heading: f64, drone_xy: Vector2<f64>, hold_delay: Option<f64>) -> (ActionOutcome, f64, Vec<GameEventKind>) {
        let mut rules = Rules::paper();
        rules.robots.noise_max_heading_change = 0.0;
        let t0 = 23.0;
        let robot = GroundRobot::natural(0, Vector2::new(10.0, 10.0), heading, t0, &rules.robots, stream(1, Stream::GroundRobot, 0));
        let mut drone = Drone::landed_at(drone_xy);
        drone.pos.z = 1.6;
        let mut world = World::from_parts(rules.clone(), t0, vec![robot], vec![], drone);
        let mut params = PlannerParams::default();
        params.hold = hold_delay.is_some();
        params.cruise = cruise;
        let mut planner = ThreePhasePlanner::new(rules.clone(), params.clone(), DT);
        let mut est = arena_like(&rules);
        planner
            .set_decision(&Decision { t: t0, target: Some(0), action, predicted_delay: hold_delay.unwrap_or(0.0), expected_reward: 0.0, search: None })
            .unwrap();
        let mut events = vec![];
        loop {
            let t = world.t;
            let r = &world.robots[0];
            let det = RobotDetection { id: 0, t, pos: r.pos, heading: r.heading() };
            est.on_robot_detection(&det).unwrap();
            est.turning = r.is_turning();
            est.turn_remaining = r.turns.rotations().iter().map(|x| x.remaining * x.direction * rules.robots.turn_rate()).sum();
            est.on_drone_state(&world.drone.state(t)).unwrap();
            let arena = est.estimate(t);
            let (sp, status) = planner.tick(t, &arena.drone, &arena);
            // Touch-and-go: a flight stack is never asked below the floor.
            assert!(sp.position[2].is_none_or(|z| z >= 0.0), "setpoint below the floor: {sp:?}");
            if std::env::var("TRACE").is_ok() && ((t * 50.0).round() as i64) % 10 == 0 {
                eprintln!("t {t:.2} phase {:?} drone {:.2?} robot {:.2?} h {:.2} sp {:?}", status.phase, world.drone.pos.as_slice(), r.pos.as_slice(), r.heading(), sp);
            }
            if status.outcome != ActionOutcome::InProgress {
                return (status.outcome, t, events);
            }
            assert!(t < t0 + 120.0, "planner did not terminate");
            events.extend(world.step(&sp, DT).iter().map(|e| e.kind));
        }
    }

    fn arena_like(rules: &Rules) -> arena_estimator_like::Est {
        arena_estimator_like::Est::new(rules.clone())
    }

    /// A perfect estimator for planner tests (the real one lives in its own crate).
    mod arena_estimator_like {
        use super::*;
        use game_model::interfaces::{ArenaEstimate, RobotEstimate};
        pub struct Est {
            rules: Rules,
            det: Option<RobotDetection>,
            drone: Option<DroneState>,
            pub turning: bool,
            pub turn_remaining: f64,
        }
        impl Est {
            pub fn new(rules: Rules) -> Est {
                Est { rules, det: None, drone: None, turning: false, turn_remaining: 0.0 }
            }
            pub fn on_robot_detection(&mut self, d: &RobotDetection) -> Result<(), ()> {
                self.det = Some(*d);
                Ok(())
            }
            pub fn on_drone_state(&mut self, s: &DroneState) -> Result<(), ()> {
                self.drone = Some(*s);
                Ok(())
            }
            pub fn estimate(&self, t: f64) -> ArenaEstimate {
                let d = self.det.unwrap();
                ArenaEstimate {
                    t,
                    robots: vec![RobotEstimate {
                        id: 0,
                        pos: d.pos,
                        heading: d.heading,
                        turning: self.turning,
                        turn_remaining: self.turn_remaining,
                        time_in_period: self.rules.time_in_period(t),
                        time_in_period_sigma: 0.0,
                        status: RobotStatus::Active,
                        last_seen: t,
                        position_covariance: [0.0; 3],
                        heading_sigma: 0.0,
                    }],
                    obstacles: vec![],
                    drone: self.drone.unwrap(),
                }
            }
        }
    }

    #[test]
    fn top_touch_terminates_with_a_real_top_touch() {
        for (h, xy) in [(0.0, (2.0, 2.0)), (1.0, (18.0, 5.0)), (4.0, (10.0, 12.0))] {
            let (outcome, _, events) = fly(Action::Top, h, Vector2::new(xy.0, xy.1), None);
            assert_eq!(outcome, ActionOutcome::Accomplished);
            assert!(events.iter().any(|e| matches!(e, GameEventKind::TopTouch { .. })), "{events:?}");
            assert!(!events.iter().any(|e| matches!(e, GameEventKind::HeadTouch { .. })));
        }
    }

    /// The MPPI cruise gets there too, with every action made by a real contact, in about
    /// the field's time (both fly the same vehicle at the same cruise speed: the sampler's
    /// plan may be a little slower or faster, not seconds off).
    #[test]
    fn the_mppi_cruise_makes_both_actions_like_the_field() {
        for (action, h, xy) in [(Action::Top, 1.0, (18.0, 5.0)), (Action::Head, 2.0, (18.0, 5.0)), (Action::Top, 4.0, (2.0, 16.0)), (Action::Head, 0.0, (2.0, 2.0))] {
            let (outcome, t_mppi, events) = fly_cruising(CruiseMode::Mppi, action, h, Vector2::new(xy.0, xy.1), None);
            assert_eq!(outcome, ActionOutcome::Accomplished, "{action:?} from {xy:?}");
            let kind = |e: &GameEventKind| if action == Action::Top { matches!(e, GameEventKind::TopTouch { .. }) } else { matches!(e, GameEventKind::HeadTouch { .. }) };
            assert!(events.iter().any(kind), "{events:?}");
            let (_, t_field, _) = fly(action, h, Vector2::new(xy.0, xy.1), None);
            assert!((t_mppi - t_field).abs() < 1.5, "{action:?} from {xy:?}: mppi {t_mppi:.2} s, field {t_field:.2} s");
        }
    }

    #[test]
    fn head_block_terminates_with_a_real_head_touch() {
        for (h, xy) in [(0.0, (2.0, 2.0)), (2.0, (18.0, 5.0)), (4.5, (10.0, 14.0))] {
            let (outcome, _, events) = fly(Action::Head, h, Vector2::new(xy.0, xy.1), None);
            assert_eq!(outcome, ActionOutcome::Accomplished);
            assert!(events.iter().any(|e| matches!(e, GameEventKind::HeadTouch { .. })), "{events:?}");
        }
    }

    #[test]
    fn holding_makes_the_action_happen_at_the_due_time() {
        let (outcome, t, _) = fly(Action::Top, 0.5, Vector2::new(4.0, 4.0), Some(14.0));
        assert_eq!(outcome, ActionOutcome::Accomplished);
        assert!((t - (23.0 + 14.0)).abs() < 1.0, "accomplished at {t}, due at 37");
        let (outcome, t, _) = fly(Action::Head, 0.5, Vector2::new(4.0, 4.0), Some(14.0));
        assert_eq!(outcome, ActionOutcome::Accomplished);
        assert!((t - (23.0 + 14.0)).abs() < 1.0, "accomplished at {t}, due at 37");
    }

    /// Crossing the arena through the obstacle robots' circle, the drone (at cruise
    /// altitude, below their poles) keeps clear of every one of them.
    #[test]
    fn cruise_keeps_clear_of_obstacle_robots() {
        let rules = Rules::iarc();
        let params = PlannerParams::default();
        let (or, ar) = (&rules.obstacles, &rules.arena);
        let c = Vector2::new(ar.size / 2.0, ar.size / 2.0);
        let mut closest = f64::INFINITY;
        for k in 0..12 {
            let a = k as f64 * std::f64::consts::TAU / 12.0;
            let dir = Vector2::new(a.cos(), a.sin());
            let t0 = 23.0;
            let robot = GroundRobot::natural(0, c + dir * 8.0, a + std::f64::consts::FRAC_PI_2, t0, &rules.robots, stream(k, Stream::GroundRobot, 0));
            let mut drone = Drone::landed_at(c - dir * 8.0);
            drone.pos.z = params.cruise_altitude;
            // Obstacle robots spread so that one sits on the straight path.
            let mut obstacles = game_model::ObstacleRobot::start_all(or);
            for o in &mut obstacles {
                o.angle += a;
            }
            let mut world = World::from_parts(rules.clone(), t0, vec![robot], obstacles, drone);
            let mut planner = ThreePhasePlanner::new(rules.clone(), params.clone(), DT);
            planner.set_decision(&Decision { t: t0, target: Some(0), action: Action::Top, predicted_delay: 0.0, expected_reward: 0.0, search: None }).unwrap();
            loop {
                let arena = world.truth();
                let (sp, status) = planner.tick(world.t, &arena.drone, &arena);
                if status.outcome != ActionOutcome::InProgress {
                    break;
                }
                assert!(world.t < t0 + 120.0, "the flight did not end");
                world.step(&sp, DT);
                if world.drone.pos.z < or.pole_height {
                    for o in &world.obstacles {
                        closest = closest.min((o.position(or, ar) - Vector2::new(world.drone.pos.x, world.drone.pos.y)).norm());
                    }
                }
            }
            assert_eq!(world.score().collisions, 0, "flight {k} hit an obstacle robot");
        }
        assert!(closest > or.body_radius + rules.drone.radius + 0.2, "came within {closest} m of an obstacle robot's pole");
    }

    /// Item 3 of issue 17: the landed drone takes for its head block only a reversal the
    /// robot starts at the drone and facing it, and not the timer's; "turning" alone (the
    /// rule before) also takes a reversal far away or the timer's.
    #[test]
    fn a_head_block_is_only_the_reversal_the_drone_was_sent_to_make() {
        let rules = Rules::iarc();
        let r1 = rules.head_touch_radius();
        let planner = ThreePhasePlanner::new(rules.clone(), PlannerParams::default(), DT);
        let d = Decision { t: 30.0, target: Some(0), action: Action::Head, predicted_delay: 5.0, expected_reward: 1.0, search: None };
        let mut a = ActiveAction { decision: d, target: 0, phase: FlightPhase::Approach, phase_started: 33.0, durations: [0.0; 3], pid: Pid::default(), landing: None, hold_started: None, hold: 0.0, turn_before: Some(0.0) };
        let drone = Vector2::new(10.0, 10.0);
        // The robot came from the west, heading east; its front met the drone at R1 and it has
        // started its reversal (clockwise: -pi to go), 8 s into its period.
        let base = RobotEstimate { id: 0, pos: Vector2::new(10.0 - r1, 10.0), heading: 0.0, turning: true, turn_remaining: -std::f64::consts::PI, time_in_period: 8.0, time_in_period_sigma: 0.1, status: RobotStatus::Active, last_seen: 35.0, position_covariance: [0.0; 3], heading_sigma: 0.0 };
        let made = |e: &RobotEstimate, a: &ActiveAction| planner.head_contact(35.0, drone, e, a, 35.0);
        assert!(made(&base, &a), "the block");
        // 1 m short of the drone: a reversal, but not at the drone.
        assert!(!made(&RobotEstimate { pos: Vector2::new(9.0 - r1, 10.0), ..base }, &a));
        // The drone behind the robot (it heads west, away from it).
        assert!(!made(&RobotEstimate { heading: std::f64::consts::PI, ..base }, &a), "facing away");
        // The timer fired this very step (its period starts with the reversal).
        assert!(!made(&RobotEstimate { time_in_period: 0.01, ..base }, &a), "the timer's reversal");
        // Already reversing the step before (nothing new was pushed).
        a.turn_before = Some(std::f64::consts::PI);
        assert!(!made(&base, &a), "no new reversal");
        a.turn_before = Some(0.0);
        // Mid-way through its reversal the heading is turned, but the reversal began facing
        // the drone: the heading before the turn is what counts.
        let mid = RobotEstimate { heading: -1.0, turn_remaining: -(std::f64::consts::PI - 1.0), ..base };
        a.turn_before = Some(0.0);
        assert!(made(&mid, &a), "the block, seen a little late");
    }

    /// The braking cap: heading straight at an obstacle robot 2 m away at cruise speed,
    /// the commanded closing speed is at most sqrt(2 a (d - safety radius)); off (0), the
    /// layer leaves more.
    #[test]
    fn the_braking_cap_limits_the_closing_speed() {
        let rules = Rules::iarc();
        let obstacle = game_model::interfaces::ObstacleEstimate { id: 0, pos: Vector2::new(12.0, 10.0), vel: Vector2::zeros() };
        let drone = DroneState { t: 0.0, pos: nalgebra::Vector3::new(10.0, 10.0, 1.6), vel: nalgebra::Vector3::zeros(), yaw: 0.0 };
        let arena = ArenaEstimate { t: 0.0, robots: vec![], obstacles: vec![obstacle], drone };
        let closing = |decel: f64| {
            let p = ThreePhasePlanner::new(rules.clone(), PlannerParams { braking_decel: decel, ..PlannerParams::default() }, DT);
            let v = p.safe_velocity(&arena, Vector2::new(10.0, 10.0), Vector2::new(p.params.cruise_speed, 0.0));
            v.x
        };
        let pp = PlannerParams::default();
        let allowed = (2.0 * 1.5 * (2.0 - pp.safety_radius)).sqrt();
        assert!(closing(1.5) <= allowed + 1e-9, "{} > {allowed}", closing(1.5));
        assert!(closing(0.0) > allowed, "without the cap the layer closes faster: {}", closing(0.0));
    }

    #[test]
    fn bad_decisions_are_rejected() {
        let mut p = ThreePhasePlanner::new(Rules::paper(), PlannerParams::default(), DT);
        let bad = Decision { t: 0.0, target: Some(256), action: Action::Top, predicted_delay: 1.0, expected_reward: 0.0, search: None };
        assert_eq!(p.set_decision(&bad), Err(PlannerError::UnknownTarget(256)));
        let nan = Decision { predicted_delay: f64::NAN, target: Some(1), ..bad };
        assert!(p.set_decision(&nan).is_err());
        assert!(p.is_idle());
        // A track id the arena state does not hold: taken, and reported gone at once.
        let absent = Decision { target: Some(77), ..bad };
        p.set_decision(&absent).unwrap();
        let drone = DroneState { t: 0.0, pos: nalgebra::Vector3::new(5.0, 5.0, 1.6), vel: nalgebra::Vector3::zeros(), yaw: 0.0 };
        let arena = ArenaEstimate { t: 0.0, robots: vec![], obstacles: vec![], drone };
        let (_, status) = p.tick(0.0, &drone, &arena);
        assert_eq!(status.outcome, ActionOutcome::TargetGone);
        assert!(p.is_idle());
    }
}
