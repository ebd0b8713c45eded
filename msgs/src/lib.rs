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

impl builtin_interfaces::msg::Time {
    /// From nanoseconds of game time (exact for the whole range the game uses).
    pub fn from_nanos(ns: i64) -> Self {
        Self { sec: ns.div_euclid(1_000_000_000) as i32, nanosec: ns.rem_euclid(1_000_000_000) as u32 }
    }
    pub fn to_nanos(&self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }
}
