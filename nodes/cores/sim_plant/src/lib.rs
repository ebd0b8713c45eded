//! Simulated plant core: the game world stepped at the control rate, with contacts from
//! geometry, scoring, and the detection sensor model. No DDS, no files, no wall clock.

pub mod autopilot;
pub mod camera;
pub mod drone;
pub mod quadrotor;
pub mod sensor;
pub mod world;

pub use autopilot::{Autopilot, AutopilotParams, Command as AutopilotCommand, Mode as AutopilotMode, Refusal, Firmware};
pub use drone::{BodyAttitude, Drone, PointVehicle, VehicleModel, VehicleModelName};
pub use quadrotor::{Quadrotor, QuadrotorParams};
pub use sensor::{Sensor, SensorFrame, SensorParams};
pub use world::{GameEvent, GameEventKind, Score, World};
