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
        /// PX4 release on the other side: v1.16 (vehicle_status_v1) or v1.15 (vehicle_status).
        pub px4_version: Px4Version = Px4Version::V1_16,
        /// Where the arena's map frame lies in PX4's local NED frame.
        pub arena_pose: ArenaPose = ArenaPose::default(),
        /// TF name of PX4's local NED frame (child of map on /tf_static).
        pub ned_frame: String = "px4_local_ned".into(),
        /// Free-running: supervisor ticks and the offboard stream, Hz (PX4 needs > 2 Hz).
        pub offboard_rate_hz: f64 = 20.0,
        /// Below this height over the floor and slow: landed, m.
        pub landed_height: f64 = 0.1,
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
        in_ranges(&[("offboard_rate_hz", self.offboard_rate_hz, 2.5, 1000.0), ("landed_height", self.landed_height, 0.0, 1.0), ("supervisor.hold_s", self.supervisor.hold_s, 0.0, MAX_SECONDS)])?;
        self.arena_pose.validate()?;
        self.supervisor.validate()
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
}

impl Px4Bridge {
    pub fn from_params(p: &Px4BridgeNodeParams) -> Result<Px4Bridge, RulesLoadError> {
        let rules = p.rules()?;
        let limits = GameLimits { arena_size: rules.arena.size, duration: rules.arena.duration };
        Ok(Px4Bridge { link: VehicleLink::new(p.supervisor.clone(), limits, p.lockstep, p.landed_height), pose: p.arena_pose.clone(), last_setpoint: None })
    }

    /// `/drone/odom` from PX4's odometry (and the supervisor learns where the vehicle is).
    pub fn odometry(&mut self, m: &px4::VehicleOdometry) -> Result<Odometry, BadInput> {
        let o = conv::odometry_from(&self.pose, m).map_err(|e| (topics::FMU_VEHICLE_ODOMETRY.name, e.to_string()))?;
        let s = convert::drone_from_odometry(&o).map_err(|e| (topics::FMU_VEHICLE_ODOMETRY.name, e.to_string()))?;
        self.link.drone(s);
        Ok(o)
    }

    /// PX4's status, received at `now` (lockstep: its stamp counts).
    pub fn status(&mut self, m: &px4::VehicleStatus, now: f64) {
        let t = if self.link.lockstep() { conv::seconds_of(m.timestamp) } else { now };
        self.link.vehicle(t, conv::view_from(m, t, false), None);
    }

    /// The wire form of a supervisor tick at `t`. The offboard stream goes with every tick.
    pub fn wire(&mut self, t: f64, out: &Outputs) -> Px4Out {
        let commands = out.commands.iter().map(|c: &StackCommand| conv::vehicle_command(t, *c)).collect();
        let setpoint = out.setpoint.as_ref().map(|sp| conv::trajectory_setpoint(&self.pose, sp));
        if setpoint.is_some() {
            self.last_setpoint.clone_from(&setpoint);
        }
        let offboard_mode = Some(conv::offboard_control_mode(t, self.last_setpoint.as_ref()));
        Px4Out { commands, setpoint, offboard_mode }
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
