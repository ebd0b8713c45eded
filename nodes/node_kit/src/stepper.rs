//! The seam every node of the set is cut along. A [`Stepper`] is a node's core in its
//! sequencing: it declares its ports (each topic it reads, with the method that takes a
//! sample, and each topic it writes, with the buffer it fills), and knows nothing of how
//! samples reach it. Two hosts run it:
//!
//! - [`crate::host`] runs one stepper as a node over DDS (a subscription and a publisher
//!   per port, bad input logged, outputs published after each input);
//! - [`Wiring`] runs several in memory, routing each output to the inputs on its topic
//!   (by reference: nothing is copied, nothing serialised), in the order published, until
//!   no message is left. The in-process game (`sim_harness`) is built on it.
//!
//! Both hosts use the same port tables, so a node and its in-process twin cannot be wired
//! differently.

use std::any::{Any, TypeId};

pub use node_runtime::TopicDef;
use node_runtime::{Inbox, RosNode, RuntimeError};
use shepherd_msgs::RosMessage;

use crate::lockstep::BadInput;

/// A node's core in its sequencing: messages in, messages out.
pub trait Stepper: Sized + 'static {
    /// Declares the topics it reads and writes.
    fn ports(p: &mut Ports<Self>);
    /// The inputs refused since the host last looked, and why (the host reports and clears them).
    fn bad(&mut self) -> &mut Vec<BadInput>;
    /// Told once, before any input, of each of its outputs that nothing reads: it need not
    /// build them (an in-process game reads no `/tf`).
    fn unread(&mut self, _topic: &'static str) {}
}

/// Runs `f` with the stepper's own output buffer (`own`) lent out, so that an input method
/// writing to `&mut Out` can serve as a port of a stepper that holds its `Out`. The buffer
/// is moved, not copied, and keeps its capacity.
pub fn with_own<S, O: Default>(s: &mut S, own: fn(&mut S) -> &mut O, f: impl FnOnce(&mut S, &mut O)) {
    let mut out = std::mem::take(own(s));
    f(s, &mut out);
    *own(s) = out;
}

/// A delivery over DDS: one received sample, applied to the stepper.
pub type Delivery<S> = Box<dyn FnOnce(&mut S)>;

trait InPort<S> {
    fn topic(&self) -> &'static str;
    fn msg_type(&self) -> TypeId;
    /// In memory: sample `i` of a queue (a `Vec<M>`).
    fn deliver(&self, s: &mut S, queue: &dyn Any, i: usize);
    fn subscribe(&self, inbox: &mut Inbox<Delivery<S>>, ros: &mut RosNode) -> Result<(), RuntimeError>;
}

trait OutPort<S> {
    fn topic(&self) -> &'static str;
    fn msg_type(&self) -> TypeId;
    fn new_queue(&self) -> Box<dyn Any>;
    fn clear_queue(&self, queue: &mut dyn Any);
    /// Moves what the stepper wrote into a queue: the indices it took there (None, and
    /// the queue untouched, if the stepper wrote nothing).
    fn drain_into(&self, s: &mut S, queue: &mut dyn Any) -> Option<std::ops::Range<usize>>;
    /// Drops what the stepper wrote.
    fn discard(&self, s: &mut S);
    /// Over DDS: a publisher, and what drains the stepper's buffer into it.
    fn advertise(&self, ros: &mut RosNode) -> Result<Box<dyn Fn(&mut S)>, RuntimeError>;
}

struct In<S, M> {
    def: TopicDef<M>,
    take: fn(&mut S, &M),
}

impl<S: 'static, M: RosMessage + 'static> InPort<S> for In<S, M> {
    fn topic(&self) -> &'static str {
        self.def.name
    }
    fn msg_type(&self) -> TypeId {
        TypeId::of::<M>()
    }
    fn deliver(&self, s: &mut S, queue: &dyn Any, i: usize) {
        let q = queue.downcast_ref::<Vec<M>>().expect("a queue holds its topic's type (checked when wired)");
        (self.take)(s, &q[i]);
    }
    fn subscribe(&self, inbox: &mut Inbox<Delivery<S>>, ros: &mut RosNode) -> Result<(), RuntimeError> {
        let take = self.take;
        inbox.subscribe(ros, &self.def, move |m: M| -> Delivery<S> { Box::new(move |s: &mut S| take(s, &m)) })
    }
}

struct Out<S, M> {
    def: TopicDef<M>,
    buf: fn(&mut S) -> &mut Vec<M>,
}

impl<S: 'static, M: RosMessage + 'static> OutPort<S> for Out<S, M> {
    fn topic(&self) -> &'static str {
        self.def.name
    }
    fn msg_type(&self) -> TypeId {
        TypeId::of::<M>()
    }
    fn new_queue(&self) -> Box<dyn Any> {
        Box::new(Vec::<M>::new())
    }
    fn clear_queue(&self, queue: &mut dyn Any) {
        if let Some(q) = queue.downcast_mut::<Vec<M>>() {
            q.clear();
        }
    }
    fn drain_into(&self, s: &mut S, queue: &mut dyn Any) -> Option<std::ops::Range<usize>> {
        let buf = (self.buf)(s);
        if buf.is_empty() {
            return None;
        }
        let q = queue.downcast_mut::<Vec<M>>().expect("a queue holds its topic's type (checked when wired)");
        let before = q.len();
        if before == 0 {
            // The usual case (one writer, a round's first sample): hand the buffer over
            // whole and give the stepper the queue's empty one, moving no message.
            std::mem::swap(q, buf);
        } else {
            q.append(buf);
        }
        Some(before..q.len())
    }
    fn discard(&self, s: &mut S) {
        (self.buf)(s).clear();
    }
    fn advertise(&self, ros: &mut RosNode) -> Result<Box<dyn Fn(&mut S)>, RuntimeError> {
        let publisher = ros.publisher(&self.def)?;
        let buf = self.buf;
        let topic = self.def.name;
        Ok(Box::new(move |s: &mut S| {
            for m in buf(s).drain(..) {
                // As every publisher of the set: a sample the writer would not take is
                // dropped (lockstep re-sends what a step waits for).
                if publisher.publish(m).is_err() {
                    log::debug!("could not publish a sample on {topic}");
                }
            }
        }))
    }
}

/// A stepper's topics: what it reads (with the method taking a sample) and what it writes
/// (with the buffer it appends to; the host empties it).
pub struct Ports<S> {
    inputs: Vec<Box<dyn InPort<S>>>,
    outputs: Vec<Box<dyn OutPort<S>>>,
}

impl<S: Stepper> Ports<S> {
    /// The port table of `S`.
    pub fn of() -> Ports<S> {
        let mut p = Ports { inputs: Vec::new(), outputs: Vec::new() };
        S::ports(&mut p);
        p
    }

    /// `S` reads `def`; each sample goes to `take`.
    pub fn input<M: RosMessage + 'static>(&mut self, def: &TopicDef<M>, take: fn(&mut S, &M)) -> &mut Self {
        self.inputs.push(Box::new(In { def: *def, take }));
        self
    }

    /// `S` writes `def`, appending to `buf`.
    pub fn output<M: RosMessage + 'static>(&mut self, def: &TopicDef<M>, buf: fn(&mut S) -> &mut Vec<M>) -> &mut Self {
        self.outputs.push(Box::new(Out { def: *def, buf }));
        self
    }

    /// The topics read, in declaration order.
    pub fn input_topics(&self) -> Vec<&'static str> {
        self.inputs.iter().map(|p| p.topic()).collect()
    }

    /// The topics written, in declaration order.
    pub fn output_topics(&self) -> Vec<&'static str> {
        self.outputs.iter().map(|p| p.topic()).collect()
    }

    /// Over DDS: subscribes every input into `inbox`.
    pub fn subscribe(&self, inbox: &mut Inbox<Delivery<S>>, ros: &mut RosNode) -> Result<(), RuntimeError> {
        self.inputs.iter().try_for_each(|p| p.subscribe(inbox, ros))
    }

    /// Over DDS: a publisher per output; the returned closure publishes (and empties) what
    /// the stepper wrote.
    pub fn advertise(&self, ros: &mut RosNode) -> Result<impl Fn(&mut S), RuntimeError> {
        let pubs = self.outputs.iter().map(|p| p.advertise(ros)).collect::<Result<Vec<_>, _>>()?;
        Ok(move |s: &mut S| pubs.iter().for_each(|p| p(s)))
    }
}

/// A stepper with its port table: what [`Wiring`] routes between.
pub struct Member<S> {
    pub stepper: S,
    ports: Ports<S>,
}

impl<S: Stepper> Member<S> {
    pub fn new(stepper: S) -> Self {
        Member { stepper, ports: Ports::of() }
    }
}

/// A member of a wiring, whatever its stepper.
pub trait Routed {
    fn inputs(&self) -> Vec<(&'static str, TypeId)>;
    fn outputs(&self) -> Vec<(&'static str, TypeId)>;
    fn new_queue(&self, port: usize) -> Box<dyn Any>;
    fn clear_queue(&self, port: usize, queue: &mut dyn Any);
    fn deliver(&mut self, port: usize, queue: &dyn Any, i: usize);
    /// Moves what the stepper wrote on each output that has a queue (`routes`: per output
    /// port, its slot) into it, in port order, noting each message in the round's order;
    /// the first input it refused, if any, instead.
    fn collect(&mut self, routes: &[Option<usize>], queues: &mut Queues) -> Result<(), BadInput>;
    /// Drops what it wrote on the outputs without a queue.
    fn discard_unread(&mut self, routes: &[Option<usize>]);
    fn unread(&mut self, topic: &'static str);
}

impl<S: Stepper> Routed for Member<S> {
    fn inputs(&self) -> Vec<(&'static str, TypeId)> {
        self.ports.inputs.iter().map(|p| (p.topic(), p.msg_type())).collect()
    }
    fn outputs(&self) -> Vec<(&'static str, TypeId)> {
        self.ports.outputs.iter().map(|p| (p.topic(), p.msg_type())).collect()
    }
    fn new_queue(&self, port: usize) -> Box<dyn Any> {
        self.ports.outputs[port].new_queue()
    }
    fn clear_queue(&self, port: usize, queue: &mut dyn Any) {
        self.ports.outputs[port].clear_queue(queue)
    }
    fn deliver(&mut self, port: usize, queue: &dyn Any, i: usize) {
        self.ports.inputs[port].deliver(&mut self.stepper, queue, i)
    }
    fn collect(&mut self, routes: &[Option<usize>], queues: &mut Queues) -> Result<(), BadInput> {
        let bad = self.stepper.bad();
        if !bad.is_empty() {
            let first = bad.swap_remove(0);
            bad.clear();
            return Err(first);
        }
        for (out, route) in self.ports.outputs.iter().zip(routes) {
            if let Some(slot) = *route {
                let s = &mut queues.slots[slot];
                if let Some(new) = out.drain_into(&mut self.stepper, &mut *s.queue) {
                    s.filled = true;
                    queues.order.extend(new.map(|i| (slot, i)));
                }
            }
        }
        Ok(())
    }
    fn discard_unread(&mut self, routes: &[Option<usize>]) {
        for (out, route) in self.ports.outputs.iter().zip(routes) {
            if route.is_none() {
                out.discard(&mut self.stepper);
            }
        }
    }
    fn unread(&mut self, topic: &'static str) {
        self.stepper.unread(topic)
    }
}

/// Why steppers cannot be wired together, or refused what another sent.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum WiringError {
    #[error("topic {topic} is written with two message types (by members {first} and {second})")]
    TypeClash { topic: &'static str, first: usize, second: usize },
    #[error("member {member} refused a message on {topic}: {why}")]
    Refused { member: usize, topic: &'static str, why: String },
}

struct Slot {
    topic: &'static str,
    /// The member and output port that made the queue (and so can clear it).
    maker: (usize, usize),
    queue: Box<dyn Any>,
    subscribers: Vec<(usize, usize)>,
    tapped: bool,
    /// Whether the queue holds messages of this round (so the next must clear it).
    filled: bool,
}

/// A wiring's queues (one per topic written and read) and the order of this round's messages.
pub struct Queues {
    slots: Vec<Slot>,
    /// Messages of this round, in the order written: (slot, index in its queue).
    order: Vec<(usize, usize)>,
}

/// Steppers wired in memory by their port tables: each output goes to every input on its
/// topic. Messages are delivered in the order they were written (each to its readers in
/// the order the members were given); [`Wiring::settle`] runs until nothing is left.
/// The messages of one round stay readable ([`Wiring::published`]) until the next begins.
pub struct Wiring {
    q: Queues,
    /// Per member, per output port: its slot (`None`: nothing reads it).
    routes: Vec<Vec<Option<usize>>>,
    cursor: usize,
}

impl Wiring {
    /// Wires `members` (always passed in this order); `taps` are topics the caller reads
    /// itself ([`Wiring::published`]), so they are built even when no member reads them.
    /// Each output nobody reads is announced to its stepper ([`Stepper::unread`]).
    pub fn new(members: &mut [&mut dyn Routed], taps: &[&'static str]) -> Result<Wiring, WiringError> {
        let mut slots: Vec<Slot> = Vec::new();
        let mut routes = Vec::new();
        for (m, member) in members.iter().enumerate() {
            let mut mine = Vec::new();
            for (port, (topic, ty)) in member.outputs().into_iter().enumerate() {
                let slot = match slots.iter().position(|s| s.topic == topic) {
                    Some(i) => {
                        let (first, fport) = slots[i].maker;
                        if members[first].outputs()[fport].1 != ty {
                            return Err(WiringError::TypeClash { topic, first, second: m });
                        }
                        i
                    }
                    None => {
                        slots.push(Slot { topic, maker: (m, port), queue: member.new_queue(port), subscribers: Vec::new(), tapped: taps.contains(&topic), filled: false });
                        slots.len() - 1
                    }
                };
                mine.push(Some(slot));
            }
            routes.push(mine);
        }
        for (m, member) in members.iter().enumerate() {
            for (port, (topic, ty)) in member.inputs().into_iter().enumerate() {
                if let Some(slot) = slots.iter_mut().find(|s| s.topic == topic) {
                    let (first, fport) = slot.maker;
                    if members[first].outputs()[fport].1 != ty {
                        return Err(WiringError::TypeClash { topic, first, second: m });
                    }
                    slot.subscribers.push((m, port));
                }
            }
        }
        for (m, member) in members.iter_mut().enumerate() {
            for (port, topic) in member.outputs().into_iter().map(|(t, _)| t).enumerate() {
                let slot = routes[m][port].expect("every output has a slot");
                if slots[slot].subscribers.is_empty() && !slots[slot].tapped {
                    routes[m][port] = None;
                    member.unread(topic);
                }
            }
        }
        Ok(Wiring { q: Queues { slots, order: Vec::new() }, routes, cursor: 0 })
    }

    /// Starts a round: the last round's messages go.
    pub fn begin(&mut self, members: &mut [&mut dyn Routed]) {
        for s in self.q.slots.iter_mut().filter(|s| s.filled) {
            let (m, port) = s.maker;
            members[m].clear_queue(port, &mut *s.queue);
            s.filled = false;
        }
        self.q.order.clear();
        self.cursor = 0;
    }

    /// Collects what every member has written, then delivers until no message is left. A
    /// refused input ends the round with its error (in memory, one stepper refusing
    /// another's message is a bug).
    pub fn settle(&mut self, members: &mut [&mut dyn Routed]) -> Result<(), WiringError> {
        let refused = |member: usize| move |(topic, why): BadInput| WiringError::Refused { member, topic, why };
        for (m, member) in members.iter_mut().enumerate() {
            member.collect(&self.routes[m], &mut self.q).map_err(refused(m))?;
        }
        while self.cursor < self.q.order.len() {
            let (slot, i) = self.q.order[self.cursor];
            self.cursor += 1;
            for k in 0..self.q.slots[slot].subscribers.len() {
                let (m, port) = self.q.slots[slot].subscribers[k];
                members[m].deliver(port, &*self.q.slots[slot].queue, i);
                members[m].collect(&self.routes[m], &mut self.q).map_err(refused(m))?;
            }
        }
        // What nothing reads goes once the round is settled (steppers told of it build
        // none, so this is rarely more than a look at an empty buffer).
        for (m, member) in members.iter_mut().enumerate() {
            member.discard_unread(&self.routes[m]);
        }
        Ok(())
    }

    /// What was written on `def` this round, in order (empty if nothing writes it).
    pub fn published<M: 'static>(&self, def: &TopicDef<M>) -> &[M] {
        self.q.slots.iter().find(|s| s.topic == def.name).and_then(|s| s.queue.downcast_ref::<Vec<M>>()).map_or(&[], Vec::as_slice)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shepherd_msgs::std_msgs::msg::{Header, String as Text};

    const A: TopicDef<Text> = TopicDef::new("a", node_runtime::Qos::Reliable(1), "x", &[]);
    const B: TopicDef<Text> = TopicDef::new("b", node_runtime::Qos::Reliable(1), "x", &[]);
    const H: TopicDef<Header> = TopicDef::new("a", node_runtime::Qos::Reliable(1), "x", &[]);

    /// Writes each word it is given on `b` with a suffix; refuses "bad".
    #[derive(Default)]
    struct Echo {
        b: Vec<Text>,
        bad: Vec<BadInput>,
        told_unread: Vec<&'static str>,
        seen: Vec<String>,
    }
    impl Stepper for Echo {
        fn ports(p: &mut Ports<Self>) {
            p.input(&A, |s, m| {
                s.seen.push(m.data.clone());
                if m.data == "bad" {
                    s.bad.push((A.name, "refused".into()));
                } else {
                    s.b.push(Text { data: format!("{}!", m.data) });
                }
            })
            .output(&B, |s| &mut s.b);
        }
        fn bad(&mut self) -> &mut Vec<BadInput> {
            &mut self.bad
        }
        fn unread(&mut self, topic: &'static str) {
            self.told_unread.push(topic);
        }
    }

    /// Writes what it is told on `a`, and collects `b`.
    #[derive(Default)]
    struct Source {
        a: Vec<Text>,
        got: Vec<String>,
        bad: Vec<BadInput>,
    }
    impl Stepper for Source {
        fn ports(p: &mut Ports<Self>) {
            p.output(&A, |s| &mut s.a).input(&B, |s, m| {
                s.got.push(m.data.clone());
                // One echo back, once: the round must go on until nothing is left.
                if !m.data.ends_with("!!") {
                    s.a.push(Text { data: m.data.clone() });
                }
            });
        }
        fn bad(&mut self) -> &mut Vec<BadInput> {
            &mut self.bad
        }
    }

    fn text(s: &str) -> Text {
        Text { data: s.into() }
    }

    #[test]
    fn messages_go_to_every_reader_of_their_topic_until_none_is_left() {
        let (mut src, mut e1, mut e2) = (Member::new(Source::default()), Member::new(Echo::default()), Member::new(Echo::default()));
        let mut w = Wiring::new(&mut [&mut src, &mut e1, &mut e2], &[]).unwrap();
        src.stepper.a.push(text("x"));
        w.begin(&mut [&mut src, &mut e1, &mut e2]);
        w.settle(&mut [&mut src, &mut e1, &mut e2]).unwrap();
        // x reaches both echoes; each "x!" comes back and is sent again as "x!", which both
        // echo as "x!!", which the source takes without answering.
        assert_eq!(e1.stepper.seen, ["x", "x!", "x!"]);
        assert_eq!(e2.stepper.seen, ["x", "x!", "x!"]);
        assert_eq!(src.stepper.got, ["x!", "x!", "x!!", "x!!", "x!!", "x!!"]);
        // The round's messages, in the order written.
        let b: Vec<_> = w.published(&B).iter().map(|m| m.data.as_str()).collect();
        assert_eq!(b, ["x!", "x!", "x!!", "x!!", "x!!", "x!!"]);
        w.begin(&mut [&mut src, &mut e1, &mut e2]);
        assert!(w.published(&B).is_empty() && w.published(&A).is_empty());
    }

    #[test]
    fn an_output_nobody_reads_is_announced_and_never_queued() {
        let mut e = Member::new(Echo::default());
        let mut src = Member::new(Source::default());
        // Wired with the echo alone, its `b` has no reader.
        let mut w = Wiring::new(&mut [&mut e], &[]).unwrap();
        assert_eq!(e.stepper.told_unread, ["b"]);
        e.stepper.b.push(text("dropped"));
        w.settle(&mut [&mut e]).unwrap();
        assert!(e.stepper.b.is_empty(), "the unread buffer is emptied");
        assert!(w.published(&B).is_empty());
        // A tap counts as a reader.
        let mut e = Member::new(Echo::default());
        let w = Wiring::new(&mut [&mut src, &mut e], &["b"]).unwrap();
        assert!(e.stepper.told_unread.is_empty());
        drop(w);
    }

    #[test]
    fn a_refused_message_ends_the_round_naming_member_and_topic() {
        let (mut src, mut e) = (Member::new(Source::default()), Member::new(Echo::default()));
        let mut w = Wiring::new(&mut [&mut src, &mut e], &[]).unwrap();
        src.stepper.a.push(text("bad"));
        let err = w.settle(&mut [&mut src, &mut e]).unwrap_err();
        assert_eq!(err, WiringError::Refused { member: 1, topic: "a", why: "refused".into() });
    }

    #[test]
    fn one_topic_with_two_types_is_refused() {
        struct Odd {
            h: Vec<Header>,
            bad: Vec<BadInput>,
        }
        impl Stepper for Odd {
            fn ports(p: &mut Ports<Self>) {
                p.output(&H, |s| &mut s.h);
            }
            fn bad(&mut self) -> &mut Vec<BadInput> {
                &mut self.bad
            }
        }
        let mut src = Member::new(Source::default());
        let mut odd = Member::new(Odd { h: Vec::new(), bad: Vec::new() });
        let err = Wiring::new(&mut [&mut src, &mut odd], &[]).err().unwrap();
        assert_eq!(err, WiringError::TypeClash { topic: "a", first: 0, second: 1 });
    }
}
