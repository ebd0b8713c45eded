//! The flight-stack side of the node set, as pure cores (no DDS, no sockets, no wall clock):
//! frame conversions between the arena's `map` and a flight stack's local NED frame, and the
//! vehicle supervisor that both bridges (`px4_bridge`, `mavlink_bridge`) run.

pub mod frames;
pub mod supervisor;

pub use frames::ArenaPose;
pub use supervisor::{FlightState, GameLimits, Inputs, Outputs, Reason, StackCommand, Supervisor, SupervisorParams, Transition, VehicleMode, VehicleView};
