//! PX4 over uXRCE-DDS: the wire ([`wire`]: px4_msgs topics and PX4's conventions) and the
//! `px4_bridge` node ([`Px4Bridge`]: the flight bridge loop's [`flight_bridge::Wire`] for
//! PX4). What a real-vehicle build links: node_kit, the supervisor, this crate; no
//! simulator, no ML crate.

pub mod wire;
mod node;

pub use node::*;
