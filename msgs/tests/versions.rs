//! PX4's versioned messages: a layout vendored from two releases is recorded with the schema
//! of the release that published the topic, told apart by the `_vN` suffix PX4 gives a
//! message whose `MESSAGE_VERSION` is N > 0 (the layouts' own constants, from PX4/px4_msgs).

use shepherd_msgs::schema_of_topic;

fn version_in(schema: &str) -> &str {
    schema.lines().find(|l| l.starts_with("uint32 MESSAGE_VERSION")).map(|l| l.split('=').nth(1).unwrap().trim()).unwrap_or("none")
}

#[test]
fn each_versioned_topic_gets_its_releases_schema() {
    let status = "px4_msgs/msg/VehicleStatus";
    let v4 = schema_of_topic(status, "/fmu/out/vehicle_status_v4").unwrap();
    assert_eq!(version_in(v4), "4");
    assert!(v4.contains("bool accepts_offboard_setpoints"), "1.18's layout has the field 1.16's lacks");
    let v1 = schema_of_topic(status, "/px4_1/fmu/out/vehicle_status_v1").unwrap();
    assert_eq!(version_in(v1), "1");
    assert!(v1.contains("uint16 failure_detector_status") && !v1.contains("accepts_offboard_setpoints"));
    let battery = "px4_msgs/msg/BatteryStatus";
    assert_eq!(version_in(schema_of_topic(battery, "/fmu/out/battery_status").unwrap()), "0");
    let b1 = schema_of_topic(battery, "/fmu/out/battery_status_v1").unwrap();
    assert_eq!(version_in(b1), "1");
    assert!(!b1.contains("serial_number"), "v1 dropped serial_number");
    let ack = "px4_msgs/msg/VehicleCommandAck";
    assert_eq!(version_in(schema_of_topic(ack, "/fmu/out/vehicle_command_ack").unwrap()), "0");
    assert_eq!(version_in(schema_of_topic(ack, "/fmu/out/vehicle_command_ack_v1").unwrap()), "1");
}

#[test]
fn unversioned_types_and_odd_suffixes_keep_the_one_schema() {
    let odom = shepherd_msgs::schema_of("nav_msgs/msg/Odometry").unwrap();
    assert_eq!(schema_of_topic("nav_msgs/msg/Odometry", "/drone/odom"), Some(odom));
    // A name that merely ends in "_v" or "_vx" is no version.
    assert_eq!(schema_of_topic("nav_msgs/msg/Odometry", "/a_v"), Some(odom));
    let status = "px4_msgs/msg/VehicleStatus";
    assert_eq!(schema_of_topic(status, "/fmu/out/vehicle_status_vx"), shepherd_msgs::schema_of(status));
    assert_eq!(schema_of_topic("no_pkg/msg/Nothing", "/x_v1"), None);
}
