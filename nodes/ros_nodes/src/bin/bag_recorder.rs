//! `bag_recorder`: records every topic of the graph as it appears (or the given ones) into a
//! rosbag2 MCAP bag, storing each sample's bytes as they arrived. SIGINT or SIGTERM finishes
//! the bag (summary, indexes, metadata.yaml). Killed outright (SIGKILL, power loss), the bag
//! keeps every closed chunk; `shepherd bag recover` rebuilds its summary and metadata.yaml.

use std::collections::BTreeMap;
use std::time::Duration;

use node_runtime::raw::{RawAdapter, RawCdr};
use node_runtime::{node_parameters, NodeParameters, RosNode};
use ros_nodes::run_node;
use rosbag::{BagWriter, OfferedQos, TopicInfo};
use rustdds::no_key::SimpleDataReader;
use rustdds::policy::{Durability, History, Reliability};
use rustdds::{QosPolicyBuilder, TopicKind};

node_parameters! {
    /// Parameters of the bag_recorder node.
    pub struct RecorderParams {
        /// Follow /clock for log stamps.
        pub use_sim_time: bool = false,
        /// Bag directory to create (must not exist).
        pub output: String = "bags/recording".into(),
        /// Topics to record; empty records every topic that appears.
        pub topics: Vec<String> = Vec::new(),
        /// Look for new topics this often, s.
        pub discovery_period_s: f64 = 0.25,
        /// Reader history per topic for best-effort topics (reliable topics keep all).
        pub depth: i32 = 1000,
        /// Close an MCAP chunk at this many KiB of messages (killed outright, the recorder
        /// loses at most the chunk it was filling).
        pub chunk_size_kib: i32 = 1024,
        /// Check the readers this often, ms.
        pub poll_period_ms: i32 = 5,
    }
}

impl NodeParameters for RecorderParams {
    fn validate(&self) -> Result<(), String> {
        node_runtime::params::positive(&[("discovery_period_s", self.discovery_period_s), ("depth", f64::from(self.depth)), ("chunk_size_kib", f64::from(self.chunk_size_kib)), ("poll_period_ms", f64::from(self.poll_period_ms))])?;
        if self.output.is_empty() {
            return Err("output must name a bag directory".into());
        }
        Ok(())
    }
}

/// `pkg::msg::dds_::Type_` -> `pkg/msg/Type`.
fn ros_type(dds: &str) -> Option<String> {
    let mut parts = dds.split("::");
    let (pkg, kind, dds_, name) = (parts.next()?, parts.next()?, parts.next()?, parts.next()?);
    (dds_ == "dds_" && parts.next().is_none()).then(|| format!("{pkg}/{kind}/{}", name.trim_end_matches('_')))
}

fn nanos(t: rustdds::Timestamp) -> u64 {
    let ticks = t.to_ticks();
    (ticks >> 32) * 1_000_000_000 + (((ticks & 0xffff_ffff) * 1_000_000_000) >> 32)
}

struct Recorded {
    topic: String,
    reader: SimpleDataReader<RawCdr, RawAdapter>,
}

fn main() {
    run_node("bag_recorder", || async {
        let (mut ros, p) = RosNode::init::<RecorderParams>("bag_recorder", |p| p.use_sim_time)?;
        let _params = ros.serve_parameters(&p, &[])?;
        let mut bag = BagWriter::create_with(std::path::Path::new(&p.output), p.chunk_size_kib as u64 * 1024)?;
        if let Some(task) = ros.clock_task()? {
            tokio::spawn(task);
        }
        log::info!("recording to {}", p.output);
        let dp = ros.context.domain_participant();
        let shutdown = ros.shutdown_signal();
        tokio::pin!(shutdown);
        let mut readers: Vec<Recorded> = Vec::new();
        let mut seen: BTreeMap<String, String> = BTreeMap::new();
        let mut poll = tokio::time::interval(Duration::from_millis(p.poll_period_ms as u64));
        poll.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        let mut next_discovery = std::time::Instant::now();
        loop {
            tokio::select! {
                _ = &mut shutdown => break,
                _ = poll.tick() => {}
            }
            if std::time::Instant::now() >= next_discovery {
                next_discovery = std::time::Instant::now() + Duration::from_secs_f64(p.discovery_period_s);
                for w in dp.discovered_writers() {
                    let t = &w.publication_topic_data;
                    let Some(name) = t.topic_name.strip_prefix("rt/").map(|n| format!("/{n}")) else { continue };
                    if seen.contains_key(&name) || !(p.topics.is_empty() || p.topics.contains(&name)) {
                        continue;
                    }
                    let Some(type_name) = ros_type(&t.type_name) else {
                        log::warn!("topic {name} has a non-ROS type name '{}'; not recorded", t.type_name);
                        seen.insert(name, String::new());
                        continue;
                    };
                    let reliable = matches!(t.reliability, Some(Reliability::Reliable { .. }));
                    let transient_local = matches!(t.durability, Some(Durability::TransientLocal));
                    let qos = QosPolicyBuilder::new()
                        .reliability(if reliable { Reliability::Reliable { max_blocking_time: rustdds::Duration::from_millis(100) } } else { Reliability::BestEffort })
                        .durability(if transient_local { Durability::TransientLocal } else { Durability::Volatile })
                        .history(if reliable { History::KeepAll } else { History::KeepLast { depth: p.depth } })
                        // RustDDS caps a keep-all topic cache at 64 samples unless told otherwise;
                        // room for a second of a fast topic between two polls.
                        .resource_limits(rustdds::policy::ResourceLimits { max_samples: 1 << 20, max_instances: 1, max_samples_per_instance: 1 << 20 })
                        .build();
                    let topic = dp.create_topic(t.topic_name.clone(), t.type_name.clone(), &qos, TopicKind::NoKey);
                    let reader = topic.and_then(|topic| dp.create_subscriber(&qos).and_then(|s| s.create_simple_datareader_no_key::<RawCdr, RawAdapter>(&topic, Some(qos.clone()))));
                    match reader {
                        Ok(reader) => {
                            let schema = shepherd_msgs::schema_of(&type_name).unwrap_or("");
                            if schema.is_empty() {
                                log::warn!("no definition of {type_name} here: {name} is recorded without a schema");
                            }
                            bag.add_topic(TopicInfo { name: name.clone(), type_name: type_name.clone(), qos: OfferedQos { reliable, transient_local, depth: 0 } }, schema)?;
                            log::info!("recording {name} ({type_name})");
                            readers.push(Recorded { topic: name.clone(), reader });
                        }
                        Err(e) => log::error!("cannot subscribe {name}: {e:?}"),
                    }
                    seen.insert(name, type_name);
                }
            }
            for r in &readers {
                r.reader.drain_read_notifications();
                while let Ok(Some(dcc)) = r.reader.try_take_one() {
                    let publish = dcc.source_timestamp().map(nanos).unwrap_or(0);
                    let raw = dcc.into_value();
                    let mut data = raw.rep_id.to_bytes().to_vec();
                    data.extend_from_slice(&[0, 0]);
                    data.extend_from_slice(&raw.body);
                    // Receive time, like ros2 bag record: the system clock, or /clock with use_sim_time.
                    let now = ros.clock.now_nanos().max(0) as u64;
                    bag.write(&r.topic, now, if publish == 0 { now } else { publish }, &data)?;
                }
            }
        }
        let n = bag.message_count();
        let dir = bag.finish()?;
        log::info!("bag {} complete: {n} messages", dir.display());
        Ok(())
    });
}
