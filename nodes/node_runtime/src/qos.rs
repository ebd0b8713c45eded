//! The project's named QoS profiles (one place). rclpy's default is Reliable, KeepLast 10,
//! Volatile; ros2-client's defaults differ (and a KeepAll reader silently caps at 64
//! samples), so every endpoint names one of these with an explicit depth.

use ros2_client::qos::{Durability, History, QosProfile, Reliability, WhenFull};

/// A named profile.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Qos {
    /// Reliable, Volatile, KeepLast(depth): data flow between nodes.
    Reliable(usize),
    /// BestEffort, Volatile, KeepLast(depth): high-rate data where the newest wins.
    SensorData(usize),
    /// Reliable, TransientLocal, KeepLast(1): the latest state for late joiners.
    Latched,
    /// BestEffort, TransientLocal, KeepLast(depth): how PX4's uXRCE-DDS client publishes.
    BestEffortLatched(usize),
}

impl Qos {
    pub fn profile(self) -> QosProfile {
        let reliable = Reliability::Reliable { when_full: WhenFull::DEFAULT };
        match self {
            Qos::Reliable(depth) => QosProfile::subscription_default().reliability(reliable).durability(Durability::Volatile).history(History::KeepLast { depth }),
            Qos::SensorData(depth) => QosProfile::subscription_default().reliability_best_effort().durability(Durability::Volatile).history(History::KeepLast { depth }),
            Qos::Latched => QosProfile::subscription_default().reliability(reliable).durability(Durability::TransientLocal).history(History::KeepLast { depth: 1 }),
            Qos::BestEffortLatched(depth) => QosProfile::subscription_default().reliability_best_effort().durability(Durability::TransientLocal).history(History::KeepLast { depth }),
        }
    }

    /// Short human description for tables.
    pub fn describe(self) -> String {
        match self {
            Qos::Reliable(d) => format!("reliable, volatile, keep last {d}"),
            Qos::SensorData(d) => format!("best effort, volatile, keep last {d}"),
            Qos::Latched => "reliable, transient local, keep last 1".into(),
            Qos::BestEffortLatched(d) => format!("best effort, transient local, keep last {d}"),
        }
    }
}
