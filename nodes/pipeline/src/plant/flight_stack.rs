//! The plant's flight-stack interface modes: instead of following `/planner/setpoint`
//! itself, the simulated drone flies under an emulated autopilot (`sim_plant::Autopilot`,
//! PX4's or ArduPilot's rules), which takes its setpoints, heartbeats and commands from the
//! flight stack's wire (px4_msgs over DDS, or MAVLink) as a bridge sends them.
//!
//! Lockstep: step k advances once the wire's setpoint for t_k is in (PX4: the trajectory
//! setpoint and the offboard heartbeat stamped t_k; MAVLink: the position target of time
//! t_k). A command stamped t is applied at the first step after t (the bridge sends it a
//! whole step before the next step's setpoint, so it is in by then): the same commands act
//! at the same steps every run. Free-running: everything acts on arrival.

use node_kit::frames::ArenaPose;
use game_model::TrajectorySetpoint;
use serde::{Deserialize, Serialize};
use sim_plant::{Autopilot, AutopilotCommand, AutopilotParams, Refusal, Firmware, World};

use shepherd_msgs::px4_msgs::msg as px4;

use crate::lockstep::StepJoin;

/// What the plant speaks to the node set.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PlantInterface {
    /// `/planner/setpoint` in, `/drone/odom` out: the plant is the vehicle and its autopilot.
    Direct,
    /// PX4's side of uXRCE-DDS (`/fmu/in/*`, `/fmu/out/*`), for `px4_bridge`.
    Px4,
    /// An ArduPilot Copter's side of MAVLink over UDP, for `mavlink_bridge`.
    Mavlink,
}

/// A command's request, kept to answer it in the wire's form.
#[derive(Clone, Debug, PartialEq)]
pub enum Asker {
    Px4(px4::VehicleCommand),
    /// MAVLink: the command and the asking system and component.
    Mavlink { command: mavlink::dialects::common::MavCmd, system: u8, component: u8 },
}

/// The emulated flight stack around the world's drone.
pub struct EmulatedAutopilot {
    pub autopilot: Autopilot,
    pub pose: ArenaPose,
    lockstep: bool,
    /// The wire's setpoints and (PX4) offboard heartbeats by the step they are for.
    targets: StepJoin<TrajectorySetpoint>,
    beats: StepJoin<bool>,
    /// PX4 needs a heartbeat with each lockstep setpoint; MAVLink's target is its own.
    heartbeat_token: bool,
    commands: Vec<(i64, AutopilotCommand, Asker)>,
    answers: Vec<(Asker, Result<(), Refusal>)>,
}

impl EmulatedAutopilot {
    pub fn new(stack: Firmware, params: AutopilotParams, pose: ArenaPose, world: &World, lockstep: bool) -> Self {
        EmulatedAutopilot {
            autopilot: Autopilot::new(stack, params, &world.drone),
            pose,
            lockstep,
            targets: StepJoin::default(),
            beats: StepJoin::default(),
            heartbeat_token: stack == Firmware::Px4,
            commands: Vec::new(),
            answers: Vec::new(),
        }
    }

    /// A setpoint from the wire, stamped `stamp_ns` (in the world frame already).
    pub fn target(&mut self, stamp_ns: i64, sp: TrajectorySetpoint, world: &World) {
        if self.lockstep {
            self.targets.offer(stamp_ns, sp);
        } else {
            self.autopilot.target(world.t, sp);
        }
    }

    /// PX4's offboard heartbeat, stamped `stamp_ns`; `controls`: it sets a control flag.
    pub fn heartbeat(&mut self, stamp_ns: i64, controls: bool, world: &World) {
        if self.lockstep {
            self.beats.offer(stamp_ns, controls);
        } else {
            self.autopilot.heartbeat(world.t, controls);
        }
    }

    /// A command from the wire; its answer comes back from `answers`.
    pub fn command(&mut self, stamp_ns: i64, cmd: AutopilotCommand, asker: Asker, world: &World) {
        if self.lockstep {
            self.commands.push((stamp_ns, cmd, asker));
        } else {
            let r = self.autopilot.command(world.t, cmd, &world.drone);
            self.answers.push((asker, r));
        }
    }

    /// A command the wire could not read, answered at once.
    pub fn refuse(&mut self, asker: Asker, why: Refusal) {
        self.answers.push((asker, Err(why)));
    }

    /// Lockstep: whether the wire's setpoint for the step at `t_ns` is in.
    pub fn has_step(&self, t_ns: i64) -> bool {
        self.targets.has(t_ns) && (!self.heartbeat_token || self.beats.has(t_ns))
    }

    /// The answers to the commands applied so far.
    pub fn answers(&mut self) -> Vec<(Asker, Result<(), Refusal>)> {
        std::mem::take(&mut self.answers)
    }

    /// Flies one control step: lockstep first applies the commands stamped before this
    /// step and the step's heartbeat and setpoint; then the autopilot picks what the drone
    /// flies, the world (or after the game, the drone alone) steps, and the autopilot's land
    /// detector and failsafes look at the result.
    pub fn fly(&mut self, world: &mut World, dt: f64) {
        let t_ns = world.t_ns;
        if self.lockstep {
            let (due, later): (Vec<_>, Vec<_>) = std::mem::take(&mut self.commands).into_iter().partition(|(s, _, _)| *s < t_ns);
            self.commands = later;
            for (_, cmd, asker) in due {
                let r = self.autopilot.command(world.t, cmd, &world.drone);
                self.answers.push((asker, r));
            }
            if let Some(controls) = self.beats.take_step(t_ns) {
                self.autopilot.heartbeat(world.t, controls);
            }
            if let Some(sp) = self.targets.take_step(t_ns) {
                self.autopilot.target(world.t, sp);
            }
        }
        let sp = self.autopilot.control(world.t, &world.drone);
        if world.finished() {
            world.fly_after_game(&sp, dt);
        } else {
            world.step(&sp, dt);
        }
        self.autopilot.update(world.t, &world.drone);
    }
}
