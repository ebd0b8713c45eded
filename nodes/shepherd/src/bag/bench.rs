//! `shepherd bag bench`: the recorder's throughput.
//!
//! - Storage path: the rosbag writer against a bare `mcap` crate writer with the same options
//!   (zstd, 1 MiB chunks, statistics and indexes), side by side in one run, N messages of S
//!   bytes each.
//! - Over DDS: a `bag_recorder` process records one topic while this process publishes
//!   100-byte `std_msgs/msg/String` samples at a target rate (reliable, keep all: the writer
//!   blocks rather than drops); after a clean stop the bag must hold every message.

use anyhow::{anyhow, bail, Context, Result};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

use node_runtime::raw::{raw_writer, EndpointQos, RawCdr};
use rosbag::{BagWriter, OfferedQos, TopicInfo, DEFAULT_CHUNK_SIZE};

#[derive(Clone, Debug, Serialize)]
pub struct StorageFigures {
    pub messages: usize,
    pub message_bytes: usize,
    /// Best of the repeats, messages per second.
    pub bag_writer_msgs_per_s: f64,
    pub bare_mcap_msgs_per_s: f64,
    pub ratio: f64,
}

fn payload(k: usize, size: usize) -> Vec<u8> {
    // A CDR string sample: header, length, text, NUL; varied text so zstd has work to do.
    let text_len = size.saturating_sub(9).max(1);
    let mut d = vec![0, 1, 0, 0];
    d.extend_from_slice(&((text_len + 1) as u32).to_le_bytes());
    let mut x = k as u64 | 1;
    d.extend((0..text_len).map(|_| {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        b'a' + (x % 26) as u8
    }));
    d.push(0);
    d
}

fn bare_mcap(path: &Path, msgs: &[Vec<u8>]) -> Result<f64> {
    let t0 = Instant::now();
    let file = std::io::BufWriter::with_capacity(4096, std::fs::File::create(path)?);
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .compression(Some(mcap::Compression::Zstd))
        .chunk_size(Some(DEFAULT_CHUNK_SIZE))
        .emit_statistics(true)
        .emit_message_indexes(true)
        .emit_summary_offsets(true)
        .create(file)?;
    let schema = w.add_schema("std_msgs/msg/String", "ros2msg", b"string data\n")?;
    let ch = w.add_channel(schema, "/bench", "cdr", &BTreeMap::new())?;
    for (k, m) in msgs.iter().enumerate() {
        let t = 1_000_000 + k as u64 * 10_000;
        w.write_to_known_channel(&mcap::records::MessageHeader { channel_id: ch, sequence: k as u32, log_time: t, publish_time: t }, m)?;
    }
    w.finish()?;
    Ok(msgs.len() as f64 / t0.elapsed().as_secs_f64())
}

fn bag_writer(dir: &Path, msgs: &[Vec<u8>]) -> Result<f64> {
    let t0 = Instant::now();
    let mut w = BagWriter::create(dir)?;
    w.add_topic(TopicInfo { name: "/bench".into(), type_name: "std_msgs/msg/String".into(), qos: OfferedQos { reliable: true, transient_local: false, depth: 0 } }, "string data\n")?;
    for (k, m) in msgs.iter().enumerate() {
        let t = 1_000_000 + k as u64 * 10_000;
        w.write("/bench", t, t, m)?;
    }
    w.finish()?;
    Ok(msgs.len() as f64 / t0.elapsed().as_secs_f64())
}

/// Storage path against a bare mcap writer, alternating, best of `repeats` each.
pub fn storage(n: usize, size: usize, repeats: usize, scratch: &Path) -> Result<StorageFigures> {
    let msgs: Vec<Vec<u8>> = (0..n).map(|k| payload(k, size)).collect();
    let (mut bag, mut bare) = (0.0f64, 0.0f64);
    for r in 0..repeats.max(1) {
        let dir = scratch.join(format!("bag{r}"));
        let _ = std::fs::remove_dir_all(&dir);
        let file = scratch.join(format!("bare{r}.mcap"));
        if r % 2 == 0 {
            bare = bare.max(bare_mcap(&file, &msgs)?);
            bag = bag.max(bag_writer(&dir, &msgs)?);
        } else {
            bag = bag.max(bag_writer(&dir, &msgs)?);
            bare = bare.max(bare_mcap(&file, &msgs)?);
        }
        let _ = std::fs::remove_dir_all(&dir);
        let _ = std::fs::remove_file(&file);
    }
    Ok(StorageFigures { messages: n, message_bytes: msgs[0].len(), bag_writer_msgs_per_s: bag, bare_mcap_msgs_per_s: bare, ratio: bag / bare })
}

#[derive(Clone, Debug, Serialize)]
pub struct DdsFigures {
    pub target_msgs_per_s: f64,
    pub sent: usize,
    /// Rate the publisher achieved (reliable keep-all writers block when the reader lags).
    pub achieved_msgs_per_s: f64,
    pub recorded: u64,
    pub lost: i64,
}

/// One DDS run: publish `n` messages at `rate` to a `bag_recorder` child; count the bag.
pub async fn dds(recorder: &Path, n: usize, size: usize, rate: f64, scratch: &Path) -> Result<DdsFigures> {
    let out = scratch.join(format!("dds-{}", rate as u64));
    let _ = std::fs::remove_dir_all(&out);
    let mut child = tokio::process::Command::new(recorder)
        .args(["--ros-args", "-p", &format!("output:={}", out.display()), "-p", "topics:=[/bench]", "-p", "discovery_period_s:=0.05", "-p", &format!("depth:={}", n + 1)])
        .stderr(std::process::Stdio::piped())
        .kill_on_drop(true)
        .spawn()
        .with_context(|| format!("cannot start {}", recorder.display()))?;
    let ros = node_runtime::RosNode::plain("shepherd_bag_bench")?;
    let dp = ros.context.domain_participant();
    // Keep every unacknowledged sample for repair (RustDDS evicts past 8192 by default).
    let qos = EndpointQos { reliable: true, transient_local: false, depth: None, max_samples: Some(n as i32 + 1), max_blocking_ms: 2000 };
    let writer = raw_writer(&dp, "rt/bench", "std_msgs::msg::dds_::String_", &qos.policies())?;
    // Wait until the recorder has subscribed (it says so), then for the match to settle.
    use tokio::io::AsyncBufReadExt;
    let mut lines = tokio::io::BufReader::new(child.stderr.take().expect("piped")).lines();
    let subscribed = tokio::time::timeout(Duration::from_secs(15), async {
        while let Ok(Some(l)) = lines.next_line().await {
            if l.contains("recording /bench") {
                return true;
            }
        }
        false
    });
    if !subscribed.await.unwrap_or(false) {
        bail!("the recorder did not subscribe to /bench within 15 s");
    }
    tokio::spawn(async move { while let Ok(Some(_)) = lines.next_line().await {} });
    tokio::time::sleep(Duration::from_millis(500)).await;
    let msgs: Vec<bytes::Bytes> = (0..n).map(|k| bytes::Bytes::from(payload(k, size)[4..].to_vec())).collect();
    let t0 = Instant::now();
    for (k, body) in msgs.into_iter().enumerate() {
        let due = t0 + Duration::from_secs_f64(k as f64 / rate);
        let now = Instant::now();
        if due > now + Duration::from_millis(1) {
            tokio::time::sleep_until(due.into()).await;
        }
        writer.async_write(RawCdr::cdr_le(body), None).await.map_err(|e| anyhow!("write {k}: {e:?}"))?;
    }
    let achieved = n as f64 / t0.elapsed().as_secs_f64();
    // Let the reliable protocol finish, then stop the recorder cleanly.
    tokio::time::sleep(Duration::from_secs(2)).await;
    if let Some(pid) = child.id() {
        unsafe { libc::kill(pid as i32, libc::SIGINT) };
    }
    let status = tokio::time::timeout(Duration::from_secs(30), child.wait()).await.map_err(|_| anyhow!("the recorder did not stop"))??;
    if !status.success() {
        bail!("the recorder exited with {status}");
    }
    node_runtime::ros::quiet_teardown((writer, ros));
    let c = rosbag::read_bag(&out)?;
    let recorded = c.messages.iter().filter(|m| m.topic == "/bench").count() as u64;
    let _ = std::fs::remove_dir_all(&out);
    Ok(DdsFigures { target_msgs_per_s: rate, sent: n, achieved_msgs_per_s: achieved, recorded, lost: n as i64 - recorded as i64 })
}
