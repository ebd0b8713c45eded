//! Generic ROS 2 plumbing for nodes written on ros2-client, with no game types: what
//! ros2-client leaves to its users (participant from `ROS_DOMAIN_ID` /
//! `ROS_AUTOMATIC_DISCOVERY_RANGE`, `--ros-args`, typed parameters and the parameter
//! services, sim time from `/clock`, logging to `/rosout`, SIGINT/SIGTERM, named QoS
//! profiles, raw-sample endpoints) and the shell that makes a node executable wiring only.

pub mod args;
pub mod logging;
pub mod param_service;
pub mod params;
pub mod qos;
pub mod raw;
pub mod ros;
pub mod shell;
pub mod static_peers;
pub mod topic;

pub use args::RosArgs;
pub use params::NodeParameters;
pub use qos::Qos;
pub use ros::{begin_shutdown, Clock, RosNode, CLOCK_QOS, CLOCK_TOPIC};
pub use ros2_client::Publisher;
pub use shell::{run_node, Inbox, Next, Started};
pub use topic::{TopicDef, TopicRow};

#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    #[error("bad command line: {0}")]
    Args(String),
    #[error("parameter file {path}: {why}")]
    ParamsFile { path: String, why: String },
    #[error("parameter file {path}: {source}")]
    InFile { path: String, source: Box<RuntimeError> },
    #[error("node {node}: unknown parameter '{name}'")]
    UnknownParameter { node: String, name: String },
    #[error("node {node}: parameter '{name}' := {value}: {why}")]
    BadParameter { node: String, name: String, value: String, why: String },
    #[error("node {node}: invalid parameters: {why}")]
    Invalid { node: String, why: String },
    #[error("environment variable {name}={value}: {why}")]
    Env { name: &'static str, value: String, why: String },
    #[error("{what}: {source}")]
    Dds { what: String, source: Box<dyn std::error::Error + Send + Sync> },
}

/// An error and its causes on one line, each cause once: a cause whose text the line
/// already holds (an error type that prints its source itself) is not repeated.
pub fn error_chain(e: &(dyn std::error::Error + 'static)) -> String {
    let mut out = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        let text = c.to_string();
        if !out.contains(&text) {
            out.push_str(": ");
            out.push_str(&text);
        }
        cause = c.source();
    }
    out
}

/// Wraps a DDS-side error with what was being done.
pub(crate) fn dds_error<E: std::error::Error + Send + Sync + 'static>(what: impl Into<String>) -> impl FnOnce(E) -> RuntimeError {
    let what = what.into();
    move |e| RuntimeError::Dds { what, source: Box::new(e) }
}

#[cfg(test)]
mod tests {
    #[derive(Debug, thiserror::Error)]
    #[error("cannot read x: {0}")]
    struct Outer(#[source] std::io::Error);

    #[derive(Debug, thiserror::Error)]
    #[error("loading failed")]
    struct Top(#[source] Outer);

    #[test]
    fn each_cause_is_told_once() {
        let e = Top(Outer(std::io::Error::other("disk on fire")));
        assert_eq!(super::error_chain(&e), "loading failed: cannot read x: disk on fire");
    }
}
