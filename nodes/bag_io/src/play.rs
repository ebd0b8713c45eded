//! Bag playback (`shepherd play BAG`): publishes a bag's messages on the DDS graph as they were recorded,
//! like `ros2 bag play`: scheduled by log time (scaled by `--rate`), each topic with the QoS
//! its writer offered, the stored bytes as they are (no decode and re-encode), and with
//! `--clock` a `/clock` (rosgraph_msgs/Clock, best effort as rclcpp's ClockQoS) carrying the
//! bag's time so nodes with `use_sim_time` follow the recording; the recorded `/clock` is
//! then left out, so only one clock is ever published.

use anyhow::{anyhow, Result};
use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

use node_runtime::raw::{dds_topic_name, dds_type_name, raw_writer, EndpointQos, RawCdr, RawWriter};
use rosbag::{BagContents, TopicInfo};
use shepherd_msgs::builtin_interfaces::msg::Time;
use shepherd_msgs::rosgraph_msgs::msg::Clock;

/// How to play a bag (`shepherd play`'s options).
#[derive(Clone, Debug)]
pub struct PlayOptions {
    pub rate: f64,
    pub clock_hz: Option<f64>,
    /// Empty: every topic.
    pub topics: Vec<String>,
    pub start_offset_s: f64,
    pub duration_s: Option<f64>,
    pub looping: bool,
    pub wait_for_subscribers_s: f64,
}

impl Default for PlayOptions {
    fn default() -> Self {
        PlayOptions { rate: 1.0, clock_hz: None, topics: Vec::new(), start_offset_s: 0.0, duration_s: None, looping: false, wait_for_subscribers_s: 1.0 }
    }
}

#[derive(Clone, Debug)]
pub struct PlayReport {
    pub published: u64,
    pub topics: usize,
    pub wall_s: f64,
    pub interrupted: bool,
}

/// What to publish: (index into `contents.messages`, bag time of the message, ns), in
/// log-time order (ties in file order), from the start offset on, for the duration.
pub fn schedule(contents: &BagContents, opts: &PlayOptions) -> Result<(u64, Vec<(usize, u64)>)> {
    if !(opts.rate > 0.0 && opts.rate.is_finite()) {
        return Err(anyhow!("--rate must be a positive number (got {})", opts.rate));
    }
    if !(opts.start_offset_s >= 0.0 && opts.start_offset_s.is_finite()) {
        return Err(anyhow!("--start-offset must be >= 0 s (got {})", opts.start_offset_s));
    }
    if let Some(d) = opts.duration_s {
        if !(d > 0.0 && d.is_finite()) {
            return Err(anyhow!("--duration must be a positive number of seconds (got {d})"));
        }
    }
    for t in &opts.topics {
        if contents.topic(t).is_none() {
            let have: Vec<&str> = contents.topics.iter().map(|t| t.name.as_str()).collect();
            return Err(anyhow!("topic {t} is not in the bag (it has {})", have.join(", ")));
        }
    }
    let first = contents.messages.iter().map(|m| m.log_time).min().unwrap_or(0);
    let start = first + (opts.start_offset_s * 1e9) as u64;
    let end = opts.duration_s.map(|d| start + (d * 1e9) as u64);
    let skip_clock = opts.clock_hz.is_some();
    let mut out: Vec<(usize, u64)> = contents
        .messages
        .iter()
        .enumerate()
        .filter(|(_, m)| m.log_time >= start && end.is_none_or(|e| m.log_time <= e))
        .filter(|(_, m)| if opts.topics.is_empty() { !(skip_clock && m.topic == "/clock") } else { opts.topics.contains(&m.topic) })
        .map(|(k, m)| (k, m.log_time))
        .collect();
    out.sort_by_key(|(k, t)| (*t, *k));
    if out.is_empty() {
        let last = contents.messages.iter().map(|m| m.log_time).max().unwrap_or(first);
        return Err(anyhow!("nothing to play: no message of the chosen topics from {:.3} s into the bag on (it spans {:.3} s)", opts.start_offset_s, (last - first) as f64 * 1e-9));
    }
    Ok((start, out))
}

/// The most messages a second the player publishes, whatever `--rate` asks: RustDDS
/// writers drop acknowledged samples only at their cache cleaning, every 6 s, so a player
/// publishing without bound holds all it wrote in those 6 s (a 1-ms span looped at 100x
/// grew by 700 MB in 4 s). 20 000 a second is 46 times a recorded game's rate.
pub const MAX_MESSAGES_PER_S: f64 = 20_000.0;

/// The bytes of history a player's writer may keep per topic: its depth is as many of the
/// topic's largest messages as fit, at most 1000 (a loop of large static markers kept
/// 1000 of them per writer: 1 GB).
pub const WRITER_HISTORY_BYTES: usize = 16 << 20;

/// The history depth of a writer of messages of at most `largest` bytes.
pub fn history_depth(largest: usize) -> i32 {
    (WRITER_HISTORY_BYTES / largest.max(1)).clamp(1, 1000) as i32
}

fn writer_for(dp: &rustdds::DomainParticipant, t: &TopicInfo, largest: usize) -> Result<RawWriter> {
    let dds = dds_type_name(&t.type_name).ok_or_else(|| anyhow!("topic {} has no ROS type name ('{}'); cannot play it", t.name, t.type_name))?;
    let depth = history_depth(largest);
    let qos = EndpointQos { reliable: t.qos.reliable, transient_local: t.qos.transient_local, depth: Some(depth), max_samples: Some(depth), max_blocking_ms: 1000 };
    Ok(raw_writer(dp, &dds_topic_name(&t.name), &dds, &qos.policies())?)
}

/// Plays the bag until its end (or Ctrl-C; with `looping`, until Ctrl-C).
pub async fn play(bag: &Path, opts: &PlayOptions) -> Result<PlayReport> {
    let contents = rosbag::read_bag(bag)?;
    for w in &contents.warnings {
        eprintln!("warning: {w}");
    }
    for d in &contents.damage {
        eprintln!("warning: {d}; playing what is readable");
    }
    let (start, plan) = schedule(&contents, opts)?;
    let ros = node_runtime::RosNode::plain("shepherd_play")?;
    let dp = ros.context.domain_participant();
    // Each played topic's largest message, in one pass: its writer's history depth.
    let mut largest: BTreeMap<&str, usize> = BTreeMap::new();
    for &(k, _) in &plan {
        let m = &contents.messages[k];
        let l = largest.entry(m.topic.as_str()).or_insert(1);
        *l = (*l).max(m.data.len());
    }
    let mut writers: BTreeMap<String, RawWriter> = BTreeMap::new();
    for (topic, size) in largest {
        let info = contents.topic(topic).ok_or_else(|| anyhow!("no channel for {topic}"))?;
        writers.insert(topic.to_string(), writer_for(&dp, info, size)?);
    }
    let clock = match opts.clock_hz {
        Some(hz) if !(hz > 0.0 && hz.is_finite()) => return Err(anyhow!("--clock rate must be a positive number of Hz (got {hz})")),
        Some(hz) => {
            // rclcpp's ClockQoS, as `ros2 bag play --clock` publishes it.
            let qos = EndpointQos { reliable: false, transient_local: false, depth: Some(1), max_samples: None, max_blocking_ms: 0 };
            let w = raw_writer(&dp, &dds_topic_name(node_runtime::CLOCK_TOPIC), &dds_type_name("rosgraph_msgs/msg/Clock").expect("a ROS type name"), &qos.policies())?;
            Some((w, Duration::from_secs_f64(1.0 / hz)))
        }
        None => None,
    };
    // The writers are the player node's, in ros_discovery_info.
    use rustdds::RTPSEntity;
    let guids: Vec<rustdds::GUID> = writers.values().map(|w| w.guid()).chain(clock.as_ref().map(|(w, _)| w.guid())).collect();
    ros.announce_endpoints(&[], &guids)?;
    tokio::time::sleep(Duration::from_secs_f64(opts.wait_for_subscribers_s.max(0.0))).await;
    let t0 = Instant::now();
    let mut published = 0u64;
    let mut bad_encoding: BTreeMap<String, u64> = BTreeMap::new();
    let ctrl_c = tokio::signal::ctrl_c();
    tokio::pin!(ctrl_c);
    let mut interrupted = false;
    'outer: loop {
        let pass_start = Instant::now();
        let at = |bag_ns: u64| pass_start + Duration::from_secs_f64((bag_ns - start) as f64 * 1e-9 / opts.rate);
        let bag_time_now = |now: Instant| start + ((now - pass_start).as_secs_f64() * opts.rate * 1e9) as u64;
        let mut next_clock = Instant::now();
        for &(k, t) in &plan {
            let due = at(t);
            // Publish /clock ticks (and wait) until the message is due.
            loop {
                let now = Instant::now();
                if let Some((w, period)) = &clock {
                    if now >= next_clock {
                        let ns = bag_time_now(now).min(t);
                        let c = Clock { clock: Time::from_nanos(ns as i64) };
                        let _ = w.async_write(RawCdr::cdr_le(node_runtime::raw::encode(&c)), None).await;
                        next_clock = now + *period;
                    }
                }
                if now >= due {
                    break;
                }
                let wake = clock.as_ref().map_or(due, |_| due.min(next_clock));
                tokio::select! {
                    _ = &mut ctrl_c => { interrupted = true; break 'outer; }
                    _ = tokio::time::sleep_until(wake.into()) => {}
                }
            }
            // The publishing rate's cap (a burst of 1000 allowed).
            let allowed = MAX_MESSAGES_PER_S * t0.elapsed().as_secs_f64() + 1000.0;
            if published as f64 > allowed {
                let wait = Duration::from_secs_f64((published as f64 - allowed) / MAX_MESSAGES_PER_S);
                tokio::select! {
                    _ = &mut ctrl_c => { interrupted = true; break 'outer; }
                    _ = tokio::time::sleep(wait) => {}
                }
            }
            let m = &contents.messages[k];
            let Some(raw) = RawCdr::from_serialized(&m.data) else {
                *bad_encoding.entry(m.topic.clone()).or_default() += 1;
                continue;
            };
            let w = &writers[&m.topic];
            if let Err(e) = w.async_write(raw, None).await {
                log::error!("cannot publish on {}: {e:?}", m.topic);
                continue;
            }
            published += 1;
            // Let Ctrl-C and the DDS side run between messages: a bag whose messages are all
            // due (a short --duration, a high --rate) is published in a loop that never
            // waits, and on this single-threaded runtime it ignored SIGINT.
            tokio::select! {
                biased;
                _ = &mut ctrl_c => { interrupted = true; break 'outer; }
                _ = tokio::task::yield_now() => {}
            }
        }
        if !opts.looping {
            break;
        }
    }
    for (topic, n) in bad_encoding {
        eprintln!("warning: {n} messages on {topic} are not little-endian plain CDR; they were not played");
    }
    // Let reliable writers deliver their last samples.
    tokio::time::sleep(Duration::from_millis(500)).await;
    let topics = writers.len();
    node_runtime::ros::quiet_teardown((writers, clock, ros));
    Ok(PlayReport { published, topics, wall_s: t0.elapsed().as_secs_f64(), interrupted })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rosbag::{OfferedQos, StoredMessage};

    fn bag() -> BagContents {
        let qos = OfferedQos { reliable: true, transient_local: false, depth: 0 };
        let topics = ["/a", "/b", "/clock"].iter().map(|n| TopicInfo { name: n.to_string(), type_name: "std_msgs/msg/Header".into(), qos }).collect();
        // File order is not log-time order across topics (the recorder drains per topic).
        let times = [("/a", 5), ("/a", 30), ("/b", 10), ("/b", 20), ("/clock", 15), ("/a", 40)];
        let messages = times.iter().map(|(t, s)| StoredMessage { topic: t.to_string(), type_name: String::new(), sequence: 0, log_time: 1_000 + s * 1_000_000_000, publish_time: 0, data: vec![0, 1, 0, 0] }).collect();
        BagContents { topics, messages, ..Default::default() }
    }

    #[test]
    fn schedules_by_log_time_from_the_offset_for_the_duration() {
        let b = bag();
        let (start, plan) = schedule(&b, &PlayOptions::default()).unwrap();
        assert_eq!(start, 5_000_001_000);
        let times: Vec<u64> = plan.iter().map(|(_, t)| (t - 1_000) / 1_000_000_000).collect();
        assert_eq!(times, vec![5, 10, 15, 20, 30, 40]);
        let (_, plan) = schedule(&b, &PlayOptions { start_offset_s: 10.0, duration_s: Some(15.0), ..Default::default() }).unwrap();
        let times: Vec<u64> = plan.iter().map(|(_, t)| (t - 1_000) / 1_000_000_000).collect();
        assert_eq!(times, vec![15, 20, 30], "from first + 10 s to first + 25 s");
        // With --clock the recorded /clock is replaced by the player's.
        let (_, plan) = schedule(&b, &PlayOptions { clock_hz: Some(40.0), ..Default::default() }).unwrap();
        assert!(plan.iter().all(|(k, _)| b.messages[*k].topic != "/clock"));
        let (_, plan) = schedule(&b, &PlayOptions { topics: vec!["/b".into()], ..Default::default() }).unwrap();
        assert_eq!(plan.len(), 2);
        // Nothing left to play (which --loop would replay at full speed for ever) is an error.
        let e = schedule(&b, &PlayOptions { start_offset_s: 100.0, looping: true, ..Default::default() }).unwrap_err().to_string();
        assert!(e.contains("nothing to play") && e.contains("spans 35.000 s"), "{e}");
    }

    #[test]
    fn bad_options_are_named() {
        let b = bag();
        let e = schedule(&b, &PlayOptions { rate: 0.0, ..Default::default() }).unwrap_err().to_string();
        assert!(e.contains("--rate"), "{e}");
        let e = schedule(&b, &PlayOptions { topics: vec!["/nope".into()], ..Default::default() }).unwrap_err().to_string();
        assert!(e.contains("/nope") && e.contains("/a"), "{e}");
        let e = schedule(&b, &PlayOptions { duration_s: Some(f64::NAN), ..Default::default() }).unwrap_err().to_string();
        assert!(e.contains("--duration"), "{e}");
    }

}
