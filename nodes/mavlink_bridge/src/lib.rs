//! MAVLink to an ArduPilot Copter: the wire ([`wire`]: common-dialect messages, the
//! transport, ArduPilot's conventions) and the `mavlink_bridge` node ([`MavlinkBridge`]: the
//! flight bridge loop's [`flight_bridge::Wire`] for MAVLink). What a real-vehicle build
//! links: node_kit, the supervisor, this crate; no simulator, no ML crate.

pub mod clock;
pub mod streams;
pub mod wire;
mod node;

pub use node::*;
