//! The `sim_plant` node: the simulated game world, drone and sensor. Publishes `/clock`,
//! detections, drone odometry, ground truth and the score; follows `/planner/setpoint`.
//!
//! Lockstep: the outputs of step k go out, then the plant advances once the planner's
//! setpoint stamped t_k is in. Free-running: it advances on its own schedule (kept by the
//! executable) with the latest setpoint.

use game_model::{PresetName, TrajectorySetpoint};
use node_runtime::node_parameters;
use node_runtime::params::{in_ranges, MAX_SECONDS};
use shepherd_msgs::nav_msgs::msg::Odometry;
use shepherd_msgs::rosgraph_msgs::msg::Clock;
use shepherd_msgs::shepherd_msgs::msg as sm;
use sim_plant::{GameEvent, Sensor, SensorFrame, SensorParams, World};

use crate::convert;
use crate::lockstep::{BadInput, StepBuffer, StepClock, MAX_RATE_HZ};
use crate::rules::{GameRules, RulesLoadError};
use crate::topics;

node_parameters! {
    /// Parameters of the sim_plant node.
    pub struct PlantParams {
        /// Follow /clock for log stamps (the plant is the clock; normally false).
        pub use_sim_time: bool = false,
        /// Rule preset: paper or iarc.
        pub preset: PresetName = PresetName::Paper,
        /// Rules file (YAML or JSON, as `shepherd rules show` prints) applied over the preset; empty: none.
        pub rules_file: String = String::new(),
        /// Single rule overrides KEY=VALUE (e.g. robots.top_touch_turn=with_reversal), applied after rules_file.
        pub rules_set: Vec<String> = Vec::new(),
        /// Seed of the game (robots' noise, sensor noise).
        pub seed: u64 = 1,
        /// Advance only when the planner's setpoint for the step has arrived.
        pub lockstep: bool = true,
        /// Free-running speed, x real time.
        pub real_time_factor: f64 = 1.0,
        /// Control steps per second (must match the planner's).
        pub control_rate_hz: f64 = 50.0,
        /// Detection sensor model.
        pub sensor: SensorParams = SensorParams::default(),
        /// Lockstep: re-send a step not answered within this, s (wall clock).
        pub resend_s: f64 = 0.5,
        /// Lockstep: after this long without the step's setpoint, warn and hold the last one, s.
        pub setpoint_timeout_s: f64 = 10.0,
        /// After game over, keep announcing the final score and ground truth this long
        /// (wall time, s), then exit cleanly: the score is latched, so a tool that joins
        /// later still reads it while the plant runs.
        pub linger_s: f64 = 3.0,
    }
}

crate::rules::game_rules!(PlantParams);

impl node_runtime::NodeParameters for PlantParams {
    fn validate(&self) -> Result<(), String> {
        in_ranges(&[
            ("real_time_factor", self.real_time_factor, 1e-3, 1e4),
            ("control_rate_hz", self.control_rate_hz, 1.0, MAX_RATE_HZ),
            ("sensor.rate_hz", self.sensor.rate_hz, 0.01, self.control_rate_hz),
            ("sensor.sigma_pos", self.sensor.sigma_pos, 0.0, 10.0),
            ("sensor.sigma_heading", self.sensor.sigma_heading, 0.0, 10.0),
            ("resend_s", self.resend_s, 1e-3, MAX_SECONDS),
            ("setpoint_timeout_s", self.setpoint_timeout_s, 1e-3, MAX_SECONDS),
            ("linger_s", self.linger_s, 0.0, MAX_SECONDS),
        ])
    }
}

/// The plant core (world and sensor) in its node's sequencing.
pub struct PlantStepper {
    world: World,
    sensor: Sensor,
    clock: StepClock,
    sensor_period: u64,
    dt: f64,
    lockstep: bool,
    /// The sensor frame of the current step, if it is a sensor step (drawn once).
    frame: Option<SensorFrame>,
    pending: StepBuffer<TrajectorySetpoint>,
    last_sp: TrajectorySetpoint,
    /// Setpoint frames refused so far (each reported once).
    gate: convert::FrameGate,
}

impl PlantStepper {
    /// The game goes on from `world` as it is (its time is the first step).
    pub fn new(world: World, sensor: Sensor, control_rate_hz: f64, lockstep: bool) -> Self {
        let sensor_period = game_model::time::sensor_period_steps(control_rate_hz, sensor.params().rate_hz);
        let last_sp = TrajectorySetpoint::hold(0.0, world.drone.pos);
        let clock = StepClock::new(control_rate_hz).starting_at(world.t_ns);
        let mut s = PlantStepper { world, sensor, clock, sensor_period, dt: 1.0 / control_rate_hz, lockstep, frame: None, pending: StepBuffer::default(), last_sp, gate: convert::FrameGate::default() };
        s.observe();
        s
    }

    /// A new game as the node's parameters set it up.
    pub fn from_params(p: &PlantParams) -> Result<Self, RulesLoadError> {
        Ok(PlantStepper::new(World::new(p.rules()?, p.seed), Sensor::new(p.sensor.clone(), p.seed), p.control_rate_hz, p.lockstep))
    }

    fn observe(&mut self) {
        let step = self.clock.index(self.world.t_ns);
        self.frame = step.is_multiple_of(self.sensor_period).then(|| self.sensor.observe(&self.world));
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    /// The stamp of the current step, ns.
    pub fn t_ns(&self) -> i64 {
        self.world.t_ns
    }

    pub fn finished(&self) -> bool {
        self.world.finished()
    }

    /// `/drone/odom` of the current step.
    pub fn odometry(&self) -> Odometry {
        convert::odometry_msg(&self.world.drone.state(self.world.t))
    }

    /// `/arena/detections` of the current step, on sensor steps.
    pub fn detections(&self) -> Option<sm::Detections> {
        self.frame.as_ref().map(|f| convert::detections_msg(self.world.t, &f.robots, &f.obstacles))
    }

    /// `/clock` of the current step.
    pub fn clock(&self) -> Clock {
        Clock { clock: convert::time_of(self.world.t) }
    }

    /// `/sim/ground_truth` of the current step.
    pub fn truth(&self) -> sm::ArenaState {
        convert::arena_msg(&self.world.truth())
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
            let t_ns = m.header.stamp.to_nanos();
            if t_ns >= self.world.t_ns {
                self.pending.insert(t_ns, sp);
            }
        } else {
            self.last_sp = sp;
        }
        Ok(())
    }

    /// Lockstep: whether the setpoint of the current step is in.
    pub fn has_setpoint(&self) -> bool {
        self.pending.contains(self.world.t_ns)
    }

    /// Advances the world one control step (lockstep: with the current step's setpoint,
    /// or the last one when it never came) and draws the next step's sensor frame.
    /// Returns what happened during the step.
    pub fn advance(&mut self) -> &[GameEvent] {
        if let Some(sp) = self.pending.take(self.world.t_ns) {
            self.last_sp = sp;
        }
        self.pending.drop_through(self.world.t_ns);
        let n = self.world.events().len();
        self.world.step(&self.last_sp, self.dt);
        self.observe();
        &self.world.events()[n..]
    }
}
