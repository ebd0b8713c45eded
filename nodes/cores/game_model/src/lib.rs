//! Game model of IARC Mission 7's shepherd game as formulated by Zhu et al., "Hierarchical
//! Decision and Control for Continuous Multitarget Problem: Policy Evaluation With Action
//! Delay" (IEEE TNNLS 2018): rule presets, ground robots (eqs. 1-8), obstacle robots,
//! periodic mean state and reward (eqs. 10-17), the action-delay predictor (eqs. 24-25),
//! and the values the cores exchange. Pure: no I/O, no wall clock; randomness is seeded.

pub mod contact;
pub mod delay;
pub mod time;
pub mod interfaces;
pub mod mean_state;
pub mod obstacle;
pub mod rng;
pub mod robot;
pub mod rules;
pub mod rules_layers;

pub use delay::ActionDelayPredictor;
pub use interfaces::*;
pub use mean_state::{action_reward, action_rewards, apply_action, periodic_mean_state, PeriodicMeanState};
pub use obstacle::ObstacleRobot;
pub use robot::{wrap_2pi, wrap_pi, GroundRobot, Integrals, RobotStatus, TurnStack};
pub use rules::{PresetName, Rules};
pub use rules_layers::RulesError;

/// Errors of the game model.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ModelError {
    #[error("unknown preset '{0}' (expected 'paper' or 'iarc')")]
    UnknownPreset(String),
    #[error("bad parameter {name} = {value}: {why}")]
    BadParameter { name: String, value: String, why: String },
}
