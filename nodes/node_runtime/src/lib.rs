//! The ROS 2 node runtime shared by the shepherd nodes (see `../shared/notes/ros2-facts.md`
//! for what ros2-client leaves to its users).

pub mod args;
pub mod convert;
pub mod markers;
pub mod param_service;
pub mod params;
pub mod raw;
pub mod qos;
pub mod ros;
pub mod topics;

pub use args::RosArgs;
pub use params::NodeParameters;
pub use qos::Qos;
pub use ros::{Clock, RosNode};
pub use ros2_client::Publisher;

#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    #[error("bad command line: {0}")]
    Args(String),
    #[error("parameter file {path}: {why}")]
    ParamsFile { path: String, why: String },
    #[error("node {node}: unknown parameter '{name}'")]
    UnknownParameter { node: String, name: String },
    #[error("node {node}: parameter '{name}' := {value}: {why}")]
    BadParameter { node: String, name: String, value: String, why: String },
    #[error("node {node}: invalid parameters: {why}")]
    Invalid { node: String, why: String },
    #[error("environment variable {name}={value}: {why}")]
    Env { name: &'static str, value: String, why: String },
    #[error("DDS: {0}")]
    Dds(String),
}
