//! The vehicle supervisor that both flight-stack bridges (`px4_bridge`, `mavlink_bridge`)
//! run, as a pure core (no DDS, no sockets, no wall clock). The frames between the arena's
//! `map` and a flight stack's local NED frame are `node_kit::frames`.

pub mod supervisor;

pub use supervisor::{FlightState, GameLimits, Inputs, Outputs, Reason, StackCommand, Supervisor, SupervisorParams, Transition, VehicleMode, VehicleView};
