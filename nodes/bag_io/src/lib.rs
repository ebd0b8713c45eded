//! rosbag2 bags over DDS, on the bag crate (`rosbag`: storage) and the generic runtime:
//! recording the graph ([`record`], the `bag_recorder` node) and playing a bag back on it
//! ([`play`], `shepherd play`). No game crate.

pub mod play;
pub mod record;
