//! What every node of the set shares: the topic table ([`topics`]), the core <-> message
//! conversions and frame checks ([`convert`]), the frames ([`frames`]), the lockstep join ([`lockstep`]), the
//! [`stepper::Stepper`] seam with its two hosts ([`host`] over DDS, [`stepper::Wiring`] in
//! memory) and the rules a node plays by ([`rules`]). Its only core is `game_model`: the
//! flight-stack bridges build on it without linking the simulator or an ML crate.

pub mod convert;
pub mod frames;
pub mod host;
pub mod lockstep;
pub mod nodes;
pub mod rules;
pub mod stepper;
pub mod topics;

pub use game_model;
pub use lockstep::{BadInput, StepBuffer, StepClock};

/// Logs a malformed or unconvertible input; the node carries on.
pub fn log_bad_input((topic, what): &BadInput) {
    log::error!("ignored a bad sample on {topic}: {what}");
}
