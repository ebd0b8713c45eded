//! The `bag_recorder` node: records every topic of the graph as it appears (or the given ones) into a
//! rosbag2 MCAP bag, storing each sample's bytes as they arrived. SIGINT or SIGTERM finishes
//! the bag (summary, indexes, metadata.yaml). Killed outright (SIGKILL, power loss), the bag
//! keeps every closed chunk; `shepherd bag recover` rebuilds its summary and metadata.yaml.

use std::collections::BTreeMap;
use std::time::Duration;

use node_runtime::raw::{raw_reader, ros_type_name, EndpointQos, RawReader};
use node_runtime::{node_parameters, run_node, NodeParameters, Started};
use rosbag::{BagWriter, OfferedQos, TopicInfo};
use rustdds::policy::{Durability, Reliability};

node_parameters! {
    /// Parameters of the bag_recorder node.
    pub struct RecorderNodeParams {
        /// Follow /clock for log stamps.
        pub use_sim_time: bool = false,
        /// Bag directory to create (must not exist).
        pub output: String = "bags/recording".into(),
        /// Topics to record; empty records every topic that appears.
        pub topics: Vec<String> = Vec::new(),
        /// Look for new topics this often, s.
        pub discovery_period_s: f64 = 0.25,
        /// Samples per topic the recorder may fall behind by (between two polls) before it
        /// loses the oldest; its memory is bounded by this many samples per topic.
        pub depth: i32 = 2000,
        /// Close an MCAP chunk at this many KiB of messages (killed outright, the recorder
        /// loses at most the chunk it was filling).
        pub chunk_size_kib: i32 = 1024,
        /// Check the readers this often, ms.
        pub poll_period_ms: i32 = 5,
    }
}

impl NodeParameters for RecorderNodeParams {
    fn validate(&self) -> Result<(), String> {
        node_runtime::params::in_ranges(&[
            ("discovery_period_s", self.discovery_period_s, 1e-3, node_runtime::params::MAX_SECONDS),
            ("depth", f64::from(self.depth), 1.0, f64::from(1 << 24)),
            ("chunk_size_kib", f64::from(self.chunk_size_kib), 1.0, f64::from(1 << 20)),
            ("poll_period_ms", f64::from(self.poll_period_ms), 1.0, 60_000.0),
        ])?;
        if self.output.is_empty() {
            return Err("output must name a bag directory".into());
        }
        // A name that can be no topic would silently record nothing of it.
        for t in &self.topics {
            node_runtime::args::validate_topic_name(t).map_err(|why| format!("topics: {why}"))?;
        }
        Ok(())
    }
}

fn nanos(t: rustdds::Timestamp) -> u64 {
    let ticks = t.to_ticks();
    (ticks >> 32) * 1_000_000_000 + (((ticks & 0xffff_ffff) * 1_000_000_000) >> 32)
}

struct Recorded {
    topic: String,
    reader: RawReader,
}

/// Runs the recorder node (the `bag_recorder` executable).
pub fn main() {
    run_node("bag_recorder", &[], |Started { ros, params: p, .. }: Started<RecorderNodeParams>| async move {
        let mut bag = BagWriter::create_with(std::path::Path::new(&p.output), p.chunk_size_kib as u64 * 1024)?;
        log::info!("recording to {}", p.output);
        let dp = ros.context.domain_participant();
        let shutdown = ros.shutdown_signal();
        tokio::pin!(shutdown);
        let mut readers: Vec<Recorded> = Vec::new();
        // The last sequence number taken from each writer of each topic: a gap is samples
        // the recorder never got (lost on the wire, or pushed out of its reader's cache).
        let mut last_seq: BTreeMap<(String, rustdds::GUID), i64> = BTreeMap::new();
        let mut lost: BTreeMap<String, u64> = BTreeMap::new();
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
                    let Some(type_name) = ros_type_name(&t.type_name) else {
                        log::warn!("topic {name} has a non-ROS type name '{}'; not recorded", t.type_name);
                        seen.insert(name, String::new());
                        continue;
                    };
                    let reliable = matches!(t.reliability, Some(Reliability::Reliable { .. }));
                    let transient_local = matches!(t.durability, Some(Durability::TransientLocal));
                    let qos = EndpointQos {
                        reliable,
                        transient_local,
                        depth: (!reliable).then_some(p.depth),
                        // A reader's cache keeps even the samples taken from it, up to this
                        // (RustDDS: 64 unless told); more would grow with the recording.
                        max_samples: Some(p.depth),
                        max_blocking_ms: 100,
                    };
                    let reader = raw_reader(&dp, &t.topic_name, &t.type_name, &qos.policies());
                    match reader {
                        Ok(reader) => {
                            if let Err(e) = ros.announce_endpoints(&[reader.guid()], &[]) {
                                log::warn!("the reader of {name} is not announced in ros_discovery_info: {e}");
                            }
                            let schema = shepherd_msgs::schema_of_topic(&type_name, &name).unwrap_or("");
                            if schema.is_empty() {
                                log::warn!("no definition of {type_name} here: {name} is recorded without a schema");
                            }
                            bag.add_topic(TopicInfo { name: name.clone(), type_name: type_name.clone(), qos: OfferedQos { reliable, transient_local, depth: 0 } }, schema)?;
                            log::info!("recording {name} ({type_name})");
                            readers.push(Recorded { topic: name.clone(), reader });
                        }
                        Err(e) => log::error!("cannot subscribe {name}: {e}"),
                    }
                    seen.insert(name, type_name);
                }
            }
            for r in &readers {
                r.reader.drain_read_notifications();
                while let Ok(Some(dcc)) = r.reader.try_take_one() {
                    let seq = i64::from(dcc.sequence_number);
                    if let Some(prev) = last_seq.insert((r.topic.clone(), dcc.writer_guid), seq) {
                        if seq > prev + 1 {
                            *lost.entry(r.topic.clone()).or_default() += (seq - prev - 1) as u64;
                        }
                    }
                    let publish = dcc.source_timestamp().map(nanos).unwrap_or(0);
                    let data = dcc.into_value().to_serialized();
                    // Receive time, like ros2 bag record: the system clock, or /clock with use_sim_time.
                    let now = ros.clock.now_nanos().max(0) as u64;
                    if let Err(e) = bag.write(&r.topic, now, if publish == 0 { now } else { publish }, &data) {
                        // A full disk (or another write error): say so and what is kept,
                        // and end; the game goes on without the recorder.
                        anyhow::bail!("recording stopped: {e}; the bag {} keeps what its complete chunks hold (of {} messages written, those before the last chunk; `shepherd bag info` / `shepherd bag recover` read it); the rest of the game is not recorded", p.output, bag.message_count());
                    }
                }
            }
        }
        let n = bag.message_count();
        // What was lost is said, not silently missing: in the metadata and the log.
        let total_lost: u64 = lost.values().sum();
        bag.set_custom_data("lost_samples", &total_lost.to_string());
        for (topic, k) in &lost {
            bag.set_custom_data(&format!("lost_samples{topic}"), &k.to_string());
        }
        let dir = bag.finish()?;
        if total_lost > 0 {
            log::warn!("bag {}: {total_lost} samples never reached the recorder (sequence gaps: {}); counted in its metadata's custom_data", dir.display(), lost.iter().map(|(t, k)| format!("{t} {k}")).collect::<Vec<_>>().join(", "));
        }
        log::info!("bag {} complete: {n} messages", dir.display());
        Ok::<(), anyhow::Error>(())
    });
}
