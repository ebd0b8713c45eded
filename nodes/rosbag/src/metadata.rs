//! `metadata.yaml`, rosbag2's description of a bag: written from what the writer wrote,
//! read and checked against the files it lists.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::{BagError, TopicInfo};

/// The version written: read by Humble and Jazzy (integer QoS enums).
pub const METADATA_VERSION: u32 = 8;
/// The versions read (rosbag2 has written 1 to 9).
const READ_VERSIONS: std::ops::RangeInclusive<u64> = 1..=9;

pub const FILE_NAME: &str = "metadata.yaml";

/// The text of `metadata.yaml` for one MCAP file `file_name` holding `topics` (with their
/// message counts) from `start` for `duration` ns.
pub(crate) fn text(file_name: &str, topics: &[(&TopicInfo, u64)], start: u64, duration: u64, custom: &BTreeMap<String, String>) -> String {
    let quote = |t: &str| format!("\"{}\"", t.replace('\\', "\\\\").replace('"', "\\\"").replace('\n', "\\n"));
    let custom_data = if custom.is_empty() { " ~".to_string() } else { custom.iter().map(|(k, v)| format!("\n    {}: {}", quote(k), quote(v))).collect() };
    let total: u64 = topics.iter().map(|(_, n)| n).sum();
    let mut list = String::new();
    for (info, count) in topics {
        let q = info.qos.yaml().replace('"', "\\\"").replace('\n', "\\n");
        list.push_str(&format!(
            "    - topic_metadata:\n        name: {}\n        type: {}\n        serialization_format: cdr\n        offered_qos_profiles: \"{q}\"\n        type_description_hash: \"\"\n      message_count: {count}\n",
            info.name, info.type_name
        ));
    }
    format!(
        "rosbag2_bagfile_information:\n  version: {METADATA_VERSION}\n  storage_identifier: mcap\n  duration:\n    nanoseconds: {duration}\n  starting_time:\n    nanoseconds_since_epoch: {start}\n  message_count: {total}\n  topics_with_message_count:\n{list}  compression_format: \"\"\n  compression_mode: \"\"\n  relative_file_paths:\n    - {file_name}\n  files:\n    - path: {file_name}\n      starting_time:\n        nanoseconds_since_epoch: {start}\n      duration:\n        nanoseconds: {duration}\n      message_count: {total}\n  custom_data:{custom_data}\n  ros_distro: jazzy\n"
    )
}

/// What a bag's `metadata.yaml` says.
#[derive(Clone, Debug, PartialEq)]
pub struct Metadata {
    pub path: PathBuf,
    pub version: u64,
    /// The storage files, in order, as paths inside the bag directory.
    pub files: Vec<PathBuf>,
    pub message_count: u64,
    /// Per topic name: message count.
    pub topic_counts: BTreeMap<String, u64>,
    pub starting_time_ns: u64,
    pub duration_ns: u64,
    /// rosbag2's `custom_data`: what the recorder adds (this recorder: samples lost on the
    /// way, per topic, `lost_samples/<topic>`).
    pub custom_data: BTreeMap<String, String>,
}

fn bad(path: &Path, why: impl std::fmt::Display) -> BagError {
    BagError::Metadata { path: path.display().to_string(), why: why.to_string() }
}

/// Reads the `metadata.yaml` of bag directory `dir`, if it has one: a file that is not
/// rosbag2 metadata of an MCAP bag, or names a file that is not in the bag, is an error.
pub fn read(dir: &Path) -> Result<Option<Metadata>, BagError> {
    let path = dir.join(FILE_NAME);
    if !path.exists() {
        return Ok(None);
    }
    crate::regular_file(&path)?;
    let text = input_file::read_yaml(&path, "bag metadata", input_file::limits::CONFIG).map_err(|e| bad(&path, e.to_string()))?;
    let doc: serde_yaml::Value = serde_yaml::from_str(&text).map_err(|e| bad(&path, format!("not YAML: {e}")))?;
    let info = doc.get("rosbag2_bagfile_information").ok_or_else(|| bad(&path, "no rosbag2_bagfile_information (not rosbag2 metadata)"))?;
    let uint = |v: Option<&serde_yaml::Value>, key: &str| v.and_then(|x| x.as_u64()).ok_or_else(|| bad(&path, format!("{key} is missing or not a count")));
    let version = uint(info.get("version"), "version")?;
    if !READ_VERSIONS.contains(&version) {
        return Err(bad(&path, format!("version {version} is not a rosbag2 metadata version this reader knows ({}..={})", READ_VERSIONS.start(), READ_VERSIONS.end())));
    }
    match info.get("storage_identifier").and_then(|s| s.as_str()) {
        Some("mcap") => {}
        Some(other) => return Err(bad(&path, format!("storage '{other}': this reader reads MCAP bags"))),
        None => return Err(bad(&path, "storage_identifier is missing")),
    }
    let listed = info.get("relative_file_paths").and_then(|f| f.as_sequence()).ok_or_else(|| bad(&path, "relative_file_paths is missing"))?;
    let mut files = Vec::new();
    for f in listed {
        let name = f.as_str().ok_or_else(|| bad(&path, "relative_file_paths holds a non-text entry"))?;
        let rel = Path::new(name);
        if rel.is_absolute() || rel.components().any(|c| matches!(c, std::path::Component::ParentDir)) {
            return Err(bad(&path, format!("names {name}, which is not inside the bag directory")));
        }
        let file = dir.join(rel);
        if !file.exists() {
            return Err(bad(&path, format!("names {name}, which the bag directory does not hold")));
        }
        crate::inside_bag(dir, &file)?;
        files.push(file);
    }
    if files.is_empty() {
        return Err(bad(&path, "relative_file_paths lists no file"));
    }
    let mut topic_counts = BTreeMap::new();
    for t in info.get("topics_with_message_count").and_then(|t| t.as_sequence()).into_iter().flatten() {
        let name = t.get("topic_metadata").and_then(|m| m.get("name")).and_then(|n| n.as_str()).ok_or_else(|| bad(&path, "a topic without a name"))?;
        topic_counts.insert(name.to_string(), uint(t.get("message_count"), "message_count")?);
    }
    Ok(Some(Metadata {
        version,
        files,
        message_count: uint(info.get("message_count"), "message_count")?,
        topic_counts,
        starting_time_ns: uint(info.get("starting_time").and_then(|s| s.get("nanoseconds_since_epoch")), "starting_time")?,
        duration_ns: uint(info.get("duration").and_then(|s| s.get("nanoseconds")), "duration")?,
        custom_data: info.get("custom_data").and_then(|c| c.as_mapping()).map(|m| m.iter().filter_map(|(k, v)| Some((k.as_str()?.to_string(), v.as_str().map(str::to_string).or_else(|| serde_yaml::to_string(v).ok().map(|t| t.trim().to_string()))?))).collect()).unwrap_or_default(),
        path,
    }))
}

impl Metadata {
    /// Where what the files hold disagrees with what this says: one line each, naming both.
    pub fn mismatches(&self, messages: &[crate::StoredMessage]) -> Vec<String> {
        let mut out = Vec::new();
        let p = self.path.display();
        if self.message_count != messages.len() as u64 {
            out.push(format!("{p} says {} messages, the bag holds {}", self.message_count, messages.len()));
        }
        let mut counts: BTreeMap<&str, u64> = BTreeMap::new();
        for m in messages {
            *counts.entry(m.topic.as_str()).or_default() += 1;
        }
        for (topic, n) in &self.topic_counts {
            let held = counts.get(topic.as_str()).copied().unwrap_or(0);
            if held != *n {
                out.push(format!("{p} says {n} messages on {topic}, the bag holds {held}"));
            }
        }
        for (topic, held) in counts.iter().filter(|(t, _)| !self.topic_counts.contains_key(**t)) {
            out.push(format!("{p} does not list {topic}, on which the bag holds {held} messages"));
        }
        if let (Some(first), Some(last)) = (messages.iter().map(|m| m.log_time).min(), messages.iter().map(|m| m.log_time).max()) {
            if first != self.starting_time_ns || last - first != self.duration_ns {
                out.push(format!("{p} says the bag starts at {} ns and lasts {} ns, its messages start at {first} ns and last {} ns", self.starting_time_ns, self.duration_ns, last - first));
            }
        }
        out
    }
}
