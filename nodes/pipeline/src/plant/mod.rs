//! The `sim_plant` node: the simulated game world and drone (what sees it is the
//! `sim_sensor` node, on the ground truth). Publishes `/clock`, drone odometry, ground
//! truth and the score; follows `/planner/setpoint`.
//!
//! Lockstep: the outputs of step k go out, then the plant advances once the planner's
//! setpoint stamped t_k is in. Free-running: it advances on its own schedule (kept by the
//! executable) with the latest setpoint.

pub mod flight_stack;
pub mod node;

use node_kit::frames::ArenaPose;
use game_model::TrajectorySetpoint;
use shepherd_msgs::px4_msgs::msg as px4;
use sim_plant::{VehicleModelName, AutopilotParams, Firmware, QuadrotorParams};
use node_runtime::node_parameters;
use node_runtime::params::{in_ranges, MAX_SECONDS};
use shepherd_msgs::nav_msgs::msg::Odometry;
use shepherd_msgs::rosgraph_msgs::msg::Clock;
use shepherd_msgs::shepherd_msgs::msg as sm;
use sim_plant::{GameEvent, World};

use crate::convert;
use crate::lockstep::{BadInput, ControlRate, SensorRate, StepClock, StepJoin};
pub use flight_stack::{Asker, EmulatedAutopilot, PlantInterface};
use crate::rules::{GameParams, GameRules, RulesLoadError};
use crate::stepper::{Ports, Stepper};
use crate::topics;

node_parameters! {
    /// Parameters of the sim_plant node.
    pub struct PlantNodeParams {
        #[common] pub game: GameParams,
        #[common] pub control: ControlRate,
        #[common] pub sensing: SensorRate,
        /// Seed of the game (robots' noise; sim_sensor takes the same for its own).
        pub seed: u64 = 1,
        /// Advance only when the planner's setpoint for the step has arrived.
        pub lockstep: bool = true,
        /// Free-running speed, x real time.
        pub real_time_factor: f64 = 1.0,
        /// How the drone moves: point (a setpoint-following point vehicle with speed and
        /// acceleration limits, the fast default) or quadrotor (a rigid-body quad X with
        /// rotors, motors, drag and an on-board cascaded controller: the `quadrotor` group).
        pub vehicle_model: VehicleModelName = VehicleModelName::Point,
        /// vehicle_model quadrotor: the airframe, its controller and the wind (PX4's X500 by
        /// default; each number's source is in sim_plant::quadrotor).
        pub quadrotor: QuadrotorParams = QuadrotorParams::x500(),
        /// Lockstep: re-send a step not answered within this, s (wall clock).
        pub resend_s: f64 = 0.5,
        /// Lockstep: after this long without the step's setpoint, warn and hold the last one, s.
        pub setpoint_timeout_s: f64 = 10.0,
        /// direct (follow /planner/setpoint, publish /drone/odom), px4 (PX4's side of
        /// /fmu/in and /fmu/out, for px4_bridge) or mavlink (an ArduPilot's side of MAVLink,
        /// for mavlink_bridge).
        pub interface: PlantInterface = PlantInterface::Direct,
        /// Where the arena's map frame lies in the emulated stack's local NED frame.
        pub arena_pose: ArenaPose = ArenaPose::default(),
        /// The emulated PX4's parameters (interface px4).
        pub px4: AutopilotParams = AutopilotParams::for_stack(Firmware::Px4),
        /// The emulated ArduPilot's parameters (interface mavlink).
        pub ardupilot: AutopilotParams = AutopilotParams::for_stack(Firmware::Ardupilot),
        /// Interface px4: the PX4 release emulated (its topic names and layouts): v1.15 .. v1.18.
        pub px4_version: crate::px4::Px4Version = crate::px4::Px4Version::V1_16,
        /// AMSL altitude of the arena floor, m (a finite take-off altitude is AMSL).
        pub home_amsl: f64 = 0.0,
        /// Interface px4/mavlink: MAVLink address of the bridge (udpout:HOST:PORT).
        pub mavlink_url: String = "udpout:127.0.0.1:14550".into(),
        /// Interface px4: the emulated PX4's MAV_SYS_ID (vehicle_status.system_id; commands
        /// for another system are ignored). SITL instance N is system N + 1.
        pub px4_system_id: u8 = 1,
        /// Interface px4/mavlink: how long before the game's start the emulated autopilot
        /// booted, s (its clock: MAVLink `time_boot_ms` and TIMESYNC, PX4's timestamps);
        /// negative: drawn from the seed, 5 to 65 s in whole ms, so every game exercises the
        /// bridges' clock mapping; at least 1 ms (its clock is never 0 when it answers).
        pub autopilot_boot_s: f64 = -1.0,
        /// Interface px4: PX4's UXRCE_DDS_SYNCT (default on, as PX4's): its client maps the
        /// stamps it sends to the agent's clock (ours), reads ours back (an incoming stamp s
        /// becomes min(s - offset, now), 0 "stamp on arrival") and publishes
        /// /fmu/out/timesync_status; off, its stamps are its own boot clock both ways.
        pub px4_synct: bool = true,
        /// Interface mavlink: the emulated ArduPilot's MAVLink system id (SYSID_THISMAV;
        /// its component is 1, MAV_COMP_ID_AUTOPILOT1).
        pub mavlink_system_id: u8 = 1,
        /// Interface px4/mavlink: after the game, fly on until the vehicle is disarmed, at
        /// most this long (game time), s.
        pub after_game_s: f64 = 60.0,
        /// Fault injection (free-running): the flight stack's input link (PX4's /fmu/in, or
        /// what the MAVLink bridge sends) is down from this game time, s; negative: never.
        pub link_down_at_s: f64 = -1.0,
        /// How long the link stays down, s.
        pub link_down_s: f64 = 0.0,
        /// After game over, keep announcing the final score and ground truth this long
        /// (wall time, s), then exit cleanly: the score is latched, so a tool that joins
        /// later still reads it while the plant runs.
        pub linger_s: f64 = 3.0,
    }
}

crate::rules::game_rules!(PlantNodeParams);

impl node_runtime::NodeParameters for PlantNodeParams {
    fn validate(&self) -> Result<(), String> {
        self.control.check()?;
        self.sensing.check(&self.control)?;
        in_ranges(&[
            ("real_time_factor", self.real_time_factor, 1e-3, 1e4),
            ("resend_s", self.resend_s, 1e-3, MAX_SECONDS),
            ("setpoint_timeout_s", self.setpoint_timeout_s, 1e-3, MAX_SECONDS),
            ("linger_s", self.linger_s, 0.0, MAX_SECONDS),
            ("after_game_s", self.after_game_s, 0.0, MAX_SECONDS),
            ("autopilot_boot_s", self.autopilot_boot_s, -1.0, MAX_SECONDS),
            ("home_amsl", self.home_amsl, -1000.0, 10000.0),
        ])?;
        in_ranges(&[("link_down_s", self.link_down_s, 0.0, MAX_SECONDS)])?;
        if self.link_down_at_s >= 0.0 && self.lockstep {
            return Err("link_down_at_s (fault injection) needs lockstep:=false: a lockstep plant steps on the link's setpoints".into());
        }
        self.arena_pose.validate()?;
        self.px4.validate()?;
        self.ardupilot.validate()?;
        self.quadrotor.check()
    }
}

/// What the plant writes for a step (as a [`Stepper`]: [`PlantStepper::emit`] fills it,
/// and only with what something reads).
#[derive(Default)]
pub struct PlantOutput {
    pub clock: Vec<Clock>,
    pub odometry: Vec<Odometry>,
    pub truth: Vec<sm::ArenaState>,
    pub score: Vec<sm::GameScore>,
    pub bad: Vec<BadInput>,
}

/// Which of the plant's outputs something reads.
#[derive(Clone, Copy)]
struct Read {
    clock: bool,
    odometry: bool,
    truth: bool,
    score: bool,
}

/// The plant core (the world) in its node's sequencing.
pub struct PlantStepper {
    world: World,
    clock: StepClock,
    dt: f64,
    lockstep: bool,
    /// Ground truth is written every this many steps (1 over DDS; in process, where only
    /// the sensor reads it, its period).
    truth_period: u64,
    /// Lockstep: the setpoints by the step they are for.
    pending: StepJoin<TrajectorySetpoint>,
    last_sp: TrajectorySetpoint,
    /// Setpoint frames refused so far (each reported once).
    gate: convert::FrameGate,
    /// Interface px4 or mavlink: the emulated flight stack.
    emulated: Option<EmulatedAutopilot>,
    /// Interface mavlink: what the emulated ArduPilot was asked to stream, and its answers
    /// to those requests.
    mav_streams: crate::mavlink::Streams,
    mav_acks: Vec<crate::mavlink::MavMessage>,
    /// Interface px4: the emulated PX4's system id.
    px4_system_id: u8,
    /// The emulated autopilot's clock at the game's start, ns (it booted this long before).
    boot_ns: i64,
    /// PX4's UXRCE_DDS_SYNCT.
    px4_synct: bool,
    home_amsl: f64,
    after_game_s: f64,
    /// MAVLink: the newest position target's time, ns (commands are dated by it).
    last_target_ns: i64,
    /// Fault injection: the flight stack's input link is down in [start, end), game s.
    link_down: Option<(f64, f64)>,
    link_was_down: bool,
    out: PlantOutput,
    read: Read,
}

impl PlantStepper {
    /// The game goes on from `world` as it is (its time is the first step).
    pub fn new(world: World, control_rate_hz: f64, lockstep: bool) -> Self {
        let last_sp = TrajectorySetpoint::hold(0.0, world.drone.pos);
        let clock = StepClock::new(control_rate_hz).starting_at(world.t_ns);
        PlantStepper { world, clock, dt: 1.0 / control_rate_hz, lockstep, truth_period: 1, pending: StepJoin::default(), last_sp, gate: convert::FrameGate::default(), emulated: None, home_amsl: 0.0, after_game_s: 0.0, last_target_ns: -1, mav_streams: crate::mavlink::Streams::default(), mav_acks: Vec::new(), px4_system_id: 1, boot_ns: 0, px4_synct: true, link_down: None, link_was_down: false, out: PlantOutput::default(), read: Read { clock: true, odometry: true, truth: true, score: true } }
    }

    /// Writes the ground truth only every `period` steps (from the first): for a set in
    /// which only the sensor reads it.
    pub fn with_truth_every(mut self, period: u64) -> Self {
        self.truth_period = period.max(1);
        self
    }

    /// A new game as the node's parameters set it up.
    pub fn from_params(p: &PlantNodeParams) -> Result<Self, RulesLoadError> {
        Ok(PlantStepper::for_world(p, World::new(p.rules()?, p.seed)))
    }

    /// The plant the node's parameters make of `world` (its vehicle model, interface and
    /// faults from them; the world's rules, seed and state as given).
    pub fn for_world(p: &PlantNodeParams, world: World) -> Self {
        let world = world.with_vehicle(p.vehicle_model.instantiate(&p.quadrotor, p.seed));
        let mut s = PlantStepper::new(world, p.control.control_rate_hz, p.lockstep);
        let stack = match p.interface {
            PlantInterface::Direct => None,
            PlantInterface::Px4 => Some((Firmware::Px4, p.px4.clone())),
            PlantInterface::Mavlink => Some((Firmware::Ardupilot, p.ardupilot.clone())),
        };
        s.emulated = stack.map(|(st, ap)| EmulatedAutopilot::new(st, ap, p.arena_pose.clone(), &s.world, p.lockstep));
        s.px4_system_id = p.px4_system_id;
        // An autopilot's clock reads above 0 by the time it answers anything (a TIMESYNC
        // answer of 0 would read as a request): one booted "at the game's start" is 1 ms old.
        s.boot_ns = if p.autopilot_boot_s >= 0.0 { ((p.autopilot_boot_s * 1e9).round() as i64).max(1_000_000) } else { drawn_boot_ns(p.seed) };
        s.px4_synct = p.px4_synct;
        s.home_amsl = p.home_amsl;
        s.link_down = (p.link_down_at_s >= 0.0).then_some((p.link_down_at_s, p.link_down_at_s + p.link_down_s));
        s.after_game_s = p.after_game_s;
        s
    }

    /// Interface px4/mavlink: whether the emulated stack's vehicle is armed.
    pub fn vehicle_armed(&self) -> Option<bool> {
        self.emulated.as_ref().map(|st| st.autopilot.armed)
    }

    /// Fault injection: whether the flight stack's input link is down now (what arrives is lost).
    fn link_is_down(&mut self) -> bool {
        let t = self.world.t;
        let down = self.link_down.is_some_and(|(a, b)| (a..b).contains(&t));
        if down != self.link_was_down {
            self.link_was_down = down;
            if down {
                log::warn!("fault injection: the flight stack's input link is down at t = {t:.2} s");
            } else {
                log::warn!("fault injection: the flight stack's input link is back at t = {t:.2} s");
            }
        }
        down
    }

    /// An incoming PX4 stamp (us) as PX4's uXRCE-DDS client rewrites it, on the game clock
    /// (ns): 0 is "now"; otherwise min(s - offset, now) on PX4's clock, the offset (agent -
    /// PX4) its time sync's, 0 without UXRCE_DDS_SYNCT (the PX4 message template,
    /// ucdr_deserialize). A stamp on the wrong clock is misread as PX4 would misread it.
    fn px4_in_ns(&self, us: u64) -> i64 {
        let now = self.world.t_ns + self.boot_ns;
        let agent_minus_px4 = if self.px4_synct { -self.boot_ns } else { 0 };
        let on_px4 = if us == 0 { now } else { crate::px4::micros_to_nanos(us).saturating_sub(agent_minus_px4).min(now) };
        on_px4 - self.boot_ns
    }

    /// Game time as the stamp PX4 sends: its clock, mapped to the agent's with
    /// UXRCE_DDS_SYNCT (the game's, ours), its boot clock without.
    fn px4_out_t(&self, t: f64) -> f64 {
        if self.px4_synct {
            t
        } else {
            t + self.boot_ns as f64 * 1e-9
        }
    }

    /// PX4's `/fmu/out/timesync_status` (published with UXRCE_DDS_SYNCT): the offset PX4 -
    /// agent, us, as observed and estimated (Timesync.cpp); the emulated link has no delay.
    pub fn px4_timesync(&self) -> Option<px4::TimesyncStatus> {
        (self.emulated.is_some() && self.px4_synct).then(|| {
            let offset_us = self.boot_ns / 1000;
            px4::TimesyncStatus { timestamp: crate::px4::micros(self.world.t), source_protocol: px4::TimesyncStatus::SOURCE_PROTOCOL_DDS, remote_timestamp: crate::px4::micros(self.world.t), observed_offset: offset_us, estimated_offset: offset_us, round_trip_time: 0 }
        })
    }

    /// PX4's `/fmu/in/trajectory_setpoint`.
    pub fn px4_setpoint(&mut self, m: &px4::TrajectorySetpoint) -> Result<(), BadInput> {
        if self.link_is_down() {
            return Ok(());
        }
        let stamp = self.px4_in_ns(m.timestamp);
        let Some(st) = self.emulated.as_mut() else { return Ok(()) };
        let mut sp = crate::px4::setpoint_from(&st.pose, m).map_err(|e| (topics::FMU_TRAJECTORY_SETPOINT.name, e.to_string()))?;
        sp.t = stamp as f64 * 1e-9;
        st.target(stamp, sp, &self.world);
        Ok(())
    }

    /// PX4's `/fmu/in/offboard_control_mode`.
    pub fn px4_offboard(&mut self, m: &px4::OffboardControlMode) {
        if self.link_is_down() {
            return;
        }
        let stamp = self.px4_in_ns(m.timestamp);
        let controls = m.position || m.velocity || m.acceleration || m.attitude || m.body_rate || m.thrust_and_torque || m.direct_actuator;
        if let Some(st) = self.emulated.as_mut() {
            st.heartbeat(stamp, controls, &self.world);
        }
    }

    /// PX4's `/fmu/in/vehicle_command`; the answer comes out of `px4_acks`.
    pub fn px4_command(&mut self, m: &px4::VehicleCommand) {
        if self.link_is_down() {
            return;
        }
        if !crate::px4::for_this_vehicle(m, self.px4_system_id) {
            return;
        }
        let home = self.home_amsl;
        let stamp = self.px4_in_ns(m.timestamp);
        let Some(st) = self.emulated.as_mut() else { return };
        match crate::px4::command_from(m, home) {
            Ok(cmd) => st.command(stamp, cmd, Asker::Px4(m.clone()), &self.world),
            Err(_) => st.refuse(Asker::Px4(m.clone()), sim_plant::Refusal::Unsupported(m.command)),
        }
    }

    /// PX4's `/fmu/out/vehicle_command_ack`s for the commands answered since the last call.
    pub fn px4_acks(&mut self) -> Vec<px4::VehicleCommandAck> {
        let t = self.px4_out_t(self.world.t);
        let Some(st) = self.emulated.as_mut() else { return Vec::new() };
        st.answers()
            .into_iter()
            .filter_map(|(asker, r)| match asker {
                Asker::Px4(m) => {
                    if let Err(why) = &r {
                        log::warn!("emulated PX4 refused command {}: {why}", m.command);
                    }
                    Some(crate::px4::command_ack(t, &m, crate::px4::ack_result(&r)))
                }
                Asker::Mavlink { .. } => None,
            })
            .collect()
    }

    /// MAVLink `SET_POSITION_TARGET_LOCAL_NED` (a target ArduPilot would not take is
    /// refused, named, and the vehicle keeps its last one).
    pub fn mavlink_target(&mut self, m: &crate::mavlink::MavTarget) -> Result<(), BadInput> {
        if self.link_is_down() {
            return Ok(());
        }
        let stamp = self.mavlink_stamp_ns(m.time_boot_ms);
        let Some(st) = self.emulated.as_mut() else { return Ok(()) };
        let mut sp = crate::mavlink::target_from(&st.pose, m).map_err(|e| ("mavlink SET_POSITION_TARGET_LOCAL_NED", e))?;
        sp.t = stamp as f64 * 1e-9;
        self.last_target_ns = self.last_target_ns.max(stamp);
        st.target(stamp, sp, &self.world);
        Ok(())
    }

    /// A `time_boot_ms` of the emulated autopilot's clock as game time, ns.
    pub fn mavlink_stamp_ns(&self, time_boot_ms: u32) -> i64 {
        i64::from(time_boot_ms) * 1_000_000 - self.boot_ns
    }

    /// The emulated ArduPilot's answer to a TIMESYNC request, at once (its clock now).
    pub fn mavlink_timesync(&mut self, m: &crate::mavlink::TIMESYNC_DATA) -> Option<crate::mavlink::MavMessage> {
        if self.link_is_down() || self.emulated.is_none() {
            return None;
        }
        crate::mavlink::timesync_answer(m, self.world.t_ns + self.boot_ns).map(crate::mavlink::MavMessage::TIMESYNC)
    }

    /// MAVLink `COMMAND_LONG` from `system`/`component`; answered by `mavlink_acks`. It
    /// carries no time: lockstep dates it by the last target, which the bridge sent before it.
    pub fn mavlink_command(&mut self, m: &crate::mavlink::MavCommand, system: u8, component: u8) {
        if self.link_is_down() {
            return;
        }
        let stamp = self.last_target_ns;
        let Some(st) = self.emulated.as_mut() else { return };
        let asker = Asker::Mavlink { command: m.command, system, component };
        if m.command == crate::mavlink::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL {
            let result = self.mav_streams.set_interval(m.param1, m.param2, m.param3, self.world.t_ns);
            self.mav_acks.push(crate::mavlink::MavMessage::COMMAND_ACK(crate::mavlink::COMMAND_ACK_DATA { command: m.command, result }));
            return;
        }
        match crate::mavlink::command_from(m) {
            Ok(cmd) => st.command(stamp, cmd, asker, &self.world),
            Err(_) => st.refuse(asker, sim_plant::Refusal::Unsupported(m.command as u32)),
        }
    }

    /// MAVLink `COMMAND_ACK`s for the commands answered since the last call.
    pub fn mavlink_acks(&mut self) -> Vec<crate::mavlink::MavMessage> {
        let Some(st) = self.emulated.as_mut() else { return Vec::new() };
        std::mem::take(&mut self.mav_acks)
            .into_iter()
            .chain(st.answers().into_iter().filter_map(|(asker, r)| match asker {
                Asker::Mavlink { command: cmd, .. } => {
                    if let Err(why) = &r {
                        log::warn!("emulated ArduPilot refused {cmd:?}: {why}");
                    }
                    Some(crate::mavlink::MavMessage::COMMAND_ACK(crate::mavlink::ack(cmd, &r)))
                }
                Asker::Px4(_) => None,
            }))
            .collect()
    }

    /// What the autopilot sends at this step: with `heartbeat` (1 Hz) its `HEARTBEAT`, and
    /// the streams it was asked for that are due ([`crate::mavlink::Streams`]: nothing
    /// unrequested, as ArduCopter with its default stream rates).
    pub fn mavlink_outputs(&mut self, heartbeat: bool) -> Vec<crate::mavlink::MavMessage> {
        use crate::mavlink::{ids, MavMessage as M};
        let t_ns = self.world.t_ns;
        let Some(st) = self.emulated.as_ref() else { return Vec::new() };
        let (lp, att) = crate::mavlink::vehicle_state(&st.pose, &self.world.drone.state(self.world.t), self.world.drone_attitude().as_ref(), self.boot_ns);
        let mut out = Vec::new();
        if heartbeat {
            out.push(M::HEARTBEAT(crate::mavlink::heartbeat(&st.autopilot)));
        }
        for id in self.mav_streams.due(t_ns) {
            out.push(match id {
                ids::SYS_STATUS => M::SYS_STATUS(crate::mavlink::sys_status(&st.autopilot)),
                ids::ATTITUDE => M::ATTITUDE(crate::mavlink::attitude_euler(&att)),
                ids::ATTITUDE_QUATERNION => M::ATTITUDE_QUATERNION(att.clone()),
                ids::LOCAL_POSITION_NED => M::LOCAL_POSITION_NED(lp.clone()),
                _ => M::EXTENDED_SYS_STATE(crate::mavlink::extended_sys_state(&st.autopilot)),
            });
        }
        out
    }

    /// MAVLink `REQUEST_DATA_STREAM` (ArduPilot's stream groups).
    #[allow(deprecated)]
    pub fn mavlink_request_stream(&mut self, m: &crate::mavlink::MavStreamRequest) {
        if !self.link_is_down() {
            self.mav_streams.request_stream(m, self.world.t_ns);
        }
    }

    /// PX4's `/fmu/out/vehicle_odometry`, `/fmu/out/vehicle_status`,
    /// `/fmu/out/battery_status` and `/fmu/out/vehicle_land_detected` of the current step.
    pub fn px4_outputs(&self) -> Option<(px4::VehicleOdometry, px4::VehicleStatus, px4::BatteryStatus, px4::VehicleLandDetected)> {
        let st = self.emulated.as_ref()?;
        let mut state = self.world.drone.state(self.world.t);
        let t = self.px4_out_t(self.world.t);
        state.t = t;
        Some((crate::px4::vehicle_odometry(&st.pose, &state, self.world.drone_attitude().as_ref()), crate::px4::vehicle_status(t, &st.autopilot, self.px4_system_id), crate::px4::battery_status(t, &st.autopilot), crate::px4::land_detected(t, &st.autopilot)))
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    /// The stamp of the current step, ns.
    pub fn t_ns(&self) -> i64 {
        self.world.t_ns
    }

    /// The game is over and, with a flight stack, its vehicle disarmed (or `after_game_s`
    /// has passed).
    pub fn finished(&self) -> bool {
        let w = &self.world;
        w.finished() && self.emulated.as_ref().is_none_or(|st| !st.autopilot.armed || w.t >= w.rules.arena.duration + self.after_game_s)
    }

    /// `/drone/odom` of the current step.
    pub fn odometry(&self) -> Odometry {
        let s = self.world.drone.state(self.world.t);
        match self.world.drone_attitude() {
            Some(b) => convert::odometry_msg_with_attitude(&s, &b.attitude, &b.rates),
            None => convert::odometry_msg(&s),
        }
    }

    /// `/clock` of the current step.
    pub fn clock(&self) -> Clock {
        Clock { clock: convert::time_of(self.world.t) }
    }

    /// `/sim/ground_truth` of the current step.
    pub fn truth(&self) -> sm::ArenaState {
        let mut m = convert::arena_msg(&self.world.truth());
        // The rigid body's full attitude (a camera's footprint tilts with it); the point's
        // is level at its yaw, as arena_msg writes it.
        if let Some(b) = self.world.drone_attitude() {
            m.drone_orientation = convert::quaternion_msg(&b.attitude);
        }
        m
    }

    /// `/sim/score` of the current step.
    pub fn score(&self) -> sm::GameScore {
        let s = self.world.score();
        sm::GameScore {
            header: convert::header(self.world.t),
            herded: s.herded as u8,
            lost: s.lost as u8,
            stalled: s.stalled as u8,
            collisions: s.collisions,
            driven_distance: s.driven_distance,
            finished: self.world.finished(),
        }
    }

    /// Takes a setpoint (in `map`; another frame is refused, reported once): lockstep keeps
    /// it for its step, free-running keeps the latest.
    pub fn setpoint(&mut self, m: &sm::TrajectorySetpoint) -> Result<(), Option<BadInput>> {
        self.gate.admit(topics::SETPOINT.name, "shepherd_msgs/TrajectorySetpoint", "header.frame_id", &m.header.frame_id, &[convert::FRAME])?;
        let sp = convert::setpoint_from(m).map_err(|e| Some((topics::SETPOINT.name, e.to_string())))?;
        if self.lockstep {
            self.pending.offer(m.header.stamp.to_nanos(), sp);
        } else {
            self.last_sp = sp;
        }
        Ok(())
    }

    /// Writes the current step's outputs (those something reads) for the host to take.
    pub fn emit(&mut self) {
        if self.read.clock {
            self.out.clock.push(self.clock());
        }
        if self.read.odometry {
            self.out.odometry.push(self.odometry());
        }
        if self.read.truth && self.clock.index(self.world.t_ns).is_multiple_of(self.truth_period) {
            self.out.truth.push(self.truth());
        }
        if self.read.score {
            self.out.score.push(self.score());
        }
    }

    /// Lockstep: whether the setpoint of the current step is in.
    pub fn has_setpoint(&self) -> bool {
        match &self.emulated {
            Some(st) => st.has_step(self.world.t_ns),
            None => self.pending.has(self.world.t_ns),
        }
    }

    /// Advances the world one control step (lockstep: with the current step's setpoint,
    /// or the last one when it never came).
    /// Returns what happened during the step.
    pub fn advance(&mut self) -> &[GameEvent] {
        if let Some(st) = self.emulated.as_mut() {
            let n = self.world.events().len();
            st.fly(&mut self.world, self.dt);
            return &self.world.events()[n..];
        }
        if let Some(sp) = self.pending.take_step(self.world.t_ns) {
            self.last_sp = sp;
        }
        let n = self.world.events().len();
        self.world.step(&self.last_sp, self.dt);
        &self.world.events()[n..]
    }
}

/// The plant with a direct interface (`/planner/setpoint` in, `/drone/odom` out), as the
/// in-process node set wires it. Its host drives the steps: [`PlantStepper::emit`], the
/// wiring settles, then [`PlantStepper::advance`].
impl Stepper for PlantStepper {
    fn ports(p: &mut Ports<Self>) {
        p.input(&topics::SETPOINT, |s, m| {
            if let Err(Some(bad)) = s.setpoint(m) {
                s.out.bad.push(bad);
            }
        })
        .output(&topics::CLOCK, |s| &mut s.out.clock)
        .output(&topics::DRONE_ODOM, |s| &mut s.out.odometry)
        .output(&topics::GROUND_TRUTH, |s| &mut s.out.truth)
        .output(&topics::SCORE, |s| &mut s.out.score);
    }
    fn bad(&mut self) -> &mut Vec<BadInput> {
        &mut self.out.bad
    }
    fn unread(&mut self, topic: &'static str) {
        let r = &mut self.read;
        match topic {
            t if t == topics::CLOCK.name => r.clock = false,
            t if t == topics::DRONE_ODOM.name => r.odometry = false,
            t if t == topics::GROUND_TRUTH.name => r.truth = false,
            t if t == topics::SCORE.name => r.score = false,
            _ => {}
        }
    }
}

/// A boot time drawn from the seed: 5 to 65 s before the game, whole ms (splitmix64 of the
/// seed, so it differs from game to game and repeats with the seed).
fn drawn_boot_ns(seed: u64) -> i64 {
    let mut z = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (5_000 + (z % 60_000) as i64) * 1_000_000
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An emulated PX4 two seconds into the game.
    fn px4_plant(synct: bool, boot_s: f64) -> PlantStepper {
        let p = PlantNodeParams { interface: PlantInterface::Px4, px4_synct: synct, autopilot_boot_s: boot_s, ..PlantNodeParams::default() };
        let mut world = World::new(p.rules().unwrap(), p.seed);
        let hold = TrajectorySetpoint::hold(0.0, world.drone.pos);
        for _ in 0..40 {
            world.step(&hold, 0.05);
        }
        PlantStepper::for_world(&p, world)
    }

    /// PX4's client rewrites an incoming stamp s as min(s - offset, now) on its clock, 0 as
    /// "now" (the PX4 message template's ucdr_deserialize); the offset is agent - PX4 with
    /// UXRCE_DDS_SYNCT, 0 without. PX4 booted 30 s before the game here.
    #[test]
    fn px4_reads_incoming_stamps_as_its_uxrce_dds_client_does() {
        let p = px4_plant(true, 30.0);
        let now = p.t_ns();
        assert!(now > 1_000_000_000);
        assert_eq!(p.px4_in_ns(0), now, "0: stamped on arrival");
        assert_eq!(p.px4_in_ns(1_000_000), 1_000_000_000, "a stamp on our clock, mapped by the time sync");
        assert_eq!(p.px4_in_ns(u64::MAX / 2), now, "a future stamp is taken as now");
        // Without UXRCE_DDS_SYNCT a stamp on our clock is read as PX4's own: 30 s stale.
        let q = px4_plant(false, 30.0);
        assert_eq!(q.px4_in_ns(1_000_000), 1_000_000_000 - 30_000_000_000);
    }

    /// What PX4 sends is on the agent's clock with UXRCE_DDS_SYNCT (and timesync_status says
    /// PX4 runs 30 s ahead), on its boot clock without (and no timesync_status).
    #[test]
    fn px4_stamps_what_it_sends_by_uxrce_dds_synct() {
        let p = px4_plant(true, 30.0);
        let (odom, status, ..) = p.px4_outputs().unwrap();
        assert_eq!((odom.timestamp_sample, status.timestamp), (2_000_000, 2_000_000));
        assert_eq!(p.px4_timesync().unwrap().estimated_offset, 30_000_000);
        let q = px4_plant(false, 30.0);
        let (odom, status, ..) = q.px4_outputs().unwrap();
        assert_eq!((odom.timestamp_sample, status.timestamp), (32_000_000, 32_000_000));
        assert!(q.px4_timesync().is_none());
    }

    /// A drawn boot time repeats with the seed, differs between seeds, and lies 5 to 65 s
    /// before the game in whole ms.
    #[test]
    fn the_drawn_boot_time_is_seeded() {
        let all: Vec<i64> = (1..50).map(drawn_boot_ns).collect();
        assert_eq!(drawn_boot_ns(7), drawn_boot_ns(7));
        assert!(all.iter().all(|b| (5_000_000_000..65_000_000_000).contains(b) && b % 1_000_000 == 0), "{all:?}");
        let distinct: std::collections::BTreeSet<_> = all.iter().collect();
        assert!(distinct.len() > 40, "{distinct:?}");
    }
}
