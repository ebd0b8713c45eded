//! A topic as a node set declares it: name, message type, QoS, who publishes it and who
//! subscribes to it. The node set's own table of topics is built from these.

use std::marker::PhantomData;

use shepherd_msgs::RosMessage;

use crate::qos::Qos;

/// A topic of message type `M`.
pub struct TopicDef<M> {
    pub name: &'static str,
    pub qos: Qos,
    pub publisher: &'static str,
    pub subscribers: &'static [&'static str],
    _m: PhantomData<fn() -> M>,
}

impl<M: RosMessage> TopicDef<M> {
    pub const fn new(name: &'static str, qos: Qos, publisher: &'static str, subscribers: &'static [&'static str]) -> Self {
        TopicDef { name, qos, publisher, subscribers, _m: PhantomData }
    }

    pub fn row(&self) -> TopicRow {
        TopicRow { name: self.name, type_name: M::type_name(), qos: self.qos.describe(), publisher: self.publisher, subscribers: self.subscribers }
    }
}

/// A topic's description, for tables and tools.
#[derive(Clone, Debug)]
pub struct TopicRow {
    pub name: &'static str,
    pub type_name: String,
    pub qos: String,
    pub publisher: &'static str,
    pub subscribers: &'static [&'static str],
}
