//! Shared pieces of the node shells.

use std::collections::BTreeMap;
use std::time::Duration;

/// Messages of one topic keyed by their stamp (ns), for lockstep: a node processes step k
/// once every input of step k is here. Duplicates (the plant re-sends a step until it is
/// answered) replace each other.
pub struct StepBuffer<T> {
    items: BTreeMap<i64, T>,
}

impl<T> Default for StepBuffer<T> {
    fn default() -> Self {
        StepBuffer { items: BTreeMap::new() }
    }
}

impl<T> StepBuffer<T> {
    pub fn insert(&mut self, stamp: i64, v: T) {
        self.items.insert(stamp, v);
    }
    pub fn get(&self, stamp: i64) -> Option<&T> {
        self.items.get(&stamp)
    }
    pub fn take(&mut self, stamp: i64) -> Option<T> {
        self.items.remove(&stamp)
    }
    /// Drops everything at or before `stamp`.
    pub fn drop_through(&mut self, stamp: i64) {
        self.items = self.items.split_off(&(stamp + 1));
    }
    pub fn first_after(&self, stamp: i64) -> Option<i64> {
        self.items.range(stamp + 1..).next().map(|(k, _)| *k)
    }
    pub fn latest(&self) -> Option<(&i64, &T)> {
        self.items.iter().next_back()
    }
    pub fn len(&self) -> usize {
        self.items.len()
    }
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }
}

/// Control step length in nanoseconds.
pub fn step_nanos(control_rate_hz: f64) -> i64 {
    game_model::time::to_nanos(1.0 / control_rate_hz)
}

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
