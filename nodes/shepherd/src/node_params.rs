//! The parameter structs of the nodes whose cores `shepherd eval` runs offline (the
//! estimator and the decider), so that a bag can be replayed with exactly the parameters its
//! nodes were launched with.

use arena_estimator::EstimatorParams;
use game_model::PresetName;
use lut_decider::{PolicyName, RolloutParams};
use node_runtime::params::positive;
use node_runtime::{node_parameters, NodeParameters};

node_parameters! {
    /// Parameters of the arena_estimator node.
    pub struct EstimatorNodeParams {
        /// Follow /clock for log stamps.
        pub use_sim_time: bool = false,
        /// Rule preset: paper or iarc.
        pub preset: String = "paper".into(),
        /// Wait for every input of a step before estimating it.
        pub lockstep: bool = true,
        /// Control steps per second of the plant's odometry.
        pub control_rate_hz: f64 = 50.0,
        /// Sensor frames per second (lockstep: which steps carry detections).
        pub sensor_rate_hz: f64 = 10.0,
        /// Publish /arena/markers every this many seconds of game time (0: never).
        pub markers_period_s: f64 = 0.2,
        /// Estimator gains and gates.
        pub estimator: EstimatorParams = EstimatorParams::default(),
    }
}

impl NodeParameters for EstimatorNodeParams {
    fn validate(&self) -> Result<(), String> {
        self.preset.parse::<PresetName>().map_err(|e| format!("preset: {e}"))?;
        self.estimator.validate().map_err(|e| e.to_string())?;
        if !(self.markers_period_s >= 0.0 && self.markers_period_s.is_finite()) {
            return Err(format!("markers_period_s must be >= 0 (got {})", self.markers_period_s));
        }
        positive(&[("control_rate_hz", self.control_rate_hz), ("sensor_rate_hz", self.sensor_rate_hz)])
    }
}

node_parameters! {
    /// Parameters of the lut_decider node.
    pub struct DeciderParams {
        /// Follow /clock for log stamps.
        pub use_sim_time: bool = false,
        /// Rule preset: paper or iarc.
        pub preset: String = "paper".into(),
        /// Decision policy: paper-lut, rollout or idle.
        pub policy: String = "rollout".into(),
        /// Seed of the rollout policy's random streams (the game's seed reproduces `shepherd sim`).
        pub seed: u64 = 1,
        /// LUT file from `shepherd lut build`; empty: build (and cache) one.
        pub lut_file: String = String::new(),
        /// Samples per LUT cell M when the LUT is built here.
        pub samples: u64 = 1200,
        /// Seed of the LUT build.
        pub lut_seed: u64 = 1,
        /// Action-delay predictor file from `shepherd delay fit`; empty: fit (and cache) one.
        pub delay_file: String = String::new(),
        /// After a decision to wait, decide again this much later, s.
        pub wait_s: f64 = 0.5,
        /// Control steps per second (lockstep bookkeeping).
        pub control_rate_hz: f64 = 50.0,
        /// Answer step by step in lockstep with the plant.
        pub lockstep: bool = true,
        /// Rollout policy settings.
        pub rollout: RolloutParams = RolloutParams::default(),
    }
}

impl NodeParameters for DeciderParams {
    fn validate(&self) -> Result<(), String> {
        self.preset.parse::<PresetName>().map_err(|e| format!("preset: {e}"))?;
        self.policy.parse::<PolicyName>().map_err(|e| format!("policy: {e}"))?;
        if self.samples == 0 {
            return Err("samples must be at least 1".into());
        }
        positive(&[("wait_s", self.wait_s), ("control_rate_hz", self.control_rate_hz)])?;
        if self.rollout.samples == 0 {
            return Err("rollout.samples must be at least 1".into());
        }
        Ok(())
    }
}


/// The decider's policy as its parameters name it: the LUT and the predictor are loaded
/// from their files, or built and cached (as `shepherd sim` does).
pub fn policy_spec(p: &DeciderParams) -> anyhow::Result<(PolicyName, crate::experiments::PolicySpec)> {
    use crate::experiments::{self, PolicySpec};
    let rules = rules_of(&p.preset)?;
    let cfg = crate::LoopConfig::new(rules.clone());
    let name = p.policy.parse::<PolicyName>().map_err(|e| anyhow::anyhow!("policy: {e}"))?;
    let opt = |s: &str| (!s.is_empty()).then(|| std::path::PathBuf::from(s));
    let spec = match name {
        PolicyName::Idle => PolicySpec::Idle,
        _ => {
            let predictor = experiments::predictor_for(&cfg, opt(&p.delay_file).as_deref())?;
            match name {
                PolicyName::PaperLut => PolicySpec::PaperLut(experiments::lut_for(&rules, &predictor, p.samples as usize, p.lut_seed, opt(&p.lut_file).as_deref(), &|_| {})?),
                _ => PolicySpec::Rollout { predictor, params: p.rollout.clone() },
            }
        }
    };
    Ok((name, spec))
}

fn rules_of(preset: &str) -> anyhow::Result<game_model::Rules> {
    Ok(preset.parse::<PresetName>().map_err(|e| anyhow::anyhow!("preset: {e}"))?.rules())
}

/// The estimator core in its lockstep sequencing, as the node's parameters set it up.
pub fn estimator_stepper(p: &EstimatorNodeParams) -> anyhow::Result<crate::lockstep::EstimatorStepper> {
    let est = arena_estimator::ArenaEstimator::new(rules_of(&p.preset)?, p.estimator.clone());
    Ok(crate::lockstep::EstimatorStepper::new(est, p.control_rate_hz, p.sensor_rate_hz))
}

/// The decider's policy, paced and in its lockstep sequencing, as the node's parameters set
/// it up.
pub fn decider_stepper(p: &DeciderParams) -> anyhow::Result<(PolicyName, crate::lockstep::DeciderStepper)> {
    let (name, spec) = policy_spec(p)?;
    let pacer = crate::lockstep::DecisionPacer::new(spec.instantiate(&rules_of(&p.preset)?, p.seed), p.wait_s);
    Ok((name, crate::lockstep::DeciderStepper::new(pacer, p.control_rate_hz)))
}
