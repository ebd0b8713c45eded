//! Shared pieces of the node shells.

use std::time::Duration;

pub use shepherd::lockstep::{step_nanos, StepBuffer};

/// Runs a node's async main on a single-threaded runtime; errors are logged and exit 1.
pub fn run_node<F: std::future::Future<Output = anyhow::Result<()>>>(name: &str, f: impl FnOnce() -> F) {
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().expect("tokio runtime");
    if let Err(e) = rt.block_on(f()) {
        eprintln!("[ERROR] [{name}]: {e:#}");
        std::process::exit(1);
    }
    // Let the last samples (and the node's leave announcement) go out.
    std::thread::sleep(Duration::from_millis(100));
}

/// Logs a malformed or unconvertible input and carries on.
pub fn bad_input(topic: &str, what: impl std::fmt::Display) {
    log::error!("ignored a bad sample on {topic}: {what}");
}
