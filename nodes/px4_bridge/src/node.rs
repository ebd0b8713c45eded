//! The `px4_bridge` node: the node set's side of PX4 over uXRCE-DDS. `/planner/setpoint`
//! (map, ENU) becomes `/fmu/in/trajectory_setpoint` (NED, float32, microseconds, NaN where
//! not controlled) with `/fmu/in/offboard_control_mode` streamed beside it from start-up to
//! the end; `/fmu/out/vehicle_odometry` (NED/FRD) becomes `/drone/odom` (ENU/FLU, body
//! twist); `/fmu/out/vehicle_status(_v1)` feeds the vehicle supervisor, whose commands go
//! out on `/fmu/in/vehicle_command` and whose state on `/supervisor/status`. `map` -> the
//! local NED frame goes on `/tf_static` from the configured arena pose.

use node_kit::frames::ArenaPose;
use flight_supervisor::{GameLimits, Outputs, StackCommand, SupervisorParams};
use node_runtime::node_parameters;
use node_runtime::params::{in_ranges, MAX_SECONDS};
use shepherd_msgs::nav_msgs::msg::Odometry;
use shepherd_msgs::px4_msgs::msg as px4;

use flight_bridge::host::BridgeInput;
use flight_bridge::VehicleLink;
use node_kit::lockstep::BadInput;
use crate::wire::{self as conv, Px4Version};
use node_kit::rules::{GameParams, GameRules, RulesLoadError};
use node_kit::{convert, topics};

node_parameters! {
    /// Parameters of the px4_bridge node.
    pub struct Px4BridgeNodeParams {
        #[common] pub game: GameParams,
        /// Tick the supervisor on each planner setpoint, at its stamp, in step with the plant.
        pub lockstep: bool = false,
        /// PX4 release on the other side (its topic names and layouts): v1.15, v1.16, v1.17 or v1.18.
        pub px4_version: Px4Version = Px4Version::V1_16,
        /// Where the arena's map frame lies in PX4's local NED frame.
        pub arena_pose: ArenaPose = ArenaPose::default(),
        /// TF name of PX4's local NED frame (child of map on /tf_static).
        pub ned_frame: String = "px4_local_ned".into(),
        /// Free-running: supervisor ticks and the offboard stream, Hz (PX4 needs > 2 Hz).
        pub offboard_rate_hz: f64 = 20.0,
        /// Below this height over the floor and slow: landed, m.
        pub landed_height: f64 = 0.1,
        /// PX4's MAV_SYS_ID, which commands are addressed to (0: the `system_id` its
        /// vehicle_status reports; PX4 ignores a command for another system, and SITL
        /// instance N is system N + 1).
        pub target_system: u8 = 0,
        /// PX4's component (0: the `component_id` of its vehicle_status).
        pub target_component: u8 = 0,
        /// The clock of PX4's stamps: agent (UXRCE_DDS_SYNCT on, PX4's default: its client
        /// maps them to the agent's clock, ours, and reports the offset on
        /// /fmu/out/timesync_status) or boot (UXRCE_DDS_SYNCT off: PX4's boot clock; the
        /// bridge maps it by the smallest arrival - stamp of the last `boot_window`
        /// odometry samples; free-running only).
        pub px4_clock: Px4Clock = Px4Clock::Agent,
        /// px4_clock boot: odometry samples the offset is measured over.
        pub boot_window: u32 = 64,
        /// Set true while running to land the vehicle now (and disarm it on the ground), e.g.
        /// `ros2 param set /px4_bridge land true`.
        pub land: bool = false,
        /// The vehicle supervisor.
        pub supervisor: SupervisorParams = SupervisorParams::default(),
    }
}

node_kit::game_rules!(Px4BridgeNodeParams);

impl node_runtime::NodeParameters for Px4BridgeNodeParams {
    fn validate(&self) -> Result<(), String> {
        in_ranges(&[("offboard_rate_hz", self.offboard_rate_hz, 2.5, 1000.0), ("landed_height", self.landed_height, 0.0, 1.0), ("supervisor.hold_s", self.supervisor.hold_s, 0.0, MAX_SECONDS), ("boot_window", f64::from(self.boot_window), 1.0, 100_000.0)])?;
        if self.lockstep && self.px4_clock == Px4Clock::Boot {
            return Err("px4_clock boot (PX4 without UXRCE_DDS_SYNCT) is measured from arrival times, which lockstep's game clock cannot give: use px4_clock agent with lockstep".into());
        }
        self.arena_pose.validate()?;
        self.supervisor.validate()
    }
}

/// The clock PX4's stamps are on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Px4Clock {
    Agent,
    Boot,
}

/// PX4's boot clock on ours, measured: each sample's arrival minus its stamp is the offset
/// plus the sample's delay, so the smallest over a window is the offset plus the least
/// delay (no TIMESYNC exchange is available without UXRCE_DDS_SYNCT).
#[derive(Clone, Debug)]
pub struct ArrivalClock {
    window: usize,
    samples: std::collections::VecDeque<i64>,
}

impl ArrivalClock {
    pub fn new(window: usize) -> ArrivalClock {
        ArrivalClock { window: window.max(1), samples: std::collections::VecDeque::new() }
    }

    /// A sample stamped `stamp_us` on PX4's clock, received at our `now_us`; its stamp on ours.
    pub fn map(&mut self, stamp_us: u64, now_us: i64) -> u64 {
        if self.samples.len() == self.window {
            self.samples.pop_front();
        }
        let stamp = i64::try_from(stamp_us).unwrap_or(i64::MAX);
        self.samples.push_back(now_us.saturating_sub(stamp));
        let offset = self.samples.iter().copied().min().unwrap_or(0);
        u64::try_from(stamp.saturating_add(offset)).unwrap_or(0)
    }
}

/// What a tick sends to PX4.
#[derive(Default)]
pub struct Px4Out {
    pub commands: Vec<px4::VehicleCommand>,
    pub setpoint: Option<px4::TrajectorySetpoint>,
    pub offboard_mode: Option<px4::OffboardControlMode>,
}

/// The bridge: the vehicle link and PX4's wire.
pub struct Px4Bridge {
    pub link: VehicleLink,
    pose: ArenaPose,
    last_setpoint: Option<px4::TrajectorySetpoint>,
    /// The ids set (0: from the vehicle's status), and those in use.
    want_target: (u8, u8),
    target: Option<(u8, u8)>,
    /// px4_clock boot: PX4's boot clock measured on ours.
    boot_clock: Option<ArrivalClock>,
    /// PX4 - agent, us, as /fmu/out/timesync_status last reported it.
    timesync_offset_us: Option<i64>,
}

impl Px4Bridge {
    pub fn from_params(p: &Px4BridgeNodeParams) -> Result<Px4Bridge, RulesLoadError> {
        let rules = p.rules()?;
        let limits = GameLimits { arena_size: rules.arena.size, duration: rules.arena.duration };
        let boot_clock = (p.px4_clock == Px4Clock::Boot).then(|| ArrivalClock::new(p.boot_window as usize));
        Ok(Px4Bridge { link: VehicleLink::new(p.supervisor.clone(), limits, p.lockstep, p.landed_height), pose: p.arena_pose.clone(), last_setpoint: None, want_target: (p.target_system, p.target_component), target: None, boot_clock, timesync_offset_us: None })
    }

    /// `/drone/odom` from PX4's odometry received at `now` (and the supervisor learns where
    /// the vehicle is); on PX4's boot clock (px4_clock boot) its stamps are mapped to ours.
    pub fn odometry(&mut self, m: &px4::VehicleOdometry, now: f64) -> Result<Odometry, BadInput> {
        let mut m = m.clone();
        if let Some(c) = self.boot_clock.as_mut() {
            let now_us = (now * 1e6).round() as i64;
            let sample = if m.timestamp_sample > 0 { m.timestamp_sample } else { m.timestamp };
            let mapped = c.map(sample, now_us);
            m.timestamp = mapped;
            m.timestamp_sample = mapped;
        }
        let o = conv::odometry_from(&self.pose, &m).map_err(|e| (topics::FMU_VEHICLE_ODOMETRY.name, e.to_string()))?;
        let s = convert::drone_from_odometry(&o).map_err(|e| (topics::FMU_VEHICLE_ODOMETRY.name, e.to_string()))?;
        self.link.drone(s);
        Ok(o)
    }

    /// The (system, component) commands go to, once known.
    pub fn target(&self) -> Option<(u8, u8)> {
        self.target
    }

    /// PX4's status, received at `now` (lockstep: its stamp counts). The first gives the
    /// vehicle's ids where they were not set.
    pub fn status(&mut self, m: &px4::VehicleStatus, now: f64) {
        if self.target.is_none() {
            let pick = |set: u8, reported: u8| if set == 0 { reported } else { set };
            let t = (pick(self.want_target.0, m.system_id), pick(self.want_target.1, m.component_id));
            if t != (m.system_id, m.component_id) {
                log::warn!("commands go to system {} component {} (target_system/target_component), but PX4 reports itself as system {} component {}: it will ignore them", t.0, t.1, m.system_id, m.component_id);
            } else {
                log::info!("PX4 is system {}, component {}", t.0, t.1);
            }
            self.target = Some(t);
        }
        let t = if self.link.lockstep() { conv::seconds_of(m.timestamp) } else { now };
        self.link.vehicle(t, conv::view_from(m, t, false), None);
    }

    /// The wire form of a supervisor tick at `t`. The offboard stream goes with every tick.
    pub fn wire(&mut self, t: f64, out: &Outputs) -> Px4Out {
        // No command before PX4's status says whom to address (the supervisor repeats them).
        let commands = match self.target {
            Some(target) => out.commands.iter().map(|c: &StackCommand| conv::vehicle_command(t, *c, target)).collect(),
            None => Vec::new(),
        };
        let setpoint = out.setpoint.as_ref().map(|sp| conv::trajectory_setpoint(&self.pose, sp));
        if setpoint.is_some() {
            self.last_setpoint.clone_from(&setpoint);
        }
        let offboard_mode = Some(conv::offboard_control_mode(t, self.last_setpoint.as_ref()));
        let mut out = Px4Out { commands, setpoint, offboard_mode };
        if !self.link.lockstep() {
            // As px4-ros2-interface-lib sends them: 0, "PX4 stamps on arrival", right on any
            // PX4 clock. Lockstep keeps the step's time (the game's clock, which PX4 with
            // UXRCE_DDS_SYNCT maps to its own): it names the step the plant waits for.
            out.commands.iter_mut().for_each(|c| c.timestamp = 0);
            out.setpoint.iter_mut().for_each(|s| s.timestamp = 0);
            out.offboard_mode.iter_mut().for_each(|m| m.timestamp = 0);
        }
        out
    }
}

impl flight_bridge::Wire for Px4Bridge {
    type Out = Px4Out;
    fn link(&mut self) -> &mut VehicleLink {
        &mut self.link
    }
    fn wire(&mut self, t: f64, out: &Outputs) -> Px4Out {
        Px4Bridge::wire(self, t, out)
    }
}

impl flight_bridge::LandParameter for Px4BridgeNodeParams {
    fn land(&self) -> bool {
        self.land
    }
}

/// What PX4 sends the bridge (`/fmu/out/*`).
pub enum FromPx4 {
    Odometry(px4::VehicleOdometry),
    Status(px4::VehicleStatus),
    Ack(px4::VehicleCommandAck),
    Battery(px4::BatteryStatus),
    LandDetected(px4::VehicleLandDetected),
    Timesync(px4::TimesyncStatus),
}

/// The bridge's writers of PX4's `/fmu/in/*`.
pub struct ToPx4 {
    setpoint: node_runtime::Publisher<px4::TrajectorySetpoint>,
    offboard_mode: node_runtime::Publisher<px4::OffboardControlMode>,
    command: node_runtime::Publisher<px4::VehicleCommand>,
}

impl flight_bridge::host::BridgeNode for Px4Bridge {
    type Params = Px4BridgeNodeParams;
    type FromVehicle = FromPx4;
    type Transport = ToPx4;
    const NAME: &'static str = node_kit::nodes::PX4_BRIDGE.exec;

    fn from_params(p: &Px4BridgeNodeParams) -> anyhow::Result<Self> {
        Ok(Px4Bridge::from_params(p)?)
    }

    /// PX4's topics for its release (`Px4Version`: names and layouts); 1.15's battery has
    /// another layout and is not read.
    fn open(&self, p: &Px4BridgeNodeParams, ros: &mut node_runtime::RosNode, inbox: &mut node_runtime::Inbox<BridgeInput<FromPx4>>) -> anyhow::Result<ToPx4> {
        let to = ToPx4 { setpoint: ros.publisher(&topics::FMU_TRAJECTORY_SETPOINT)?, offboard_mode: ros.publisher(&topics::FMU_OFFBOARD_MODE)?, command: ros.publisher(&topics::FMU_VEHICLE_COMMAND)? };
        let status = |m| BridgeInput::Vehicle(FromPx4::Status(m));
        inbox.subscribe(ros, &topics::FMU_VEHICLE_ODOMETRY, |m| BridgeInput::Vehicle(FromPx4::Odometry(m)))?;
        inbox.subscribe(ros, &topics::FMU_LAND_DETECTED, |m| BridgeInput::Vehicle(FromPx4::LandDetected(m)))?;
        inbox.subscribe(ros, &topics::FMU_TIMESYNC_STATUS, |m| BridgeInput::Vehicle(FromPx4::Timesync(m)))?;
        match p.px4_version {
            Px4Version::V1_15 => inbox.subscribe(ros, &topics::FMU_VEHICLE_STATUS_V0, status)?,
            Px4Version::V1_16 | Px4Version::V1_17 => inbox.subscribe(ros, &topics::FMU_VEHICLE_STATUS, status)?,
            Px4Version::V1_18 => inbox.subscribe(ros, &topics::FMU_VEHICLE_STATUS_V4, move |m| status(conv::status_from_v4(&m)))?,
        }
        match p.px4_version {
            Px4Version::V1_15 => {}
            Px4Version::V1_16 => inbox.subscribe(ros, &topics::FMU_BATTERY_STATUS, |m| BridgeInput::Vehicle(FromPx4::Battery(m)))?,
            Px4Version::V1_17 | Px4Version::V1_18 => inbox.subscribe(ros, &topics::FMU_BATTERY_STATUS_V1, |m| BridgeInput::Vehicle(FromPx4::Battery(conv::battery_from_v1(&m))))?,
        }
        match p.px4_version {
            Px4Version::V1_18 => inbox.subscribe(ros, &topics::FMU_COMMAND_ACK_V1, |m| BridgeInput::Vehicle(FromPx4::Ack(conv::ack_from_v1(&m))))?,
            _ => inbox.subscribe(ros, &topics::FMU_COMMAND_ACK, |m| BridgeInput::Vehicle(FromPx4::Ack(m)))?,
        }
        Ok(to)
    }

    fn send(to: &mut ToPx4, o: Px4Out) {
        for c in o.commands {
            let _ = to.command.publish(c);
        }
        if let Some(sp) = o.setpoint {
            let _ = to.setpoint.publish(sp);
        }
        if let Some(m) = o.offboard_mode {
            let _ = to.offboard_mode.publish(m);
        }
    }

    fn receive(&mut self, m: FromPx4, now: f64) -> Result<Option<Odometry>, BadInput> {
        match m {
            FromPx4::Odometry(m) => return self.odometry(&m, now).map(Some),
            FromPx4::Timesync(m) => {
                if self.timesync_offset_us.is_none() {
                    log::info!("PX4 maps its stamps to ours (UXRCE_DDS_SYNCT): its clock reads {:.3} s ahead of ours", m.estimated_offset as f64 * 1e-6);
                }
                self.timesync_offset_us = Some(m.estimated_offset);
            }
            FromPx4::Status(m) => self.status(&m, now),
            FromPx4::Battery(m) => self.link.battery(conv::battery_from(&m)),
            FromPx4::LandDetected(m) => {
                let t = if self.link.lockstep() { conv::seconds_of(m.timestamp) } else { now };
                self.link.land_detected(t, m.landed);
            }
            FromPx4::Ack(a) => {
                if a.result != px4::VehicleCommandAck::VEHICLE_CMD_RESULT_ACCEPTED && a.result != px4::VehicleCommandAck::VEHICLE_CMD_RESULT_IN_PROGRESS {
                    log::warn!("PX4 refused command {} (result {})", a.command, a.result);
                }
            }
        }
        Ok(None)
    }

    fn lockstep(p: &Px4BridgeNodeParams) -> bool {
        p.lockstep
    }

    fn rate_hz(p: &Px4BridgeNodeParams) -> f64 {
        p.offboard_rate_hz
    }

    fn static_transform(&self, p: &Px4BridgeNodeParams) -> shepherd_msgs::tf2_msgs::msg::TFMessage {
        flight_bridge::ned_static_transform(&p.arena_pose, &p.ned_frame)
    }

    fn describe(&self, p: &Px4BridgeNodeParams) -> String {
        format!("PX4 {:?} bridge; arena origin at NED {:?}, x axis heading {:.1} deg", p.px4_version, p.arena_pose.origin_ned, p.arena_pose.x_heading.to_degrees())
    }

    fn stopped(&self) {
        let state = self.link.supervisor().state();
        if !matches!(state, flight_supervisor::FlightState::Preflight | flight_supervisor::FlightState::Done) {
            log::warn!("shut down while {}: the vehicle is left to PX4's offboard-loss failsafe", state.name());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each sample's arrival minus its stamp is the offset plus its delay: the map takes the
    /// least of the window, so the shortest delay wins and a slow sample moves nothing.
    #[test]
    fn the_boot_clock_is_measured_by_the_least_delay() {
        // PX4's clock reads 40 s ahead of ours. Stamped at its 41 s (our 1 s), arriving 5 ms
        // later: mapped to its arrival.
        let mut c = ArrivalClock::new(3);
        assert_eq!(c.map(41_000_000, 1_005_000), 1_005_000);
        // The next took 1 ms: from now on a stamp maps 1 ms late (the least delay seen).
        assert_eq!(c.map(41_100_000, 1_101_000), 1_101_000);
        assert_eq!(c.map(41_200_000, 1_230_000), 1_201_000, "a 30 ms sample does not move it");
        assert_eq!(c.map(41_300_000, 1_330_000), 1_301_000, "the 1 ms sample is still in the window of 3");
        assert_eq!(c.map(41_400_000, 1_430_000), 1_430_000, "it left: the least delay of the window is 30 ms");
    }
}
