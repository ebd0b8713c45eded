//! The node registry: every node executable of the set, once. Each executable takes its
//! default name from here; the launcher reads here which nodes play by the game's rules
//! (it gives them `--rules` and `--set` and checks that they agree) and which one is the
//! game's plant; the in-process set names its members by it; the docs' node list and the
//! executables' `--help` are checked against it (tests/docs.rs, tests/dds.rs).

/// One node of the set.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NodeInfo {
    /// The executable, which is also the node's default name.
    pub exec: &'static str,
    /// The cargo package that builds it.
    pub package: &'static str,
    /// It takes the game's rules (`preset`, `rules_file`, `rules_set`: `rules::GameParams`).
    pub plays_by_rules: bool,
    /// It is a member of the in-process set (`shepherd sim`, `sim_harness::game`).
    pub in_process: bool,
    /// What it does, in a line.
    pub role: &'static str,
}

pub const SIM_PLANT: NodeInfo = NodeInfo { exec: "sim_plant", package: "pipeline", plays_by_rules: true, in_process: true, role: "the simulated world: robots, obstacles, the drone's vehicle model, scoring; publishes /clock (or an emulated PX4 or ArduPilot)" };
pub const SIM_SENSOR: NodeInfo = NodeInfo { exec: "sim_sensor", package: "pipeline", plays_by_rules: false, in_process: true, role: "the detection sensor: ground truth in, noisy detections out" };
pub const ARENA_ESTIMATOR: NodeInfo = NodeInfo { exec: "arena_estimator", package: "pipeline", plays_by_rules: true, in_process: true, role: "the arena's state from detections, odometry and the planner's reports" };
pub const DECIDER: NodeInfo = NodeInfo { exec: "decider", package: "pipeline", plays_by_rules: true, in_process: true, role: "which robot to act on and how, by a policy of the registry" };
pub const TRAJECTORY_PLANNER: NodeInfo = NodeInfo { exec: "trajectory_planner", package: "pipeline", plays_by_rules: true, in_process: true, role: "the three-phase flight to each action" };
pub const PX4_BRIDGE: NodeInfo = NodeInfo { exec: "px4_bridge", package: "px4_bridge", plays_by_rules: true, in_process: false, role: "the set's setpoints to a PX4 over uXRCE-DDS, its odometry back" };
pub const MAVLINK_BRIDGE: NodeInfo = NodeInfo { exec: "mavlink_bridge", package: "mavlink_bridge", plays_by_rules: true, in_process: false, role: "the set's setpoints to an ArduPilot over MAVLink, its odometry back" };
pub const BAG_RECORDER: NodeInfo = NodeInfo { exec: "bag_recorder", package: "bag_io", plays_by_rules: false, in_process: false, role: "records topics to a rosbag2 MCAP bag" };

/// Every node, in the order a game's data flows.
pub const NODES: [NodeInfo; 8] = [SIM_PLANT, SIM_SENSOR, ARENA_ESTIMATOR, DECIDER, TRAJECTORY_PLANNER, PX4_BRIDGE, MAVLINK_BRIDGE, BAG_RECORDER];

/// The node an executable runs, if it is one of the set's.
pub fn by_exec(exec: &str) -> Option<&'static NodeInfo> {
    NODES.iter().find(|n| n.exec == exec)
}

/// Whether the executable takes the game's rules.
pub fn plays_by_rules(exec: &str) -> bool {
    by_exec(exec).is_some_and(|n| n.plays_by_rules)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_node_is_registered_once() {
        for (i, n) in NODES.iter().enumerate() {
            assert!(NODES[i + 1..].iter().all(|m| m.exec != n.exec), "{} twice", n.exec);
            assert_eq!(by_exec(n.exec), Some(n));
        }
        assert!(by_exec("lut_decider").is_none());
    }

    /// docs/nodes.md's node table lists the registry's nodes, in its order, each in a
    /// folder of its package.
    #[test]
    fn the_docs_node_table_is_the_registry() {
        let doc = include_str!("../../../docs/nodes.md");
        let rows: Vec<(String, String)> = doc
            .lines()
            .filter(|l| l.starts_with("| `"))
            .map(|l| l.trim_matches('|').split('|').map(|c| c.trim().trim_matches('`').to_string()).collect::<Vec<_>>())
            .take_while(|c| c.len() == 5)
            .map(|c| (c[0].clone(), c[1].clone()))
            .collect();
        let execs: Vec<&str> = rows.iter().map(|(e, _)| e.as_str()).collect();
        assert_eq!(execs, NODES.iter().map(|n| n.exec).collect::<Vec<_>>());
        for ((_, folder), n) in rows.iter().zip(NODES) {
            assert!(folder.starts_with(&format!("nodes/{}", n.package)), "{}: {folder}", n.exec);
        }
    }
}
