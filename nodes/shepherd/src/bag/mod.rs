//! `shepherd bag recover|info|bench`.

pub mod bench;

use anyhow::{anyhow, Result};
use std::path::Path;

use crate::cli::BagBenchArgs;

pub fn recover(bag: &Path) -> Result<()> {
    let r = rosbag::recover(bag)?;
    for d in &r.damage {
        println!("  {d}");
    }
    match &r.original {
        Some(original) => println!("{}: recovered {} messages into a complete bag; the original file is kept as {}", bag.display(), r.messages, original.display()),
        None => println!("{}: complete and consistent ({} messages); nothing to recover, nothing changed", bag.display(), r.messages),
    }
    Ok(())
}

pub fn info(bag: &Path) -> Result<()> {
    let c = rosbag::read_bag(bag)?;
    let (first, last) = c.messages.iter().fold((u64::MAX, 0), |(a, b), m| (a.min(m.log_time), b.max(m.log_time)));
    let files: Vec<String> = c.files.iter().map(|f| f.display().to_string()).collect();
    println!("file: {}\nmessages: {}\nduration: {:.3} s\ncomplete: {}", files.join(", "), c.messages.len(), if c.messages.is_empty() { 0.0 } else { (last - first) as f64 * 1e-9 }, c.complete);
    for t in &c.topics {
        let n = c.messages.iter().filter(|m| m.topic == t.name).count();
        println!("  {} | {} | {} msgs | {}", t.name, t.type_name, n, if t.qos.reliable { "reliable" } else { "best effort" });
    }
    // What the recorder said it never got (sequence gaps; rosbag2's custom_data).
    if bag.is_dir() {
        if let Ok(Some(m)) = rosbag::metadata::read(bag) {
            if let Some(total) = m.custom_data.get("lost_samples") {
                let per: Vec<String> = m.custom_data.iter().filter_map(|(k, v)| k.strip_prefix("lost_samples").filter(|t| !t.is_empty()).map(|t| format!("{t} {v}"))).collect();
                println!("lost on the way to the recorder: {total} samples{}", if per.is_empty() { String::new() } else { format!(" ({})", per.join(", ")) });
            }
        }
    }
    for w in &c.warnings {
        println!("warning: {w}");
    }
    for d in &c.damage {
        println!("damage: {d}");
    }
    Ok(())
}

/// What `bag bench --json` prints.
#[derive(serde::Serialize)]
struct BenchReport {
    cores: usize,
    storage: bench::StorageFigures,
    dds: Vec<bench::DdsFigures>,
}

pub fn bench(a: BagBenchArgs) -> Result<()> {
    let scratch = std::env::temp_dir().join(format!("shepherd-bag-bench-{}", std::process::id()));
    std::fs::create_dir_all(&scratch)?;
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    let st = bench::storage(a.messages, a.size, 3, &scratch)?;
    if !a.json {
        println!("storage, {} messages of {} bytes, best of 3, {cores} cores:", st.messages, st.message_bytes);
        println!("  rosbag writer  {:>12.0} msg/s", st.bag_writer_msgs_per_s);
        println!("  bare mcap      {:>12.0} msg/s", st.bare_mcap_msgs_per_s);
        println!("  ratio          {:>12.3}", st.ratio);
    }
    let mut runs = Vec::new();
    if !a.no_dds {
        let recorder = std::env::current_exe()?.parent().map(|d| d.join("bag_recorder")).filter(|p| p.exists()).ok_or_else(|| anyhow!("bag_recorder is not beside this shepherd binary: cargo build --release --workspace"))?;
        let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
        for &rate in &a.rates {
            let r = rt.block_on(bench::dds(&recorder, a.dds_messages, a.size, rate, &scratch))?;
            if !a.json {
                println!("DDS, target {:>8.0} msg/s: achieved {:>8.0} msg/s, sent {}, recorded {}, lost {}", r.target_msgs_per_s, r.achieved_msgs_per_s, r.sent, r.recorded, r.lost);
            }
            runs.push(r);
        }
    }
    let _ = std::fs::remove_dir_all(&scratch);
    if a.json {
        println!("{}", serde_json::to_string_pretty(&BenchReport { cores, storage: st, dds: runs })?);
    }
    Ok(())
}
