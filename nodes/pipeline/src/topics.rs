//! Every topic of the node set, with its type, QoS, publisher and subscribers: the one place
//! topic names and QoS are defined (the README's topic table is checked against this list).

use node_runtime::{Qos, TopicDef, TopicRow, CLOCK_QOS, CLOCK_TOPIC};
use shepherd_msgs::{nav_msgs, rosgraph_msgs, shepherd_msgs as sm, visualization_msgs};

/// Depth of the data topics: lockstep never has more than a few samples in flight, and a
/// free-running node that falls this far behind should drop the oldest.
pub const DATA_DEPTH: usize = 100;

pub const CLOCK: TopicDef<rosgraph_msgs::msg::Clock> = TopicDef::new(CLOCK_TOPIC, CLOCK_QOS, "sim_plant", &["every node with use_sim_time"]);
pub const DETECTIONS: TopicDef<sm::msg::Detections> = TopicDef::new("/arena/detections", Qos::Reliable(DATA_DEPTH), "sim_plant", &["arena_estimator"]);
pub const DRONE_ODOM: TopicDef<nav_msgs::msg::Odometry> = TopicDef::new("/drone/odom", Qos::Reliable(DATA_DEPTH), "sim_plant", &["arena_estimator"]);
pub const GROUND_TRUTH: TopicDef<sm::msg::ArenaState> = TopicDef::new("/sim/ground_truth", Qos::Reliable(DATA_DEPTH), "sim_plant", &["shepherd launch"]);
pub const SCORE: TopicDef<sm::msg::GameScore> = TopicDef::new("/sim/score", Qos::Reliable(DATA_DEPTH), "sim_plant", &["shepherd launch"]);
pub const ARENA_STATE: TopicDef<sm::msg::ArenaState> = TopicDef::new("/arena/state", Qos::Reliable(DATA_DEPTH), "arena_estimator", &["lut_decider", "trajectory_planner"]);
pub const DECISION: TopicDef<sm::msg::Decision> = TopicDef::new("/decider/decision", Qos::Reliable(DATA_DEPTH), "lut_decider", &["trajectory_planner"]);
pub const PLANNER_STATUS: TopicDef<sm::msg::PlannerStatus> = TopicDef::new("/planner/status", Qos::Reliable(DATA_DEPTH), "trajectory_planner", &["lut_decider", "arena_estimator"]);
pub const MARKERS: TopicDef<visualization_msgs::msg::MarkerArray> = TopicDef::new("/arena/markers", Qos::Reliable(10), "arena_estimator", &["Foxglove, RViz (bags)"]);
pub const SETPOINT: TopicDef<sm::msg::TrajectorySetpoint> = TopicDef::new("/planner/setpoint", Qos::Reliable(DATA_DEPTH), "trajectory_planner", &["sim_plant (or a flight-stack bridge)"]);

/// Every topic, in the order of the data flow.
pub fn all() -> Vec<TopicRow> {
    vec![CLOCK.row(), DETECTIONS.row(), DRONE_ODOM.row(), GROUND_TRUTH.row(), SCORE.row(), ARENA_STATE.row(), DECISION.row(), PLANNER_STATUS.row(), SETPOINT.row(), MARKERS.row()]
}

#[cfg(test)]
mod tests {
    #[test]
    fn readme_topic_table_matches_the_code() {
        let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../README.md")).expect("README.md");
        for t in super::all() {
            let row = format!("| `{}` | `{}` | {} | {} | {} |", t.name, t.type_name, t.qos, t.publisher, t.subscribers.join(", "));
            assert!(readme.contains(&row), "README.md lacks or misstates the row:\n{row}");
        }
    }
}
