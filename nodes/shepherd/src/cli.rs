//! The command line: every subcommand's arguments, and nothing else (the commands' bodies
//! are in their own modules).

use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

use game_model::PresetName;
use policies::{PolicyName, MAX_SAMPLES_PER_CELL};
use node_runtime::params::MAX_SECONDS;

/// A number from the command line: finite and in `[lo, hi]` (NaN, infinities and out-of-range
/// values are usage errors, named by clap with the option).
fn number_in(lo: f64, hi: f64, unit: &'static str) -> impl Fn(&str) -> Result<f64, String> + Clone + Send + Sync + 'static {
    move |s: &str| {
        let v: f64 = s.trim().parse().map_err(|_| format!("'{s}' is not a number"))?;
        if v.is_finite() && v >= lo && v <= hi {
            Ok(v)
        } else {
            Err(format!("must be a finite number of {unit} from {lo} to {hi}"))
        }
    }
}

/// A count from the command line in `[lo, hi]` (what it sizes is allocated up front).
fn count(lo: u64, hi: u64) -> impl clap::builder::TypedValueParser<Value = usize> {
    clap::builder::TypedValueParser::map(clap::value_parser!(u64).range(lo..=hi), |v| v as usize)
}

/// An output file from the command line: absent or a regular file, never a device, FIFO or
/// directory (checked before any work, so nothing is computed for a refused output).
fn output_file(s: &str) -> Result<PathBuf, String> {
    let p = PathBuf::from(s);
    sim_harness::assets::check_output_file(&p).map_err(|e| e.to_string())?;
    Ok(p)
}

/// An output directory from the command line: absent (made) or a directory.
fn output_dir(s: &str) -> Result<PathBuf, String> {
    let p = PathBuf::from(s);
    sim_harness::assets::check_output_dir(&p).map_err(|e| e.to_string())?;
    Ok(p)
}

const MAX_SAMPLES: u64 = MAX_SAMPLES_PER_CELL as u64;

/// Onboard autonomy for IARC Mission 7's shepherd game: the LUT decision and three-phase
/// control scheme of Zhu et al. (IEEE TNNLS 2018), simulated headless in one process.
#[derive(Parser)]
#[command(name = "shepherd", version, propagate_version = true)]
pub struct Cli {
    /// More log output (-v info, -vv debug).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub verbose: u8,
    /// Only errors; no progress bars.
    #[arg(short, long, global = true)]
    pub quiet: bool,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand)]
pub enum Command {
    /// Run 600 s games of the full closed loop (plant, sensor, estimator, decider,
    /// planner) in process, and print each episode's score and a summary.
    Sim(SimArgs),
    /// Build the reward lookup table, or sweep its sample count (paper Fig. 7(c)).
    #[command(subcommand)]
    Lut(LutCommand),
    /// Fit the action-delay predictor by flying the planner and drone model.
    #[command(subcommand)]
    Delay(DelayCommand),
    /// Start the ROS 2 node set of a launch file (each node its own process) and report the
    /// game's score when it ends.
    Launch(LaunchArgs),
    /// Get, set or list a running node's parameters (like `ros2 param`).
    #[command(subcommand)]
    Param(ParamCommand),
    /// Evaluate a recorded game from its bag: score, herd times, decision timeline, the
    /// action-delay predictor's error; offline replays of a decider policy.
    Eval(EvalArgs),
    /// Replay a bag onto the DDS graph, like `ros2 bag play`.
    Play(PlayArgs),
    /// Bag maintenance.
    #[command(subcommand)]
    Bag(BagCommand),
    /// The rule sets: print one complete, as a rules file to start from.
    #[command(subcommand)]
    Rules(RulesCommand),
    /// The experiments of docs/reproduction.md (tables as JSON and Markdown).
    #[command(subcommand)]
    Repro(ReproCommand),
    /// The DQN of Algorithm 1: train one.
    #[command(subcommand)]
    Dqn(DqnCommand),
    /// The rigid-body quadrotor on its own: fly a flight from JSON, serve its on-board
    /// controller over JSON lines, print its airframe (cross-checks with other simulators).
    #[command(subcommand)]
    Vehicle(VehicleCommand),
}

#[derive(Subcommand)]
pub enum VehicleCommand {
    /// Integrate a flight (JSON: h, initial, and rotors or setpoints per step) and print the
    /// states after each step as JSON.
    Fly(VehicleFlyArgs),
    /// Run the on-board controller on JSON lines from stdin ({"h", "state", "setpoint"}),
    /// answering each with {"rotors": [...]}, its integrators carried between lines.
    Serve(VehicleServeArgs),
    /// Print the default airframe (PX4's X500) as an airframe file.
    Airframe,
}

#[derive(Args)]
pub struct VehicleFlyArgs {
    /// The flight, as JSON (`-`: stdin).
    pub flight: PathBuf,
    /// Airframe file (YAML or JSON, the plant's `quadrotor` group); default PX4's X500.
    #[arg(long, value_name = "FILE")]
    pub airframe: Option<PathBuf>,
    /// The rules whose drone limits (speeds, acceleration, ceiling) the controller keeps.
    #[command(flatten)]
    pub rules: RulesArgs,
}

#[derive(Args)]
pub struct VehicleServeArgs {
    /// Airframe file (YAML or JSON, the plant's `quadrotor` group); default PX4's X500.
    #[arg(long, value_name = "FILE")]
    pub airframe: Option<PathBuf>,
    /// The rules whose drone limits (speeds, acceleration, ceiling) the controller keeps.
    #[command(flatten)]
    pub rules: RulesArgs,
}

#[derive(Subcommand)]
pub enum DqnCommand {
    /// Train a Q-network in ideal execution (epsilon-greedy, replay buffer, target network)
    /// and write its weights (safetensors), its learning curve (JSON, CSV, PNG, SVG).
    Train(DqnTrainArgs),
}

#[derive(Args)]
pub struct DqnTrainArgs {
    #[command(flatten)]
    pub common: Common,
    /// Training steps (decisions).
    #[arg(long, default_value_t = 20_000, value_parser = clap::value_parser!(u64).range(1..=100_000_000))]
    pub steps: u64,
    /// Hidden layer widths; the paper's network is 4096,2048,1024,512,256.
    #[arg(long, value_delimiter = ',', default_value = "256,256", value_parser = clap::value_parser!(u64).range(1..=65_536))]
    pub layers: Vec<u64>,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Discount per decision.
    #[arg(long, default_value_t = 0.9, value_parser = number_in(0.0, 0.999, "(a discount)"))]
    pub gamma: f64,
    #[arg(long, default_value_t = 5e-4, value_parser = number_in(1e-7, 0.5, "(a learning rate)"))]
    pub lr: f64,
    /// Steps between evaluations of the greedy policy on the tuning games 901..905.
    #[arg(long, default_value_t = 1_000, value_parser = clap::value_parser!(u64).range(1..=100_000_000))]
    pub eval_every: u64,
    /// Threads of the network's matrix products (1: reproducible bit for bit).
    #[arg(long, default_value_t = 1, value_parser = count(1, 256))]
    pub threads: usize,
    /// Weights file to write (safetensors).
    #[arg(long, value_name = "FILE", value_parser = output_file)]
    pub out: PathBuf,
    /// Where the learning curve goes [default: beside --out].
    #[arg(long, value_name = "DIR", value_parser = output_dir)]
    pub plot: Option<PathBuf>,
}

#[derive(Args, Clone)]
pub struct ReproOpts {
    /// Episodes per configuration; episode k uses seed S + k.
    #[arg(long, default_value_t = 100, value_parser = count(1, 100_000))]
    pub episodes: usize,
    /// Seed of the first episode.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Samples per LUT cell M (paper-lut).
    #[arg(long, default_value_t = 1200, value_parser = count(1, MAX_SAMPLES))]
    pub samples: usize,
    /// Directory for the tables.
    #[arg(long, value_name = "DIR", default_value = "docs/reproduction", value_parser = output_dir)]
    pub out: PathBuf,
    /// DQN weights for dqn rows (readings: the paper preset's; iarc: the firmware's).
    #[arg(long, value_name = "FILE")]
    pub dqn: Option<PathBuf>,
}

#[derive(Subcommand)]
pub enum ReproCommand {
    /// The paper preset's readings (edge rule x turning robot x top-touch direction) for
    /// paper-lut under both executions; each smaller reading one at a time; every policy.
    Readings(ReproOpts),
    /// When in the reversal period paper-lut's head touches take effect (Sec. VII-B's
    /// "double U-turn").
    Uturn(ReproOpts),
    /// The closed loop against ideal execution under the iarc rules (issue 17): the four
    /// changes (the estimator taking the drone's actions at once, each robot's own reversal
    /// phase, the head block's contact test, the predictor's obstacle feature) each added to
    /// the loop before them and each removed from the loop after, the predictor's plain
    /// quantiles, and the fits' coverage.
    Gap(ReproOpts),
    /// The paper's Fig. 5: cruise time against distance with and without a moving obstacle
    /// robot in the way, beside each vehicle model's refitted predictor bound (eq. 25), for
    /// the point and the quadrotor with the field and the MPPI cruise (iarc rules).
    Cruise {
        /// Scenario pairs (each flown clear and with the obstacle robot) per configuration.
        #[arg(long, default_value_t = 60, value_parser = count(1, 100_000))]
        flights: usize,
        /// Seed of the scenarios (not a scoring seed: geometry only).
        #[arg(long, default_value_t = 500)]
        seed: u64,
        /// Directory for cruise.json, cruise.md and fig5.png/.svg.
        #[arg(long, value_name = "DIR", default_value = "docs/vehicles", value_parser = output_dir)]
        out: PathBuf,
    },
    /// Every policy under the iarc rules before and after the firmware v2.2 fixes.
    Iarc {
        #[command(flatten)]
        opts: ReproOpts,
        /// Rules file of the iarc preset as it was before the fixes.
        #[arg(long, value_name = "FILE", default_value = "docs/rules/iarc-before-v2.2.yaml")]
        before: PathBuf,
        /// DQN weights trained for the rules before the fixes (with --dqn: dqn rows).
        #[arg(long, value_name = "FILE")]
        dqn_before: Option<PathBuf>,
    },
}

#[derive(Subcommand)]
pub enum RulesCommand {
    /// Print the complete rules (YAML, or JSON with --json) that the options give, and
    /// which rules differ from the preset.
    Show {
        #[command(flatten)]
        rules: RulesArgs,
        #[arg(long)]
        json: bool,
    },
}

#[derive(Args)]
pub struct ParamOpts {
    /// Request format: fastdds (rmw_fastrtps) or cyclone (rmw_cyclonedds).
    #[arg(long, value_enum, default_value = "fastdds")]
    pub mapping: crate::param::Mapping,
    /// Seconds to wait for the node's reply.
    #[arg(long, default_value_t = 5.0, value_parser = number_in(0.1, MAX_SECONDS, "seconds"))]
    pub timeout: f64,
}

#[derive(Args)]
pub struct EvalArgs {
    /// Bag directory (or its .mcap file).
    pub bag: PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Draw trajectories.{png,svg} and timeline.{png,svg} into DIR.
    #[arg(long, value_name = "DIR", value_parser = output_dir)]
    pub plot: Option<PathBuf>,
    /// Replay the recorded arena states through this decider policy offline and report
    /// where its choices differ from the recorded ones.
    #[arg(long)]
    pub policy: Option<PolicyName>,
    /// LUT file for --policy paper-lut (default: build or take from the cache).
    #[arg(long, value_name = "FILE")]
    pub lut: Option<PathBuf>,
    /// Rules file for the offline replays, instead of the recorded nodes' rules_file.
    #[arg(long = "rules", value_name = "FILE")]
    pub rules_file: Option<PathBuf>,
    /// One rule for the offline replays over the recorded ones, KEY=VALUE (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Replay the recorded inputs (detections, odometry, planner reports) through the
    /// estimator and decider cores with the recorded parameters, and check that they make
    /// exactly the recorded decisions.
    #[arg(long)]
    pub reproduce: bool,
}

#[derive(Args)]
pub struct PlayArgs {
    /// Bag directory (or its .mcap file).
    pub bag: PathBuf,
    /// Playback speed factor.
    #[arg(long, default_value_t = 1.0, value_parser = number_in(1e-3, 1e4, "times the recorded speed"))]
    pub rate: f64,
    /// Publish /clock from the bag's time at HZ (default 40 Hz when given without a value).
    #[arg(long, value_name = "HZ", num_args = 0..=1, default_missing_value = "40", value_parser = number_in(0.01, 1000.0, "Hz"))]
    pub clock: Option<f64>,
    /// Play only these topics.
    #[arg(long, num_args = 1..)]
    pub topics: Vec<String>,
    /// Start this many seconds into the bag.
    #[arg(long, default_value_t = 0.0, value_name = "S", value_parser = number_in(0.0, MAX_SECONDS, "seconds"))]
    pub start_offset: f64,
    /// Play only this many seconds of the bag (from the start offset).
    #[arg(long, value_name = "S", value_parser = number_in(1e-3, MAX_SECONDS, "seconds"))]
    pub duration: Option<f64>,
    /// Play again from the start when done (until Ctrl-C).
    #[arg(long = "loop")]
    pub loop_: bool,
    /// Wait this long for subscribers to match before playing, s.
    #[arg(long, default_value_t = 1.0, value_name = "S", value_parser = number_in(0.0, 3600.0, "seconds"))]
    pub wait_for_subscribers: f64,
}

#[derive(Subcommand)]
pub enum BagCommand {
    /// Rebuild a bag whose recorder was killed (or whose file is damaged): every readable
    /// message goes into a complete MCAP file with a new metadata.yaml.
    Recover { bag: PathBuf },
    /// Topics, counts, time span and damage of a bag.
    Info { bag: PathBuf },
    /// Benchmark the recorder: its storage path against a bare mcap writer, and a
    /// bag_recorder process over DDS at rising message rates (run it in a network namespace).
    Bench(BagBenchArgs),
}

#[derive(Args)]
pub struct BagBenchArgs {
    /// Messages for the storage comparison.
    #[arg(long, default_value_t = 500_000, value_parser = count(1, 10_000_000))]
    pub messages: usize,
    /// Bytes per message (serialized, with the 4-byte CDR header).
    #[arg(long, default_value_t = 100, value_parser = count(8, 1 << 20))]
    pub size: usize,
    /// Messages per DDS run.
    #[arg(long, default_value_t = 200_000, value_parser = count(1, 10_000_000))]
    pub dds_messages: usize,
    /// Target publish rates for the DDS runs, msg/s.
    #[arg(long, value_delimiter = ',', default_value = "20000,50000,100000,200000,250000,300000", value_parser = number_in(1.0, 1e7, "messages per second"))]
    pub rates: Vec<f64>,
    /// Skip the DDS runs.
    #[arg(long)]
    pub no_dds: bool,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

#[derive(Subcommand)]
pub enum ParamCommand {
    /// Print a parameter's value.
    Get {
        node: String,
        name: String,
        #[command(flatten)]
        opts: ParamOpts,
    },
    /// Set a parameter (VALUE is YAML: 0.5, true, text).
    Set {
        node: String,
        name: String,
        value: String,
        #[command(flatten)]
        opts: ParamOpts,
    },
    /// List a node's parameters.
    List {
        node: String,
        #[command(flatten)]
        opts: ParamOpts,
    },
}

#[derive(Args)]
pub struct LaunchArgs {
    /// Launch file (ROS 2 YAML launch format), e.g. launch_configs/sim.yaml.
    pub file: PathBuf,
    /// Set a launch argument: NAME:=VALUE (repeatable).
    #[arg(long = "arg", value_name = "NAME:=VALUE")]
    pub args: Vec<String>,
    /// Rules file for every game node (its rules_file parameter), over each node's preset.
    #[arg(long = "rules", value_name = "FILE")]
    pub rules_file: Option<PathBuf>,
    /// One rule for every game node (its rules_set parameter), KEY=VALUE (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Print the outcome as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Give up after this many seconds of wall time.
    #[arg(long, value_parser = number_in(1e-3, MAX_SECONDS, "seconds"))]
    pub timeout: Option<f64>,
    /// Forward only warnings and errors from the nodes.
    #[arg(long)]
    pub quiet_nodes: bool,
    /// Do not record the game.
    #[arg(long)]
    pub no_record: bool,
    /// Where recorded bags go.
    #[arg(long, value_name = "DIR", default_value = "bags", value_parser = output_dir)]
    pub bag_dir: PathBuf,
    /// Play this many games back to back, game k with the launch file's `seed` argument
    /// plus k, each with a fresh node set and a bag of its own; the launcher's own
    /// descriptors and threads, and each node's peak memory, are reported after each.
    #[arg(long, default_value_t = 1, value_parser = count(1, 100_000))]
    pub games: usize,
    /// Record only these topics (default: every topic that appears), e.g. to keep heavy
    /// telemetry off a thin link to a ground recorder.
    #[arg(long, value_name = "TOPIC", num_args = 1..)]
    pub record_topics: Vec<String>,
    /// Sample each node's resident memory, descriptors, sockets and threads this often
    /// (seconds of wall time) and report the samples (a soak's measurements).
    #[arg(long, value_name = "SECONDS", value_parser = number_in(0.1, MAX_SECONDS, "seconds"))]
    pub sample_every: Option<f64>,
}

/// Which rules a game follows: a preset, a rules file over it, single rules over both.
#[derive(Args, Clone)]
pub struct RulesArgs {
    /// Rule preset: `paper` (the paper's simulation) or `iarc` (the ground-robot firmware).
    #[arg(long, default_value = "paper")]
    pub preset: PresetName,
    /// Rules file (YAML or JSON; `shepherd rules show` prints a complete one) applied over
    /// the preset; a top-level `preset:` key in it chooses the preset.
    #[arg(long = "rules", value_name = "FILE")]
    pub rules_file: Option<PathBuf>,
    /// One rule over the preset and the file, e.g. `--set robots.top_touch_turn=random_side`
    /// (repeatable, applied in order).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

impl RulesArgs {
    pub fn file_param(&self) -> String {
        self.rules_file.as_ref().map(|f| f.display().to_string()).unwrap_or_default()
    }
    /// The rules these arguments give.
    pub fn rules(&self) -> Result<game_model::Rules, pipeline::rules::RulesLoadError> {
        pipeline::rules::load(self.preset, &self.file_param(), &self.set)
    }
    /// Whether anything beyond `--preset` was given.
    pub fn changed(&self) -> bool {
        self.rules_file.is_some() || !self.set.is_empty()
    }
}

/// One node parameter of an in-process game, e.g. `--tune estimator.apply_actions=false`
/// (repeatable, applied in order): the groups `sensor`, `estimator` and `planner` are the
/// nodes' own parameter groups, and `wait_s` the decider's.
#[derive(Args, Clone, Default)]
pub struct TuneArgs {
    /// One node parameter of the in-process game, e.g. `estimator.apply_actions=false`
    /// (repeatable, in order), set on every node that has it as a parameter file's `/**`
    /// would: `control_rate_hz`, `sensor_rate_hz`, the groups `sensor`, `estimator`,
    /// `planner`, `rollout`, `quadrotor`, and `wait_s` and `vehicle_model`
    #[arg(long = "tune", value_name = "KEY=VALUE")]
    pub tune: Vec<String>,
    /// The drone's vehicle model: `point` (a setpoint-following point, the fast default) or
    /// `quadrotor` (a rigid-body quad X with an on-board controller; its airframe is the
    /// plant's `quadrotor` group, e.g. `--tune quadrotor.mass=2.2`).
    #[arg(long, value_name = "MODEL")]
    pub vehicle: Option<String>,
    /// The planner's cruise: `field` (a velocity field with a safety layer, the default) or
    /// `mppi` (path-integral control over the vehicle model; its settings are the planner's
    /// `mppi` group, e.g. `--tune planner.mppi.samples=256`).
    #[arg(long, value_name = "MODE")]
    pub cruise: Option<String>,
    /// The sensing: `oracle` (every robot, with its id, the paper's; the default) or
    /// `camera` (a downward camera on the drone: robots in its footprint only, anonymous,
    /// tracked by the estimator; its settings are the sensor's `camera` group, e.g.
    /// `--tune camera.detection_probability=0.8`).
    #[arg(long, value_name = "MODEL")]
    pub sensor: Option<String>,
}

impl TuneArgs {
    /// The settings in order: the vehicle model, the cruise and the sensing first, then
    /// each `--tune`.
    pub fn settings(&self) -> Vec<String> {
        let vehicle = self.vehicle.iter().map(|v| format!("vehicle_model={v}"));
        let cruise = self.cruise.iter().map(|c| format!("planner.cruise={c}"));
        let sensor = self.sensor.iter().map(|s| format!("sensor_model={s}"));
        vehicle.chain(cruise).chain(sensor).chain(self.tune.iter().cloned()).collect()
    }
    /// The game's configuration for `rules`, with these settings.
    pub fn config(&self, rules: game_model::Rules) -> Result<sim_harness::LoopConfig, sim_harness::tune::TuneError> {
        sim_harness::tune::tune(&sim_harness::LoopConfig::new(rules), &self.settings())
    }
}

#[derive(Args, Clone)]
pub struct Common {
    #[command(flatten)]
    pub rules: RulesArgs,
    #[command(flatten)]
    pub tune: TuneArgs,
    /// Action-delay predictor file from `shepherd delay fit`; without it, the predictor is
    /// fitted once and cached.
    #[arg(long, value_name = "FILE")]
    pub delay: Option<PathBuf>,
}

#[derive(Args)]
pub struct SimArgs {
    #[command(flatten)]
    pub common: Common,
    /// Decision policy: `paper-lut` (the paper's greedy LUT policy), `rollout` (ours), or
    /// `idle` (the drone never acts: a baseline).
    #[arg(long, default_value = "rollout")]
    pub policy: PolicyName,
    /// Number of episodes; episode k uses seed S + k.
    #[arg(long, default_value_t = 1, value_parser = count(1, 100_000))]
    pub episodes: usize,
    /// Seed of the first episode.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print one JSON object instead of tables.
    #[arg(long)]
    pub json: bool,
    /// With --json, also report wall-clock timing (which makes the output vary run to run).
    #[arg(long)]
    pub timing: bool,
    /// Write trajectory pictures (PNG and SVG, like the paper's Fig. 7(a)(b)) to DIR.
    #[arg(long, value_name = "DIR", value_parser = output_dir)]
    pub plot: Option<PathBuf>,
    /// LUT file from `shepherd lut build` (paper-lut); without it, built and cached.
    #[arg(long, value_name = "FILE")]
    pub lut: Option<PathBuf>,
    /// Q-network weights from `shepherd dqn train` (dqn).
    #[arg(long, value_name = "FILE")]
    pub dqn: Option<PathBuf>,
    /// Samples per LUT cell M when the LUT is built here (paper-lut) [default: 1200].
    #[arg(long, value_parser = count(1, MAX_SAMPLES))]
    pub samples: Option<usize>,
    /// Seed of the LUT build (paper-lut) [default: 1].
    #[arg(long)]
    pub lut_seed: Option<u64>,
    /// How the LUT build draws its samples (paper-lut): `common` (the three operations of a
    /// cell share them) or `independent` (each table element its own, as Algorithm 2)
    /// [default: common].
    #[arg(long)]
    pub sampling: Option<policies::Sampling>,
    /// The heading a still-turning robot is looked up at (paper-lut): `natural` (after its
    /// pending action turns, the timer's reversal left to the table, whose samples include
    /// it), `current` (mid-rotation), `after-turn` (once every pending rotation is done) or
    /// `excluded` [default: natural].
    #[arg(long)]
    pub turning: Option<policies::TurningRobot>,
    /// How decisions are carried out: `closed-loop` (the node set: sensor, estimator,
    /// planner, flight) or `ideal` (paper Sec. VII, Alg. 1: the action takes effect exactly
    /// after its predicted delay on the true state, and the drone is then at the target).
    #[arg(long, default_value = "closed-loop")]
    pub execution: sim_harness::Execution,
}

#[derive(Subcommand)]
pub enum LutCommand {
    /// Build the LUT (Algorithm 2) and write it to a file.
    Build(LutBuildArgs),
    /// n_sum and d_sum of the paper's LUT policy against M (paper Fig. 7(c)), and how often
    /// each table's greedy operation agrees with the largest-M table's (eq. 23).
    Sweep(LutSweepArgs),
}

#[derive(Args)]
pub struct LutBuildArgs {
    #[command(flatten)]
    pub common: Common,
    /// Samples per cell M (eq. 20).
    #[arg(long, default_value_t = 1200, value_parser = count(1, MAX_SAMPLES))]
    pub samples: usize,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// `common` (the three operations of a cell share their samples) or `independent`
    /// (each table element its own, as Algorithm 2).
    #[arg(long, default_value = "common")]
    pub sampling: policies::Sampling,
    #[arg(long, value_name = "FILE", value_parser = output_file)]
    pub out: PathBuf,
}

#[derive(Args)]
pub struct LutSweepArgs {
    #[command(flatten)]
    pub common: Common,
    #[arg(long, default_value_t = 60, value_parser = count(1, MAX_SAMPLES))]
    pub from: usize,
    #[arg(long, default_value_t = 1200, value_parser = count(1, MAX_SAMPLES))]
    pub to: usize,
    #[arg(long, default_value_t = 60, value_parser = count(1, MAX_SAMPLES))]
    pub step: usize,
    /// Episodes per M (the paper uses 5).
    #[arg(long, default_value_t = 5, value_parser = count(1, 10_000))]
    pub episodes: usize,
    /// `common` or `independent` (each table element sampled on its own, as Algorithm 2).
    #[arg(long, default_value = "common")]
    pub sampling: policies::Sampling,
    /// The heading a still-turning robot is looked up at: natural, current, after-turn or excluded.
    #[arg(long, default_value = "natural")]
    pub turning: policies::TurningRobot,
    /// How decisions are carried out: closed-loop or ideal.
    #[arg(long, default_value = "closed-loop")]
    pub execution: sim_harness::Execution,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Directory for the table (JSON, CSV) and the picture (PNG, SVG).
    #[arg(long, value_name = "DIR", default_value = "sweep", value_parser = output_dir)]
    pub out: PathBuf,
}

#[derive(Subcommand)]
pub enum DelayCommand {
    /// Fit t_a(d) = t_cr(d) + t_tr + t_ap (eqs. 24-25) and write its parameters.
    Fit(DelayFitArgs),
}

#[derive(Args)]
pub struct DelayFitArgs {
    #[command(flatten)]
    pub rules: RulesArgs,
    #[command(flatten)]
    pub tune: TuneArgs,
    /// Flights for the fit, and as many fresh ones to check it.
    #[arg(long, default_value_t = sim_harness::assets::DEFAULT_FIT_FLIGHTS, value_parser = count(10, 100_000))]
    pub flights: usize,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Fraction of the fitting flights the prediction must cover (eq. 25: the prediction
    /// must not be shorter than the real delay).
    #[arg(long, default_value_t = 0.97, value_parser = number_in(0.01, 1.0, "the flights"))]
    pub quantile: f64,
    /// Fit no detour term: one quantile of every flight lifts every prediction, clear path
    /// or not (the predictor before the obstacle feature).
    #[arg(long)]
    pub no_obstacle_feature: bool,
    #[arg(long, value_name = "FILE", value_parser = output_file)]
    pub out: PathBuf,
    /// Also write the fresh flights (distance, action, phases, delay, geometry, clearance)
    /// as JSON, for analysis.
    #[arg(long, value_name = "FILE", value_parser = output_file)]
    pub flights_out: Option<PathBuf>,
    /// Fit on the accomplished actions of recorded games (bag directories) instead of
    /// flights in process: a real or emulated flight stack's own timing. The hold for the
    /// due time is taken out of each; `--flights`, `--seed` and `--tune` do not apply.
    #[arg(long, value_name = "BAG", num_args = 1.., requires = "check_bags")]
    pub bags: Vec<PathBuf>,
    /// With --bags: other recorded games whose actions check the fit (the fresh flights).
    #[arg(long, value_name = "BAG", num_args = 1.., requires = "bags")]
    pub check_bags: Vec<PathBuf>,
    /// With --bags: also report how this predictor file (e.g. the in-process fit) does on
    /// the check games' flights, beside the new fit.
    #[arg(long, value_name = "FILE", requires = "bags")]
    pub against: Option<PathBuf>,
}
