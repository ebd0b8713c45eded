//! Every topic of the node set, with its type, QoS, publisher and subscribers: the one place
//! topic names and QoS are defined (docs/nodes.md's topic table is checked against this list).

use node_runtime::{Qos, TopicDef, TopicRow, CLOCK_QOS, CLOCK_TOPIC};
use shepherd_msgs::{nav_msgs, px4_msgs, px4_msgs_1_18, rosgraph_msgs, shepherd_msgs as sm, tf2_msgs, visualization_msgs};

/// Depth of the pipeline's own topics (reliable): lockstep has one step in flight, and a
/// free-running node that falls ten samples behind should drop the oldest, not replay them.
pub const DATA_DEPTH: usize = 10;
/// rclcpp's SystemDefaultsQoS depth, which REP 2003 asks sensor drivers to publish with.
pub const SENSOR_PUB_DEPTH: usize = 10;
/// rclcpp's SensorDataQoS depth (best effort, keep last 5), which REP 2003 asks consumers
/// of raw sensor data to subscribe with.
pub const SENSOR_SUB_DEPTH: usize = 5;

const SENSOR: &str = "REP 2003: a sensor driver offers SystemDefaultsQoS, its consumer takes SensorDataQoS, so best-effort drivers (MAVROS, PX4, cameras) are accepted";

pub const CLOCK: TopicDef<rosgraph_msgs::msg::Clock> = TopicDef::new(CLOCK_TOPIC, CLOCK_QOS, "sim_plant", &["every node with use_sim_time"])
    .because("rclcpp's ClockQoS, as `ros2 bag play --clock` and Gazebo publish it");
pub const DETECTIONS: TopicDef<sm::msg::Detections> = TopicDef::new("arena/detections", Qos::Reliable(SENSOR_PUB_DEPTH), "sim_sensor", &["arena_estimator"])
    .subscribed(Qos::SensorData(SENSOR_SUB_DEPTH))
    .because(SENSOR);
pub const DRONE_ODOM: TopicDef<nav_msgs::msg::Odometry> = TopicDef::new("drone/odom", Qos::Reliable(SENSOR_PUB_DEPTH), "sim_plant, px4_bridge or mavlink_bridge", &["arena_estimator"])
    .subscribed(Qos::SensorData(SENSOR_SUB_DEPTH))
    .because(SENSOR);
pub const GROUND_TRUTH: TopicDef<sm::msg::ArenaState> = TopicDef::new("sim/ground_truth", Qos::Reliable(DATA_DEPTH), "sim_plant", &["sim_sensor", "shepherd launch"])
    .because("the sensor and the evaluator want every sample; shallow, since only the newest matters live");
pub const SCORE: TopicDef<sm::msg::GameScore> = TopicDef::new("sim/score", Qos::Latched, "sim_plant", &["shepherd launch"])
    .because("a late joiner (`ros2 topic echo`, the launcher) gets the current score at once");
pub const ARENA_STATE: TopicDef<sm::msg::ArenaState> = TopicDef::new("arena/state", Qos::Reliable(DATA_DEPTH), "arena_estimator", &["decider", "trajectory_planner"])
    .because("each state is an input of a lockstep step; a lost one would be re-sent, a stale backlog is dropped");
pub const DECISION: TopicDef<sm::msg::Decision> = TopicDef::new("decider/decision", Qos::Reliable(DATA_DEPTH), "decider", &["trajectory_planner"])
    .because("a decision is an event the planner must not miss");
pub const PLANNER_STATUS: TopicDef<sm::msg::PlannerStatus> = TopicDef::new("planner/status", Qos::Reliable(DATA_DEPTH), "trajectory_planner", &["decider", "arena_estimator"])
    .because("phase changes and action reports are events the decider must not miss");
pub const MARKERS: TopicDef<visualization_msgs::msg::MarkerArray> = TopicDef::new("arena/markers", Qos::Reliable(DATA_DEPTH), "arena_estimator", &["Foxglove, RViz (bags)"])
    .because("5 Hz of game time, the newest wins; not latched (RustDDS would keep 30 MiB of arrays for late joiners)");
pub const STATIC_MARKERS: TopicDef<visualization_msgs::msg::MarkerArray> = TopicDef::new("arena/static_markers", Qos::Latched, "arena_estimator", &["Foxglove, RViz"])
    .because("the arena outline, sent once: a viewer that joins later still gets it (as REP 2003 maps)");
pub const SETPOINT: TopicDef<sm::msg::TrajectorySetpoint> = TopicDef::new("planner/setpoint", Qos::Reliable(1), "trajectory_planner", &["sim_plant (or a flight-stack bridge)"])
    .because("only the newest setpoint may be flown: keep last 1, so no stale backlog is replayed");

pub const TF: TopicDef<tf2_msgs::msg::TFMessage> = TopicDef::new("/tf", Qos::Reliable(100), "arena_estimator", &["RViz, Foxglove, tf2 listeners"])
    .because("tf2's DynamicBroadcasterQoS and DynamicListenerQoS (reliable, volatile, keep last 100); `odom` -> `base_link` from each odometry sample");
pub const TF_STATIC: TopicDef<tf2_msgs::msg::TFMessage> = TopicDef::new("/tf_static", Qos::Latched, "arena_estimator, px4_bridge, mavlink_bridge", &["RViz, Foxglove, tf2 listeners"])
    .because("tf2's StaticBroadcasterQoS (reliable, transient local, keep last 1): `map` -> `odom` and `map` -> the flight stack's local NED frame, sent once");

pub const SUPERVISOR_STATUS: TopicDef<sm::msg::SupervisorStatus> = TopicDef::new("supervisor/status", Qos::Latched, "px4_bridge, mavlink_bridge", &["shepherd launch", "ros2 topic echo", "bags"])
    .because("sent on each transition and at 1 Hz; a late joiner gets the current flight state at once");

// PX4 over uXRCE-DDS (https://docs.px4.io/main/en/middleware/uxrce_dds.html, "PX4 ROS 2 QoS
// Settings"): relative names, so a PX4 namespace (`/px4_1/fmu/...`) is the node's.
const FMU_IN: &str = "PX4's client reads /fmu/in best effort, volatile: a reliable keep-last-1 writer matches it and never queues a stale setpoint";
const FMU_OUT: &str = "as PX4 publishes /fmu/out (best effort, transient local); read best effort, keep last 5, as PX4's ROS 2 guide does";
pub const FMU_OFFBOARD_MODE: TopicDef<px4_msgs::msg::OffboardControlMode> = TopicDef::new("fmu/in/offboard_control_mode", Qos::Reliable(1), "px4_bridge", &["PX4 (sim_plant interface:=px4)"])
    .subscribed(Qos::SensorData(SENSOR_SUB_DEPTH))
    .because(FMU_IN);
pub const FMU_TRAJECTORY_SETPOINT: TopicDef<px4_msgs::msg::TrajectorySetpoint> = TopicDef::new("fmu/in/trajectory_setpoint", Qos::Reliable(1), "px4_bridge", &["PX4 (sim_plant interface:=px4)"])
    .subscribed(Qos::SensorData(SENSOR_SUB_DEPTH))
    .because(FMU_IN);
pub const FMU_VEHICLE_COMMAND: TopicDef<px4_msgs::msg::VehicleCommand> = TopicDef::new("fmu/in/vehicle_command", Qos::Reliable(DATA_DEPTH), "px4_bridge", &["PX4 (sim_plant interface:=px4)"])
    .subscribed(Qos::SensorData(SENSOR_SUB_DEPTH))
    .because("PX4's client reads it best effort; the supervisor repeats a command until the vehicle's status shows it done");
pub const FMU_VEHICLE_ODOMETRY: TopicDef<px4_msgs::msg::VehicleOdometry> = TopicDef::new("fmu/out/vehicle_odometry", Qos::BestEffortLatched(1), "PX4 (sim_plant interface:=px4)", &["px4_bridge"])
    .subscribed(Qos::SensorData(SENSOR_SUB_DEPTH))
    .because(FMU_OUT);
pub const FMU_VEHICLE_STATUS: TopicDef<px4_msgs::msg::VehicleStatus> = TopicDef::new("fmu/out/vehicle_status_v1", Qos::BestEffortLatched(1), "PX4 1.16, 1.17 (sim_plant interface:=px4)", &["px4_bridge"])
    .subscribed(Qos::SensorData(SENSOR_SUB_DEPTH))
    .because(FMU_OUT);
/// PX4 1.15's name of the status topic (unversioned).
pub const FMU_VEHICLE_STATUS_V0: TopicDef<px4_msgs::msg::VehicleStatus> = TopicDef::new("fmu/out/vehicle_status", Qos::BestEffortLatched(1), "PX4 1.15", &["px4_bridge (px4_version:=v1.15)"])
    .subscribed(Qos::SensorData(SENSOR_SUB_DEPTH))
    .because(FMU_OUT);
/// PX4 1.16's layout (1.15's differs under the same type name: not read with px4_version:=v1.15).
pub const FMU_BATTERY_STATUS: TopicDef<px4_msgs::msg::BatteryStatus> = TopicDef::new("fmu/out/battery_status", Qos::BestEffortLatched(1), "PX4 1.16 (sim_plant interface:=px4)", &["px4_bridge"])
    .subscribed(Qos::SensorData(SENSOR_SUB_DEPTH))
    .because(FMU_OUT);
/// PX4 1.17 and 1.18 (`BatteryStatus` v1: no `serial_number`).
pub const FMU_BATTERY_STATUS_V1: TopicDef<px4_msgs_1_18::msg::BatteryStatus> = TopicDef::new("fmu/out/battery_status_v1", Qos::BestEffortLatched(1), "PX4 1.17, 1.18", &["px4_bridge (px4_version:=v1.17, v1.18)"])
    .subscribed(Qos::SensorData(SENSOR_SUB_DEPTH))
    .because(FMU_OUT);
/// PX4 1.18 (`VehicleStatus` v4: another layout under the same type name).
pub const FMU_VEHICLE_STATUS_V4: TopicDef<px4_msgs_1_18::msg::VehicleStatus> = TopicDef::new("fmu/out/vehicle_status_v4", Qos::BestEffortLatched(1), "PX4 1.18", &["px4_bridge (px4_version:=v1.18)"])
    .subscribed(Qos::SensorData(SENSOR_SUB_DEPTH))
    .because(FMU_OUT);
/// PX4 1.18 (`VehicleCommandAck` v1: the fields of v0).
pub const FMU_COMMAND_ACK_V1: TopicDef<px4_msgs_1_18::msg::VehicleCommandAck> = TopicDef::new("fmu/out/vehicle_command_ack_v1", Qos::BestEffortLatched(1), "PX4 1.18", &["px4_bridge (px4_version:=v1.18)"])
    .subscribed(Qos::SensorData(SENSOR_SUB_DEPTH))
    .because(FMU_OUT);
/// Published with UXRCE_DDS_SYNCT (PX4's default): its offset to the agent's clock.
pub const FMU_TIMESYNC_STATUS: TopicDef<px4_msgs::msg::TimesyncStatus> = TopicDef::new("fmu/out/timesync_status", Qos::BestEffortLatched(1), "PX4 (sim_plant interface:=px4)", &["px4_bridge"])
    .subscribed(Qos::SensorData(SENSOR_SUB_DEPTH))
    .because(FMU_OUT);
pub const FMU_LAND_DETECTED: TopicDef<px4_msgs::msg::VehicleLandDetected> = TopicDef::new("fmu/out/vehicle_land_detected", Qos::BestEffortLatched(1), "PX4 (sim_plant interface:=px4)", &["px4_bridge"])
    .subscribed(Qos::SensorData(SENSOR_SUB_DEPTH))
    .because(FMU_OUT);
pub const FMU_COMMAND_ACK: TopicDef<px4_msgs::msg::VehicleCommandAck> = TopicDef::new("fmu/out/vehicle_command_ack", Qos::BestEffortLatched(1), "PX4 (sim_plant interface:=px4)", &["px4_bridge"])
    .subscribed(Qos::SensorData(SENSOR_SUB_DEPTH))
    .because(FMU_OUT);

/// Every topic, in the order of the data flow.
pub fn all() -> Vec<TopicRow> {
    vec![CLOCK.row(), DETECTIONS.row(), DRONE_ODOM.row(), GROUND_TRUTH.row(), SCORE.row(), ARENA_STATE.row(), DECISION.row(), PLANNER_STATUS.row(), SETPOINT.row(), MARKERS.row(), STATIC_MARKERS.row(), TF.row(), TF_STATIC.row(), SUPERVISOR_STATUS.row(), FMU_OFFBOARD_MODE.row(), FMU_TRAJECTORY_SETPOINT.row(), FMU_VEHICLE_COMMAND.row(), FMU_VEHICLE_ODOMETRY.row(), FMU_VEHICLE_STATUS.row(), FMU_VEHICLE_STATUS_V0.row(), FMU_BATTERY_STATUS.row(), FMU_LAND_DETECTED.row(), FMU_COMMAND_ACK.row(), FMU_VEHICLE_STATUS_V4.row(), FMU_BATTERY_STATUS_V1.row(), FMU_COMMAND_ACK_V1.row(), FMU_TIMESYNC_STATUS.row()]
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_documented_topic_table_matches_the_code() {
        let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/nodes.md")).expect("docs/nodes.md");
        let missing: Vec<String> = super::all()
            .iter()
            .map(|t| format!("| `{}` | `{}` | {} | {} | {} | {} | {} |", t.name, t.type_name, t.qos, t.sub_qos, t.publisher, t.subscribers.join(", "), t.why))
            .filter(|row| !readme.contains(row.as_str()))
            .collect();
        assert!(missing.is_empty(), "docs/nodes.md lacks or misstates the rows:\n{}", missing.join("\n"));
    }
}
