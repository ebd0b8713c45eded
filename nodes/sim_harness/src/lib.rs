//! The simulation harness: the node set's steppers wired in one process (`game`: the same
//! code the node executables run, without DDS), the action-delay fit that flies them,
//! batches of episodes, the decider's asset files with their cache, the actions of a game
//! from its messages, and pictures. The CLI (`shepherd`) is its user.

pub mod actions;
pub mod assets;
pub mod batch;
pub mod cruise_fig;
pub mod delay_fit;
pub mod dqn_train;
pub mod eval;
pub mod game;
pub mod ideal;
pub mod plot;
pub mod repro;
pub mod tracking;
pub mod tune;

pub use game::{run_episode, EpisodeResult, Execution, LoopConfig, LoopError, NodeSet, Trace};
