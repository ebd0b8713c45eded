//! Message types of the shepherd node set, generated at build time from the `.msg` files of
//! this ROS 2 interface package (`msg/`) and of the standard interfaces it reuses
//! (`upstream/`). Field order is the `.msg` order, so serde's CDR encoding is the ROS 2 wire
//! format; each type also carries its MCAP (`ros2msg`) schema text.

include!(concat!(env!("OUT_DIR"), "/generated.rs"));

/// What every generated message type knows about itself.
pub trait RosMessage: ros2_client::Message {
    /// ROS package, e.g. `std_msgs`.
    const PACKAGE: &'static str;
    /// `msg`, or `srv` for a service's request and response.
    const KIND: &'static str;
    /// Type name, e.g. `Header`.
    const NAME: &'static str;
    /// The `.msg` text and that of every dependency, as rosbag2 stores it in MCAP.
    const SCHEMA: &'static str;

    /// `pkg/msg/Type`.
    fn type_name() -> String {
        format!("{}/{}/{}", Self::PACKAGE, Self::KIND, Self::NAME)
    }
    /// The DDS type name ROS 2 uses: `pkg::msg::dds_::Type_`.
    fn dds_type_name() -> String {
        format!("{}::{}::dds_::{}_", Self::PACKAGE, Self::KIND, Self::NAME)
    }
}

/// The schema text of a type by its `pkg/msg/Type` name.
pub fn schema_of(type_name: &str) -> Option<&'static str> {
    ALL_TYPES.iter().find(|(n, _, _)| *n == type_name).map(|(_, _, s)| *s)
}

/// The schema text of a type as recorded on `topic`. PX4 publishes a message whose
/// `MESSAGE_VERSION` is N > 0 under its topic name with `_vN` (`vehicle_status_v4`), so a
/// type vendored in several layouts is told apart by that suffix; otherwise as `schema_of`.
pub fn schema_of_topic(type_name: &str, topic: &str) -> Option<&'static str> {
    let version = topic
        .rsplit_once("_v")
        .and_then(|(_, n)| (!n.is_empty() && n.bytes().all(|b| b.is_ascii_digit())).then(|| n.parse::<u32>().ok()).flatten())
        .unwrap_or(0);
    VERSIONED_TYPES.iter().find(|(n, v, _)| *n == type_name && *v == version).map(|(_, _, s)| *s).or_else(|| schema_of(type_name))
}

impl builtin_interfaces::msg::Time {
    /// From nanoseconds of game time (exact for the whole range the game uses).
    pub fn from_nanos(ns: i64) -> Self {
        Self { sec: ns.div_euclid(1_000_000_000) as i32, nanosec: ns.rem_euclid(1_000_000_000) as u32 }
    }
    pub fn to_nanos(&self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }
}
