//! The node pipeline. For each node of the set (plant, estimator, decider, planner) one
//! folder holds its typed parameter struct, its stepper and its executable:
//!
//! - the **stepper** is the node's core in its lockstep or free-running sequencing, with
//!   messages in and messages out and no transport: the executable feeds it from DDS, the
//!   in-process game (`sim_harness`) feeds it from the other steppers, and `shepherd eval`
//!   feeds it from a bag, so all three run the same code;
//! - the **executable** (`main.rs`) wires the stepper to its topics through
//!   `node_runtime`'s shell, and adds only what needs a wall clock.
//!
//! Beside them: the topic table, the core <-> message conversions, and the lockstep
//! bookkeeping they share. The cores themselves (`nodes/cores/*`) know nothing of messages.

pub mod bridge;
pub mod convert;
pub mod decider;
pub mod estimator;
pub mod host;
pub mod lockstep;
pub mod mavlink;
pub mod mavlink_bridge;
pub mod planner;
pub mod plant;
pub mod px4;
pub mod px4_bridge;
pub mod rules;
pub mod stepper;
pub mod topics;

pub use lockstep::{BadInput, StepBuffer, StepClock};

/// Logs a malformed or unconvertible input; the node carries on.
pub fn log_bad_input((topic, what): &BadInput) {
    log::error!("ignored a bad sample on {topic}: {what}");
}
