//! A topic as a node set declares it: name, message type, the QoS its publisher offers and
//! the QoS its subscriptions request (they differ where REP 2003 says so: a sensor driver
//! offers reliable data, its consumers take it best effort), who publishes it, who
//! subscribes, and why the QoS is what it is. The node set's own table of topics is built
//! from these.

use std::marker::PhantomData;

use shepherd_msgs::RosMessage;

use crate::qos::Qos;

/// A topic of message type `M`.
pub struct TopicDef<M> {
    /// The name as the node set declares it: relative names (no leading `/`) resolve
    /// against the node's namespace, as in rcl.
    pub name: &'static str,
    /// What the publisher offers.
    pub qos: Qos,
    /// What subscriptions request.
    pub sub_qos: Qos,
    pub publisher: &'static str,
    pub subscribers: &'static [&'static str],
    /// Why this QoS (for the topic table).
    pub why: &'static str,
    _m: PhantomData<fn() -> M>,
}

impl<M: RosMessage> TopicDef<M> {
    /// A topic whose publisher and subscriptions use `qos`.
    pub const fn new(name: &'static str, qos: Qos, publisher: &'static str, subscribers: &'static [&'static str]) -> Self {
        TopicDef { name, qos, sub_qos: qos, publisher, subscribers, why: "", _m: PhantomData }
    }

    /// Subscriptions request `qos` instead of the publisher's.
    pub const fn subscribed(self, qos: Qos) -> Self {
        TopicDef { sub_qos: qos, ..self }
    }

    /// The reason for the QoS choice.
    pub const fn because(self, why: &'static str) -> Self {
        TopicDef { why, ..self }
    }

    pub fn row(&self) -> TopicRow {
        TopicRow {
            name: self.name,
            type_name: M::type_name(),
            qos: self.qos.describe(),
            sub_qos: self.sub_qos.describe(),
            publisher: self.publisher,
            subscribers: self.subscribers,
            why: self.why,
        }
    }
}

impl<M> Clone for TopicDef<M> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<M> Copy for TopicDef<M> {}

impl<M> TopicDef<M> {
    /// The fully qualified name in `namespace` (before remaps).
    pub fn resolved(&self, namespace: &str) -> String {
        crate::args::qualify(self.name, namespace)
    }
}

/// A topic's description, for tables and tools.
#[derive(Clone, Debug)]
pub struct TopicRow {
    pub name: &'static str,
    pub type_name: String,
    /// The publisher's QoS.
    pub qos: String,
    /// The subscriptions' QoS.
    pub sub_qos: String,
    pub publisher: &'static str,
    pub subscribers: &'static [&'static str],
    pub why: &'static str,
}
