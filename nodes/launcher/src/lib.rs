//! Launching a ROS 2 node set from YAML launch files, as `ros2 launch` does: `plan` expands
//! a launch file into the nodes to start (launch_ros's semantics), `supervisor` runs them as
//! child processes (output forwarding, respawn, peak memory, clean stop), `saved` is the
//! record of a launch a bag keeps (so its nodes' parameters resolve again offline). Generic:
//! nothing here knows the game; the `shepherd launch` command adds the game's side (assets,
//! score, outcome).

pub mod ament;
pub mod eval;
pub mod output;
pub mod plan;
pub mod saved;
pub mod substitution;
pub mod supervisor;

pub use plan::{LaunchError, LaunchPlan, NodeSpec, StopTimeouts};
pub use supervisor::ProcessSupervisor;
