//! What both flight-stack bridges (`px4_bridge`, `mavlink_bridge`) do the same way: keep
//! the supervisor's inputs (the vehicle's status and position, the estimate's and the
//! planner's freshness, the referee's game-over), tick the supervisor, and report its state
//! on `/supervisor/status`. Each bridge adds only its wire (a crate of its own: message
//! layouts, transport, conversions) behind the [`Wire`] trait.
//!
//! Lockstep: a tick runs on each planner setpoint, at its stamp, and sees the vehicle
//! status and the arena estimate as they were before that stamp (one step back: those
//! have certainly arrived, so the run is the same every time). Free-running: ticks run on
//! the bridge's timer, at its clock, with what has arrived.

pub mod host;

use flight_supervisor::{FlightState, GameLimits, Inputs, Outputs, Reason, Supervisor, SupervisorParams, VehicleView};
use game_model::{DroneState, TrajectorySetpoint};
use shepherd_msgs::shepherd_msgs::msg as sm;

use node_kit::lockstep::BadInput;
use node_kit::{convert, topics};

/// A value known from a stamp on, with the one before it (for "as before t").
#[derive(Clone, Debug)]
struct Latest<T> {
    last: Option<(f64, T)>,
    before: Option<(f64, T)>,
}

impl<T> Default for Latest<T> {
    fn default() -> Self {
        Latest { last: None, before: None }
    }
}

impl<T: Clone> Latest<T> {
    fn put(&mut self, t: f64, v: T) {
        match &self.last {
            Some((lt, _)) if *lt == t => self.last = Some((t, v)),
            Some((lt, _)) if *lt > t => {}
            _ => self.before = std::mem::replace(&mut self.last, Some((t, v))),
        }
    }

    /// The newest value stamped strictly before `t`.
    fn before(&self, t: f64) -> Option<&(f64, T)> {
        [&self.last, &self.before].into_iter().flatten().find(|(s, _)| *s < t)
    }

    fn newest(&self) -> Option<&(f64, T)> {
        self.last.as_ref()
    }
}

/// The supervisor with its inputs.
pub struct VehicleLink {
    sup: Supervisor,
    lockstep: bool,
    /// Below this height, slower than 0.2 m/s vertically, for a second: on the ground (for
    /// stacks whose status does not say it, as their land detectors judge it), m.
    landed_height: f64,
    low_since: Option<f64>,
    vehicle: Latest<VehicleView>,
    /// The stack's own landed flag, when its status carries one.
    stack_landed: Option<bool>,
    /// The stack's land detector, when it reports apart (PX4's vehicle_land_detected), dated
    /// as the status is.
    land_detector: Latest<bool>,
    /// The battery's charge left, 0..1, when the stack reports it.
    battery: Option<f64>,
    drone: Option<DroneState>,
    estimate: Latest<()>,
    setpoint: Option<(f64, TrajectorySetpoint)>,
    last_status_t: f64,
    previous: FlightState,
    gate: convert::FrameGate,
}

impl VehicleLink {
    pub fn new(params: SupervisorParams, limits: GameLimits, lockstep: bool, landed_height: f64) -> VehicleLink {
        VehicleLink {
            sup: Supervisor::new(params, limits),
            lockstep,
            landed_height,
            low_since: None,
            vehicle: Latest::default(),
            stack_landed: None,
            land_detector: Latest::default(),
            battery: None,
            drone: None,
            estimate: Latest::default(),
            setpoint: None,
            last_status_t: f64::NEG_INFINITY,
            previous: FlightState::Preflight,
            gate: convert::FrameGate::default(),
        }
    }

    pub fn supervisor(&self) -> &Supervisor {
        &self.sup
    }

    pub fn lockstep(&self) -> bool {
        self.lockstep
    }

    /// Whether the vehicle is on the ground at `t`: its land detector's word when it gives
    /// one (lockstep: the newest before `t`), else its status's landed flag, else the height
    /// (low and slow for a second).
    fn landed(&self, t: f64) -> bool {
        let detector = if self.lockstep { self.land_detector.before(t) } else { self.land_detector.newest() };
        detector.map(|(_, l)| *l).or(self.stack_landed).unwrap_or_else(|| self.drone.as_ref().zip(self.low_since).is_some_and(|(d, s)| d.t - s >= 1.0))
    }

    /// The stack's land detector at `t` (lockstep: its stamp; free-running: arrival).
    pub fn land_detected(&mut self, t: f64, landed: bool) {
        self.land_detector.put(t, landed);
    }

    /// The vehicle's status, heard at `t` (lockstep: its stamp; free-running: arrival).
    pub fn vehicle(&mut self, t: f64, mut v: VehicleView, stack_landed: Option<bool>) {
        self.stack_landed = stack_landed;
        v.heard = t;
        self.vehicle.put(t, v);
    }

    /// The battery's charge left, 0..1 (None: unknown).
    pub fn battery(&mut self, remaining: Option<f64>) {
        self.battery = remaining;
    }

    /// The stack's own landed flag, when it reports one apart from its status.
    pub fn stack_landed(&mut self, landed: Option<bool>) {
        self.stack_landed = landed;
    }

    /// The vehicle's state in `map` (from its odometry).
    pub fn drone(&mut self, s: DroneState) {
        let low = s.pos.z < self.landed_height && s.vel.z.abs() < 0.2;
        self.low_since = if low { self.low_since.or(Some(s.t)) } else { None };
        self.drone = Some(s);
    }

    /// An arena estimate stamped `stamp`, received at `now`.
    pub fn estimate(&mut self, m: &sm::ArenaState, now: f64) -> Result<(), Option<BadInput>> {
        self.gate.admit_arena_state(m)?;
        let t = if self.lockstep { convert::seconds(&m.header.stamp) } else { now };
        self.estimate.put(t, ());
        Ok(())
    }

    /// The referee says the game is over (`/sim/score` finished): land.
    pub fn game_over(&mut self) {
        self.sup.request_land(Reason::GameOver);
    }

    /// An operator's land request (the bridges' live `land` parameter).
    pub fn land(&mut self) {
        self.sup.request_land(Reason::Commanded);
    }

    /// A planner setpoint, and the tick that forwards it at once: in lockstep the tick of
    /// its step (at its stamp), free-running at `now`. Returns the tick's time and outputs.
    pub fn planner_setpoint(&mut self, m: &sm::TrajectorySetpoint, now: f64) -> Result<(f64, Outputs), Option<BadInput>> {
        self.gate.admit(topics::SETPOINT.name, "shepherd_msgs/TrajectorySetpoint", "header.frame_id", &m.header.frame_id, &[convert::FRAME])?;
        let sp = convert::setpoint_from(m).map_err(|e| Some((topics::SETPOINT.name, e.to_string())))?;
        let t = if self.lockstep { sp.t } else { now };
        self.setpoint = Some((t, sp));
        Ok((t, self.tick(t)))
    }

    /// One supervisor tick at `t`.
    pub fn tick(&mut self, t: f64) -> Outputs {
        let landed = self.landed(t);
        let (vehicle, estimate) = if self.lockstep { (self.vehicle.before(t), self.estimate.before(t)) } else { (self.vehicle.newest(), self.estimate.newest()) };
        let vehicle = vehicle.map(|(_, v)| VehicleView { landed, battery: self.battery, ..v.clone() });
        let inp = Inputs {
            vehicle: vehicle.as_ref(),
            position: self.drone.as_ref().map(|d| (d.t, d.pos)),
            estimate: estimate.map(|(s, _)| *s),
            setpoint: self.setpoint.as_ref().map(|(s, sp)| (*s, sp)),
        };
        let out = self.sup.tick(t, &inp);
        for tr in &out.transitions {
            let log = if matches!(tr.reason, Reason::Sequence | Reason::GameOver) { log::Level::Info } else { log::Level::Warn };
            log::log!(log, "supervisor: {} -> {} ({}) at t = {:.2} s", tr.from.name(), tr.to.name(), tr.reason.name(), tr.t);
            self.previous = tr.from;
        }
        out
    }

    /// Lockstep, once the steps have stopped (the plant ends its game and stops stepping
    /// while the vehicle lands): a tick just after the newest vehicle status, so the
    /// supervisor still sees the disarm it asked for. None before any status.
    pub fn idle_tick(&mut self) -> Option<(f64, Outputs)> {
        let t = self.vehicle.newest()?.0 + 1e-3;
        Some((t, self.tick(t)))
    }

    /// `/supervisor/status` when due: on a transition, and once a second.
    pub fn status_due(&mut self, t: f64, out: &Outputs) -> Option<sm::SupervisorStatus> {
        if out.transitions.is_empty() && t - self.last_status_t < 1.0 {
            return None;
        }
        self.last_status_t = t;
        Some(self.status(t))
    }

    pub fn status(&self, t: f64) -> sm::SupervisorStatus {
        let v = self.vehicle.newest().map(|(_, v)| v);
        let link = v.is_some_and(|v| t - v.heard <= self.sup.params().vehicle_timeout_s);
        sm::SupervisorStatus {
            header: convert::header(t),
            state: self.sup.state().name().into(),
            reason: self.sup.reason().name().into(),
            previous_state: self.previous.name().into(),
            state_since: convert::time_of(self.sup.since()),
            link,
            armed: v.is_some_and(|v| v.armed),
            vehicle_mode: v.map_or("other".into(), |v| format!("{:?}", v.mode).to_lowercase()),
            landed: self.landed(t),
        }
    }

    /// The vehicle's last state, if known.
    pub fn drone_state(&self) -> Option<&DroneState> {
        self.drone.as_ref()
    }
}

/// A flight stack's wire as the bridge loop sees it: the supervisor's link, and the wire
/// form of a tick (what the bridge sends the stack).
pub trait Wire {
    type Out;
    fn link(&mut self) -> &mut VehicleLink;
    fn wire(&mut self, t: f64, out: &Outputs) -> Self::Out;
}

/// What the node set tells a bridge, whatever its wire.
pub enum LinkInput {
    Setpoint(sm::TrajectorySetpoint),
    State(sm::ArenaState),
    Score(sm::GameScore),
    /// The parameters changed: whether `land` is now set.
    Land(bool),
}

/// Subscribes a bridge's inbox to what the node set tells it (`/planner/setpoint`,
/// `/arena/state`, `/sim/score`) and to its `land` parameter, each as `wrap(LinkInput)`.
pub fn subscribe_link<E: 'static, P: LandParameter>(inbox: &mut node_runtime::Inbox<E>, ros: &mut node_runtime::RosNode, changes: tokio::sync::watch::Receiver<P>, wrap: fn(LinkInput) -> E) -> Result<(), node_runtime::RuntimeError> {
    inbox.subscribe(ros, &topics::SETPOINT, move |m| wrap(LinkInput::Setpoint(m)))?;
    inbox.subscribe(ros, &topics::ARENA_STATE, move |m| wrap(LinkInput::State(m)))?;
    inbox.subscribe(ros, &topics::SCORE, move |m| wrap(LinkInput::Score(m)))?;
    inbox.add_param_changes(changes, move |p| wrap(LinkInput::Land(p.land())));
    Ok(())
}

/// A bridge's parameters: whether `land` is set.
pub trait LandParameter: Clone + Send + Sync + 'static {
    fn land(&self) -> bool;
}

/// A supervisor tick to send: its `/supervisor/status` when due, and its wire form.
pub struct Tick<O> {
    pub status: Option<sm::SupervisorStatus>,
    pub wire: O,
}

/// The node-set side of both bridge loops: keeps what the clock side needs to know. The
/// wall clock is the executable's: it passes `wall` in.
pub struct BridgeLoop {
    lockstep: bool,
    game_over: bool,
    /// When the last planner setpoint came (wall clock): lockstep follows the vehicle on
    /// the bridge's own clock once the steps have stopped after the game.
    last_setpoint: std::time::Instant,
}

impl BridgeLoop {
    pub fn new(lockstep: bool, wall: std::time::Instant) -> BridgeLoop {
        BridgeLoop { lockstep, game_over: false, last_setpoint: wall }
    }

    /// One input from the node set, heard at `now` (the node's clock) and `wall`; a
    /// setpoint ticks.
    pub fn input<W: Wire>(&mut self, w: &mut W, input: LinkInput, now: f64, wall: std::time::Instant) -> Option<Tick<W::Out>> {
        match input {
            LinkInput::Setpoint(m) => match w.link().planner_setpoint(&m, now) {
                Ok((t, out)) => {
                    self.last_setpoint = wall;
                    Some(Self::tick_of(w, t, &out))
                }
                Err(Some(bad)) => {
                    node_kit::log_bad_input(&bad);
                    None
                }
                Err(None) => None,
            },
            LinkInput::State(m) => {
                if let Err(Some(bad)) = w.link().estimate(&m, now) {
                    node_kit::log_bad_input(&bad);
                }
                None
            }
            LinkInput::Land(false) => None,
            LinkInput::Land(true) => {
                log::warn!("land requested (parameter land)");
                w.link().land();
                None
            }
            LinkInput::Score(m) => {
                if m.finished && !self.game_over {
                    self.game_over = true;
                    log::info!("the game is over: landing");
                    w.link().game_over();
                }
                None
            }
        }
    }

    /// The bridge's clock ticked at `now`: free-running, a supervisor tick; lockstep, one
    /// only once the steps have stopped after the game (to follow the vehicle down).
    pub fn clock<W: Wire>(&mut self, w: &mut W, now: f64, wall: std::time::Instant) -> Option<Tick<W::Out>> {
        if !self.lockstep {
            let out = w.link().tick(now);
            Some(Self::tick_of(w, now, &out))
        } else if self.game_over && wall.duration_since(self.last_setpoint) > std::time::Duration::from_secs(1) {
            let (t, out) = w.link().idle_tick()?;
            Some(Self::tick_of(w, t, &out))
        } else {
            None
        }
    }

    fn tick_of<W: Wire>(w: &mut W, t: f64, out: &Outputs) -> Tick<W::Out> {
        let status = w.link().status_due(t, out);
        Tick { status, wire: w.wire(t, out) }
    }
}

/// `map` -> the flight stack's local NED frame, for `/tf_static`.
pub fn ned_static_transform(pose: &node_kit::frames::ArenaPose, ned_frame: &str) -> shepherd_msgs::tf2_msgs::msg::TFMessage {
    use shepherd_msgs::geometry_msgs::msg::{Quaternion, Transform, TransformStamped, Vector3 as MVector3};
    let (o, q) = pose.ned_frame_in_map();
    let c = q.coords;
    let transform = Transform { translation: MVector3 { x: o.x, y: o.y, z: o.z }, rotation: Quaternion { x: c.x, y: c.y, z: c.z, w: c.w } };
    let header = shepherd_msgs::std_msgs::msg::Header { stamp: convert::time_of(0.0), frame_id: convert::FRAME.into() };
    shepherd_msgs::tf2_msgs::msg::TFMessage { transforms: vec![TransformStamped { header, child_frame_id: ned_frame.into(), transform }] }
}

/// `sp` restamped at `t` (the tick it goes out in).
pub fn stamped(sp: &TrajectorySetpoint, t: f64) -> TrajectorySetpoint {
    TrajectorySetpoint { t, ..sp.clone() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn latest_before_is_strictly_older() {
        let mut l = Latest::default();
        l.put(1.0, 'a');
        l.put(2.0, 'b');
        assert_eq!(l.before(2.0), Some(&(1.0, 'a')));
        assert_eq!(l.before(2.5), Some(&(2.0, 'b')));
        assert_eq!(l.before(1.0), None);
        l.put(1.5, 'x');
        assert_eq!(l.newest(), Some(&(2.0, 'b')), "an older sample does not replace a newer one");
    }

    /// PX4's land detector decides "landed" over the height guess, and in lockstep only from
    /// its stamp on: a vehicle hovering at 1.5 m that PX4 calls landed at t = 2 is landed for
    /// ticks after 2 s, not before; one low and slow for seconds that PX4 calls flying is not.
    #[test]
    fn the_stacks_land_detector_decides_landed_from_its_stamp() {
        let limits = GameLimits { arena_size: 20.0, duration: 600.0 };
        let mut link = VehicleLink::new(SupervisorParams::default(), limits, true, 0.1);
        let at = |t: f64, z: f64| DroneState { t, pos: nalgebra::Vector3::new(5.0, 5.0, z), vel: nalgebra::Vector3::zeros(), yaw: 0.0 };
        link.drone(at(1.0, 1.5));
        link.land_detected(2.0, true);
        assert!(!link.status(2.0).landed, "stamped 2 s: not before a tick after it");
        assert!(link.status(2.02).landed);
        let mut low = VehicleLink::new(SupervisorParams::default(), limits, false, 0.1);
        for k in 0..200 {
            low.drone(at(f64::from(k) * 0.02, 0.05));
        }
        assert!(low.status(4.0).landed, "no land detector: low and slow for 4 s is landed");
        low.land_detected(3.9, false);
        assert!(!low.status(4.0).landed, "the land detector says flying");
    }

    /// The supervisor's transitions of a short lockstep start: the vehicle on the ground,
    /// disarmed at step 0, armed from step 1 on (the plant arms it on the arm command of
    /// step 1's tick); the estimate and the status of step k arrive after setpoint k went out
    /// (the plant steps on it). With `resend`, the planner re-sends setpoint 1 after the
    /// plant's step-1 status is in, as a lockstep node re-sends a step nobody answered.
    fn lockstep_start(resend: bool) -> Vec<(f64, FlightState)> {
        let dt = 0.02;
        let mut link = VehicleLink::new(SupervisorParams::default(), GameLimits { arena_size: 20.0, duration: 600.0 }, true, 0.1);
        let view = |armed| VehicleView { heard: 0.0, armed, mode: flight_supervisor::VehicleMode::Other, landed: !armed, battery: Some(0.9) };
        let setpoint = |t: f64| convert::setpoint_msg(&TrajectorySetpoint::hold(t, nalgebra::Vector3::new(1.0, 1.0, 0.0)));
        let step = |link: &mut VehicleLink, k: usize| {
            let t = k as f64 * dt;
            link.drone(DroneState { t, pos: nalgebra::Vector3::new(1.0, 1.0, 0.0), vel: nalgebra::Vector3::zeros(), yaw: 0.0 });
            link.vehicle(t, view(k >= 1), None);
            link.estimate(&sm::ArenaState { header: convert::header(t), ..Default::default() }, 99.0).unwrap();
        };
        let mut transitions = Vec::new();
        let mut tick = |link: &mut VehicleLink, k: usize| {
            let (_, out) = link.planner_setpoint(&setpoint(k as f64 * dt), 99.0).unwrap();
            transitions.extend(out.transitions.iter().map(|tr| (tr.t, tr.to)));
        };
        step(&mut link, 0);
        tick(&mut link, 1);
        step(&mut link, 1);
        if resend {
            tick(&mut link, 1);
        }
        tick(&mut link, 2);
        step(&mut link, 2);
        transitions
    }

    /// Lockstep: a tick sees the status and estimate from before its step, so a re-sent
    /// setpoint ticks as its first sending did even when its step's status is in by then:
    /// the game does not depend on whether a re-send happened. Worked by hand: the tick of
    /// step 1 sees step 0's fresh estimate and disarmed vehicle (preflight -> arming); the
    /// vehicle is armed from step 1, which the tick of step 2 is the first to see
    /// (arming -> taking_off at t = 0.04 s).
    #[test]
    fn a_re_sent_lockstep_setpoint_ticks_on_the_inputs_from_before_its_step() {
        let want = vec![(0.02, FlightState::Arming), (0.04, FlightState::TakingOff)];
        assert_eq!(lockstep_start(false), want);
        assert_eq!(lockstep_start(true), want, "a re-sent setpoint saw its own step's status");
    }
}
