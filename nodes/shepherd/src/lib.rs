//! The `shepherd` command's library: the in-process closed loop, the action-delay fit,
//! experiment runners and pictures, composed from the node cores.

pub mod bag_bench;
pub mod cache;
pub mod closed_loop;
pub mod delay_fit;
pub mod eval;
pub mod experiments;
pub mod launch;
pub mod lockstep;
pub mod node_params;
pub mod param_tool;
pub mod play;
pub mod plot;

pub use closed_loop::{run_episode, EpisodeResult, LoopConfig, Trace};
