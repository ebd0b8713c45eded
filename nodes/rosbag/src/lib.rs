//! rosbag2 bags in MCAP (see `docs/sources.md`): a bag is a directory with
//! `metadata.yaml` (version 8, integer QoS enums) and `NAME_0.mcap` (profile `ros2`,
//! `ros2msg` schemas with their dependencies, `cdr` channels carrying `offered_qos_profiles`,
//! zstd chunks, statistics, chunk and message indexes). Samples are stored as they arrived:
//! the 4-byte CDR encapsulation header and the body, never decoded and re-encoded.

pub mod metadata;

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

pub use metadata::{Metadata, METADATA_VERSION};

/// Bytes of (uncompressed) messages per chunk.
pub const DEFAULT_CHUNK_SIZE: u64 = 1 << 20;

#[derive(Debug, thiserror::Error)]
pub enum BagError {
    #[error("bag {path}: {why}")]
    Io { path: String, why: String },
    #[error("bag {path}: MCAP: {why}")]
    Mcap { path: String, why: String },
    #[error("{0}")]
    Damaged(Damage),
    #[error("bag {path}: no topic {topic} (add it before writing to it)")]
    UnknownTopic { path: String, topic: String },
    #[error("{path}: {why}")]
    Metadata { path: String, why: String },
}

/// The QoS a topic's writer offered, as rosbag2 records it (integer enums: reliability
/// 1 reliable / 2 best effort; durability 1 transient local / 2 volatile; history 1 keep
/// last / 2 keep all).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OfferedQos {
    pub reliable: bool,
    pub transient_local: bool,
    pub depth: u32,
}

impl OfferedQos {
    /// The `offered_qos_profiles` YAML text (identical in the MCAP channel and metadata.yaml).
    pub fn yaml(&self) -> String {
        let inf = "\n    sec: 2147483647\n    nsec: 4294967295";
        format!(
            "- history: 1\n  depth: {}\n  reliability: {}\n  durability: {}\n  deadline:{inf}\n  lifespan:{inf}\n  liveliness: 1\n  liveliness_lease_duration:{inf}\n  avoid_ros_namespace_conventions: false",
            self.depth,
            if self.reliable { 1 } else { 2 },
            if self.transient_local { 1 } else { 2 }
        )
    }
}

/// A recorded topic.
#[derive(Clone, Debug, PartialEq)]
pub struct TopicInfo {
    /// ROS name, `/arena/state`.
    pub name: String,
    /// `pkg/msg/Type`.
    pub type_name: String,
    pub qos: OfferedQos,
}

struct Channel {
    id: u16,
    info: TopicInfo,
    count: u64,
    sequence: u32,
}

/// Writes one bag.
pub struct BagWriter {
    dir: PathBuf,
    file_name: String,
    mcap: Option<mcap::Writer<BufWriter<File>>>,
    schemas: BTreeMap<String, u16>,
    channels: BTreeMap<String, Channel>,
    start: Option<u64>,
    end: u64,
    /// rosbag2's `custom_data` (string to string), written into metadata.yaml.
    custom: BTreeMap<String, String>,
}

fn io(path: &Path, e: impl std::fmt::Display) -> BagError {
    BagError::Io { path: path.display().to_string(), why: e.to_string() }
}

/// A bag's file must be inside the bag directory once symlinks are resolved: a `.mcap`
/// that is a link out of the bag is refused (a bag is a directory of its own files; a
/// link could make a reader of an untrusted bag read any file of the machine).
pub(crate) fn inside_bag(dir: &Path, file: &Path) -> Result<(), BagError> {
    let d = std::fs::canonicalize(dir).map_err(|e| io(dir, e))?;
    let f = std::fs::canonicalize(file).map_err(|e| io(file, e))?;
    if !f.starts_with(&d) {
        return Err(io(file, format!("resolves to {}, outside the bag directory {}", f.display(), d.display())));
    }
    Ok(())
}

/// An error and its sources, so that the cause a writer met (`No space left on device`)
/// is named, not only "I/O error from writing".
pub fn error_chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        let more = s.to_string();
        if !text.contains(&more) {
            text.push_str(": ");
            text.push_str(&more);
        }
        source = s.source();
    }
    text
}

/// Refuses what is not a regular file (a FIFO would block the reader for ever).
fn regular_file(path: &Path) -> Result<(), BagError> {
    let meta = std::fs::metadata(path).map_err(|e| io(path, e))?;
    if meta.is_file() {
        Ok(())
    } else {
        Err(io(path, "not a regular file"))
    }
}

impl BagWriter {
    /// Creates the bag directory `dir` (which must not exist yet).
    pub fn create(dir: &Path) -> Result<BagWriter, BagError> {
        Self::create_with(dir, DEFAULT_CHUNK_SIZE)
    }

    /// As [`BagWriter::create`], closing a chunk once it holds `chunk_size` bytes of
    /// messages (before compression). A chunk is written to the file as soon as it closes,
    /// so a recorder killed outright loses at most the chunk it was filling.
    pub fn create_with(dir: &Path, chunk_size: u64) -> Result<BagWriter, BagError> {
        if dir.exists() {
            return Err(io(dir, "already exists; rosbag2 does not write into an existing bag"));
        }
        std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
        let stem = dir.file_name().and_then(|s| s.to_str()).unwrap_or("bag").to_string();
        Self::open_file(dir, format!("{stem}_0.mcap"), chunk_size)
    }

    fn open_file(dir: &Path, file_name: String, chunk_size: u64) -> Result<BagWriter, BagError> {
        let path = dir.join(&file_name);
        let file = File::create(&path).map_err(|e| io(&path, e))?;
        let opts = mcap::WriteOptions::new()
            .profile("ros2")
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(chunk_size))
            .emit_statistics(true)
            .emit_message_indexes(true)
            .emit_summary_offsets(true);
        // The buffer is smaller than any chunk, so a closed chunk goes straight to the file.
        let mcap = opts.create(BufWriter::with_capacity(4096, file)).map_err(|e| BagError::Mcap { path: path.display().to_string(), why: e.to_string() })?;
        Ok(BagWriter { dir: dir.to_path_buf(), file_name, mcap: Some(mcap), schemas: BTreeMap::new(), channels: BTreeMap::new(), start: None, end: 0, custom: BTreeMap::new() })
    }

    fn mcap_err(&self, e: mcap::McapError) -> BagError {
        BagError::Mcap { path: self.dir.join(&self.file_name).display().to_string(), why: error_chain(&e) }
    }

    /// Adds a topic with its schema text (the .msg text and its dependencies; empty when
    /// the type is unknown here: readers then get the bytes without a decoder).
    pub fn add_topic(&mut self, info: TopicInfo, schema_text: &str) -> Result<(), BagError> {
        if self.channels.contains_key(&info.name) {
            return Ok(());
        }
        let w = self.mcap.as_mut().expect("open until finish");
        let schema_id = match self.schemas.get(&info.type_name) {
            Some(id) => *id,
            None => {
                let id = w.add_schema(&info.type_name, "ros2msg", schema_text.as_bytes()).map_err(|e| BagError::Mcap { path: info.name.clone(), why: e.to_string() })?;
                self.schemas.insert(info.type_name.clone(), id);
                id
            }
        };
        let mut meta = BTreeMap::new();
        meta.insert("offered_qos_profiles".to_string(), info.qos.yaml());
        meta.insert("topic_type_hash".to_string(), String::new());
        let id = w.add_channel(schema_id, &info.name, "cdr", &meta).map_err(|e| BagError::Mcap { path: info.name.clone(), why: e.to_string() })?;
        self.channels.insert(info.name.clone(), Channel { id, info, count: 0, sequence: 0 });
        Ok(())
    }

    /// Writes one sample: `data` is the serialized message with its 4-byte CDR header;
    /// `log_time` the receive time, `publish_time` the source time, ns.
    pub fn write(&mut self, topic: &str, log_time: u64, publish_time: u64, data: &[u8]) -> Result<(), BagError> {
        let Some(ch) = self.channels.get_mut(topic) else {
            return Err(BagError::UnknownTopic { path: self.dir.display().to_string(), topic: topic.into() });
        };
        ch.sequence = ch.sequence.wrapping_add(1);
        ch.count += 1;
        let header = mcap::records::MessageHeader { channel_id: ch.id, sequence: ch.sequence, log_time, publish_time };
        self.start = Some(self.start.map_or(log_time, |s| s.min(log_time)));
        self.end = self.end.max(log_time);
        let r = self.mcap.as_mut().expect("open until finish").write_to_known_channel(&header, data);
        r.map_err(|e| self.mcap_err(e))
    }

    pub fn message_count(&self) -> u64 {
        self.channels.values().map(|c| c.count).sum()
    }

    /// Finishes the MCAP file (summary, indexes) and writes `metadata.yaml`.
    /// Sets a `custom_data` entry of the bag's metadata (rosbag2's free string map).
    pub fn set_custom_data(&mut self, key: &str, value: &str) {
        self.custom.insert(key.to_string(), value.to_string());
    }

    pub fn finish(mut self) -> Result<PathBuf, BagError> {
        if let Some(mut w) = self.mcap.take() {
            w.finish().map_err(|e| self.mcap_err(e))?;
        }
        let start = self.start.unwrap_or(0);
        let duration = self.end.saturating_sub(start);
        let topics: Vec<(&TopicInfo, u64)> = self.channels.values().map(|c| (&c.info, c.count)).collect();
        let yaml = metadata::text(&self.file_name, &topics, start, duration, &self.custom);
        let meta = self.dir.join(metadata::FILE_NAME);
        std::fs::write(&meta, yaml).map_err(|e| io(&meta, e))?;
        Ok(self.dir.clone())
    }
}

/// One stored message.
#[derive(Clone, Debug)]
pub struct StoredMessage {
    pub topic: String,
    pub type_name: String,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    /// With its 4-byte CDR header.
    pub data: Vec<u8>,
}

/// A part of an MCAP file that could not be read.
#[derive(Clone, Debug, PartialEq)]
pub struct Damage {
    pub file: String,
    /// Byte offset of the record where reading failed.
    pub offset: u64,
    pub why: String,
}

impl std::fmt::Display for Damage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: at byte {}: {}", self.file, self.offset, self.why)
    }
}

/// Everything readable in a bag.
#[derive(Clone, Debug, Default)]
pub struct BagContents {
    /// The (first) MCAP file read.
    pub file: PathBuf,
    /// Every MCAP file read, in order.
    pub files: Vec<PathBuf>,
    /// Where `metadata.yaml` disagrees with the files (each line names both).
    pub warnings: Vec<String>,
    /// Topics in channel order, with the QoS their writers offered.
    pub topics: Vec<TopicInfo>,
    /// Schema text of each type.
    pub schemas: BTreeMap<String, String>,
    /// Messages in file order (per topic, in arrival order).
    pub messages: Vec<StoredMessage>,
    /// What could not be read; empty for a complete bag.
    pub damage: Vec<Damage>,
    /// The file ends with its summary and footer (it was closed properly).
    pub complete: bool,
}

impl BagContents {
    pub fn topic(&self, name: &str) -> Option<&TopicInfo> {
        self.topics.iter().find(|t| t.name == name)
    }
}

/// The MCAP files of a bag, and its metadata: a file given itself; for a directory, the files
/// its `metadata.yaml` lists, or without one (a recording cut off before it was written)
/// its one `.mcap` file (several are an error: which one is meant?).
pub fn bag_files(bag: &Path) -> Result<(Vec<PathBuf>, Option<Metadata>), BagError> {
    if !bag.is_dir() {
        regular_file(bag)?;
        return Ok((vec![bag.to_path_buf()], None));
    }
    if let Some(meta) = metadata::read(bag)? {
        return Ok((meta.files.clone(), Some(meta)));
    }
    let rd = std::fs::read_dir(bag).map_err(|e| io(bag, e))?;
    let mut files: Vec<PathBuf> = rd.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.extension().is_some_and(|x| x == "mcap")).collect();
    files.sort();
    for f in &files {
        inside_bag(bag, f)?;
    }
    match files.len() {
        0 => Err(io(bag, "no .mcap file in the bag directory")),
        1 => Ok((files, None)),
        _ => Err(io(bag, format!("no metadata.yaml says which of its {} .mcap files to read ({})", files.len(), files.iter().filter_map(|f| f.file_name()).map(|f| f.to_string_lossy().into_owned()).collect::<Vec<_>>().join(", ")))),
    }
}

/// The MCAP file of a one-file bag (or the file itself).
pub fn mcap_path(bag: &Path) -> Result<PathBuf, BagError> {
    let (mut files, _) = bag_files(bag)?;
    if files.len() > 1 {
        return Err(io(bag, format!("the bag has {} files; this reads one-file bags", files.len())));
    }
    Ok(files.remove(0))
}

/// Larger chunks than this are taken for damaged headers (the writer closes chunks at 1 MiB
/// by default), as are claimed compression ratios beyond what zstd reaches on messages.
const MAX_CHUNK_BYTES: u64 = 1 << 30;
const MAX_COMPRESSION_RATIO: u64 = 1000;

const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// The QoS of an `offered_qos_profiles` text (the first profile); `None` if unreadable.
pub fn parse_offered_qos(text: &str) -> Option<OfferedQos> {
    let v: serde_yaml::Value = serde_yaml::from_str(text).ok()?;
    let p = v.as_sequence()?.first()?;
    let int = |k: &str| p.get(k).and_then(|x| x.as_u64());
    Some(OfferedQos { reliable: int("reliability")? != 2, transient_local: int("durability")? == 1, depth: int("depth").unwrap_or(0) as u32 })
}

struct ReadState {
    schemas: BTreeMap<u16, (String, String)>,
    channels: BTreeMap<u16, (String, u16)>,
    contents: BagContents,
    unknown_channels: std::collections::BTreeSet<u16>,
}

impl ReadState {
    fn record(&mut self, rec: mcap::records::Record<'_>, out: &mut Vec<StoredMessage>) {
        use mcap::records::Record;
        match rec {
            Record::Schema { header, data } => {
                let text = String::from_utf8_lossy(&data).into_owned();
                self.contents.schemas.entry(header.name.clone()).or_insert(text.clone());
                self.schemas.insert(header.id, (header.name, text));
            }
            Record::Channel(c) => {
                if self.channels.contains_key(&c.id) {
                    return;
                }
                let type_name = self.schemas.get(&c.schema_id).map(|s| s.0.clone()).unwrap_or_default();
                let qos = c.metadata.get("offered_qos_profiles").and_then(|q| parse_offered_qos(q)).unwrap_or(OfferedQos { reliable: true, transient_local: false, depth: 0 });
                self.contents.topics.push(TopicInfo { name: c.topic.clone(), type_name, qos });
                self.channels.insert(c.id, (c.topic, c.schema_id));
            }
            Record::Message { header, data } => match self.channels.get(&header.channel_id) {
                Some((topic, schema)) => out.push(StoredMessage {
                    topic: topic.clone(),
                    type_name: self.schemas.get(schema).map(|s| s.0.clone()).unwrap_or_default(),
                    sequence: header.sequence,
                    log_time: header.log_time,
                    publish_time: header.publish_time,
                    data: data.into_owned(),
                }),
                None => {
                    self.unknown_channels.insert(header.channel_id);
                }
            },
            _ => {}
        }
    }
}

/// A chunk's records, decompressed and CRC-checked, with every length checked against what
/// is there: a damaged chunk is an error, never a huge allocation.
/// Checks that every length prefix of an MCAP record's body (strings, byte arrays, maps,
/// arrays: MCAP spec, "Records") fits in the body, before the mcap crate reads it: its
/// reader allocates a string's claimed length up front (a damaged 4-byte length asked for
/// 4 GB; found by tests/fuzz.rs). Ops without a known layout are left to the reader.
pub(crate) fn lengths_fit(op: u8, body: &[u8]) -> Result<(), String> {
    struct Cur<'a> {
        b: &'a [u8],
        at: usize,
    }
    impl Cur<'_> {
        fn skip(&mut self, n: u64, what: &str) -> Result<(), String> {
            let left = (self.b.len() - self.at) as u64;
            if n > left {
                return Err(format!("its {what} claims {n} bytes where {left} remain"));
            }
            self.at += n as usize;
            Ok(())
        }
        fn u32(&mut self, what: &str) -> Result<u64, String> {
            let left = self.b.len() - self.at;
            if left < 4 {
                return Err(format!("it ends inside its {what}"));
            }
            let v = u32::from_le_bytes(self.b[self.at..self.at + 4].try_into().expect("4 bytes"));
            self.at += 4;
            Ok(u64::from(v))
        }
        fn u64(&mut self, what: &str) -> Result<u64, String> {
            let left = self.b.len() - self.at;
            if left < 8 {
                return Err(format!("it ends inside its {what}"));
            }
            let v = u64::from_le_bytes(self.b[self.at..self.at + 8].try_into().expect("8 bytes"));
            self.at += 8;
            Ok(v)
        }
        fn string(&mut self, what: &str) -> Result<(), String> {
            let n = self.u32(what)?;
            self.skip(n, what)
        }
        /// A map of strings to strings (or a u16 to u64 map when `fixed` gives the entry size).
        fn map(&mut self, what: &str, fixed: Option<u64>) -> Result<(), String> {
            let n = self.u32(what)?;
            let end = self.at as u64 + n;
            if end > self.b.len() as u64 {
                return Err(format!("its {what} claims {n} bytes where {} remain", self.b.len() - self.at));
            }
            match fixed {
                Some(size) => self.skip(n - n % size.max(1), what),
                None => {
                    while (self.at as u64) < end {
                        self.string(what)?;
                        self.string(what)?;
                    }
                    Ok(())
                }
            }
        }
    }
    let mut c = Cur { b: body, at: 0 };
    match op {
        0x01 => {
            c.string("profile")?;
            c.string("library")
        }
        0x03 => {
            c.skip(2, "id")?;
            c.string("name")?;
            c.string("encoding")?;
            let n = c.u32("data length")?;
            c.skip(n, "data")
        }
        0x04 => {
            c.skip(4, "ids")?;
            c.string("topic")?;
            c.string("message encoding")?;
            c.map("metadata", None)
        }
        0x05 => c.skip(22, "message header"),
        0x06 => {
            c.skip(28, "chunk header")?;
            c.string("compression")?;
            let n = c.u64("records length")?;
            c.skip(n, "records")
        }
        0x07 => {
            c.skip(2, "channel id")?;
            c.map("index", Some(16))
        }
        0x08 => {
            c.skip(32, "chunk index header")?;
            c.map("message index offsets", Some(10))?;
            c.skip(8, "message index length")?;
            c.string("compression")
        }
        0x09 => {
            c.skip(16, "times")?;
            c.string("name")?;
            c.string("media type")?;
            let n = c.u64("data length")?;
            c.skip(n, "data")
        }
        0x0A => {
            c.skip(40, "attachment index header")?;
            c.string("name")?;
            c.string("media type")
        }
        0x0B => {
            c.skip(42, "statistics")?;
            c.map("channel message counts", Some(10))
        }
        0x0C => {
            c.string("name")?;
            c.map("metadata", None)
        }
        0x0D => {
            c.skip(16, "metadata index header")?;
            c.string("name")
        }
        _ => Ok(()),
    }
}

/// `mcap::read::parse_record` once the record's lengths are known to fit.
fn parse_checked(op: u8, body: &[u8]) -> Result<mcap::records::Record<'_>, String> {
    lengths_fit(op, body)?;
    mcap::read::parse_record(op, body).map_err(|e| e.to_string())
}

fn decompress_chunk(header: &mcap::records::ChunkHeader, data: &[u8]) -> Result<Vec<u8>, String> {
    let want = usize::try_from(header.uncompressed_size).map_err(|_| "uncompressed size does not fit in memory".to_string())?;
    let out = match header.compression.as_str() {
        "" => data.to_vec(),
        "zstd" => {
            let mut out = Vec::with_capacity(want.min(16 << 20));
            let mut dec = zstd::stream::read::Decoder::new(data).map_err(|e| format!("zstd: {e}"))?;
            // Read at most one byte past the claimed size, to notice a lie either way.
            std::io::Read::read_to_end(&mut std::io::Read::take(&mut dec, want as u64 + 1), &mut out).map_err(|e| format!("zstd: {e}"))?;
            out
        }
        other => return Err(format!("unsupported chunk compression '{other}'")),
    };
    if out.len() != want {
        return Err(format!("decompressed to {} bytes, the header says {want}", out.len()));
    }
    if header.uncompressed_crc != 0 && crc32fast::hash(&out) != header.uncompressed_crc {
        return Err("CRC mismatch".into());
    }
    Ok(out)
}

/// (offset, opcode, body) of each record in `buf`.
fn split_records(buf: &[u8]) -> Result<Vec<(usize, u8, &[u8])>, String> {
    let mut out = Vec::new();
    let mut pos = 0;
    while pos < buf.len() {
        if buf.len() - pos < 9 {
            return Err(format!("truncated record header at byte {pos} of the chunk"));
        }
        let op = buf[pos];
        let len = u64::from_le_bytes(buf[pos + 1..pos + 9].try_into().expect("8 bytes"));
        let start = pos + 9;
        if len > (buf.len() - start) as u64 {
            return Err(format!("{} record at byte {pos} of the chunk claims {len} bytes, {} are left", op_name(op), buf.len() - start));
        }
        out.push((pos, op, &buf[start..start + len as usize]));
        pos = start + len as usize;
    }
    Ok(out)
}

fn op_name(op: u8) -> String {
    use mcap::records::op;
    match op {
        op::HEADER => "header".into(),
        op::FOOTER => "footer".into(),
        op::SCHEMA => "schema".into(),
        op::CHANNEL => "channel".into(),
        op::MESSAGE => "message".into(),
        op::CHUNK => "chunk".into(),
        op::MESSAGE_INDEX => "message index".into(),
        op::DATA_END => "data end".into(),
        op::STATISTICS => "statistics".into(),
        other => format!("opcode 0x{other:02x}"),
    }
}

/// Reads every readable message of a bag (a directory or an .mcap file) record by record.
/// A truncated file keeps everything before the cut; a chunk that fails to decompress or
/// its CRC check is skipped, reading goes on after it; each problem is reported with the
/// file and the byte offset of the record. A file that is not MCAP at all, and metadata
/// that cannot be read, are errors; metadata that disagrees with the files is a warning.
pub fn read_bag(bag: &Path) -> Result<BagContents, BagError> {
    let (files, meta) = bag_files(bag)?;
    let mut contents = BagContents { file: files[0].clone(), complete: true, ..Default::default() };
    for f in &files {
        let c = read_mcap(f)?;
        for t in c.topics {
            if contents.topic(&t.name).is_none() {
                contents.topics.push(t);
            }
        }
        contents.schemas.extend(c.schemas);
        contents.messages.extend(c.messages);
        contents.damage.extend(c.damage);
        contents.complete &= c.complete;
    }
    contents.files = files;
    if let Some(m) = &meta {
        contents.warnings = m.mismatches(&contents.messages);
    }
    Ok(contents)
}

fn read_mcap(path: &Path) -> Result<BagContents, BagError> {
    let path = path.to_path_buf();
    regular_file(&path)?;
    let bytes = std::fs::read(&path).map_err(|e| io(&path, e))?;
    let file = path.display().to_string();
    let damage = |offset: usize, why: String| Damage { file: file.clone(), offset: offset as u64, why };
    if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        return Err(BagError::Damaged(damage(0, "not an MCAP file (no MCAP magic)".into())));
    }
    let mut st = ReadState { schemas: BTreeMap::new(), channels: BTreeMap::new(), contents: BagContents { file: path.clone(), files: vec![path.clone()], ..Default::default() }, unknown_channels: Default::default() };
    // A closed file repeats its schemas and channels in the summary: take them from there
    // first, so that a damaged chunk holding a channel's definition does not orphan the
    // channel's messages in the chunks after it.
    if let Ok(Some(summary)) = summary_checked(&bytes) {
        let mut schema_ids: Vec<u16> = summary.schemas.keys().copied().collect();
        schema_ids.sort();
        for id in schema_ids {
            let sc = &summary.schemas[&id];
            let header = mcap::records::SchemaHeader { id, name: sc.name.clone(), encoding: sc.encoding.clone() };
            st.record(mcap::records::Record::Schema { header, data: std::borrow::Cow::Borrowed(&sc.data) }, &mut Vec::new());
        }
        let mut channel_ids: Vec<u16> = summary.channels.keys().copied().collect();
        channel_ids.sort();
        for id in channel_ids {
            let c = &summary.channels[&id];
            let channel = mcap::records::Channel { id, schema_id: c.schema.as_ref().map_or(0, |s| s.id), topic: c.topic.clone(), message_encoding: c.message_encoding.clone(), metadata: c.metadata.clone() };
            st.record(mcap::records::Record::Channel(channel), &mut Vec::new());
        }
    }
    let mut messages = Vec::new();
    let mut pos = MAGIC.len();
    loop {
        if pos == bytes.len() {
            st.contents.damage.push(damage(pos, "the file ends here without its summary and footer (the recording was cut off; `shepherd bag recover` rebuilds them)".into()));
            break;
        }
        if bytes.len() - pos < 9 {
            st.contents.damage.push(damage(pos, format!("truncated record: {} bytes where a record header needs 9", bytes.len() - pos)));
            break;
        }
        let op = bytes[pos];
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().expect("8 bytes"));
        let body_start = pos + 9;
        let available = (bytes.len() - body_start) as u64;
        if len == u64::MAX {
            // The writer puts a chunk's length in when it closes the chunk.
            st.contents.damage.push(damage(pos, format!("an unfinished {} record ({available} bytes): the writer stopped before closing it (killed, or its disk full); everything before it is read", op_name(op))));
            break;
        }
        if len > available {
            st.contents.damage.push(damage(pos, format!("truncated {} record: it needs {len} bytes, the file has {available} more", op_name(op))));
            break;
        }
        let body = &bytes[body_start..body_start + len as usize];
        match parse_checked(op, body) {
            Ok(mcap::records::Record::Chunk { header, .. }) if header.uncompressed_size > (MAX_CHUNK_BYTES).min(header.compressed_size.saturating_mul(MAX_COMPRESSION_RATIO).saturating_add(1 << 20)) => {
                st.contents.damage.push(damage(pos, format!("chunk skipped: its header claims {} uncompressed bytes from {} compressed (damaged header)", header.uncompressed_size, header.compressed_size)));
            }
            Ok(mcap::records::Record::Chunk { header, data }) => {
                let mut inner = Vec::new();
                match decompress_chunk(&header, &data).and_then(|buf| split_records(&buf).map(|r| r.into_iter().map(|(a, o, b)| (a, o, b.to_vec())).collect::<Vec<_>>())) {
                    Ok(records) => {
                        let mut failed = None;
                        for (at, op, body) in records {
                            match parse_checked(op, &body) {
                                Ok(r) => st.record(r, &mut inner),
                                Err(e) => {
                                    failed = Some(format!("{} record at byte {at} of the chunk: {e}", op_name(op)));
                                    break;
                                }
                            }
                        }
                        match failed {
                            None => messages.append(&mut inner),
                            Some(why) => st.contents.damage.push(damage(pos, format!("chunk skipped ({} messages in it are lost): {why}", inner.len()))),
                        }
                    }
                    Err(why) => st.contents.damage.push(damage(pos, format!("chunk skipped: {why}"))),
                }
            }
            Ok(mcap::records::Record::DataEnd(_)) => {
                // What follows the data is the summary, then the footer and the closing magic.
                st.contents.complete = ends_closed(&bytes);
                if !st.contents.complete {
                    st.contents.damage.push(damage(pos, "the summary or footer after the data is cut off (no footer and closing magic at the end; `shepherd bag recover` rebuilds them)".into()));
                }
                break;
            }
            Ok(mcap::records::Record::Footer(_)) => {
                st.contents.complete = ends_closed(&bytes);
                if !st.contents.complete {
                    st.contents.damage.push(damage(pos, "the closing magic after the footer is missing".into()));
                }
                break;
            }
            Ok(r) => st.record(r, &mut messages),
            Err(e) => st.contents.damage.push(damage(pos, format!("unreadable {} record: {e}", op_name(op)))),
        }
        pos = body_start + len as usize;
    }
    if !st.unknown_channels.is_empty() {
        st.contents.damage.push(damage(0, format!("messages on channels never defined (ids {:?}) were skipped", st.unknown_channels)));
    }
    st.contents.messages = messages;
    Ok(st.contents)
}

/// The summary section (`mcap::read::Summary::read`) once every record in it is known to
/// have lengths that fit; none when the footer or a summary record is damaged.
fn summary_checked(bytes: &[u8]) -> Result<Option<mcap::read::Summary>, String> {
    // Footer: op 0x02, length 20, summary_start u64, summary_offset_start u64, crc u32; then magic.
    let end = bytes.len();
    if end < MAGIC.len() * 2 + 29 || !ends_closed(bytes) {
        return Ok(None);
    }
    let footer = end - MAGIC.len() - 29;
    let start = u64::from_le_bytes(bytes[footer + 9..footer + 17].try_into().expect("8 bytes"));
    if start == 0 {
        return Ok(None);
    }
    if start < MAGIC.len() as u64 || start > footer as u64 {
        return Err("the footer's summary start is outside the file".into());
    }
    let mut pos = start as usize;
    while pos < footer {
        if footer - pos < 9 {
            return Err("a truncated summary record".into());
        }
        let op = bytes[pos];
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().expect("8 bytes"));
        if len > (footer - pos - 9) as u64 {
            return Err("a summary record longer than the summary".into());
        }
        lengths_fit(op, &bytes[pos + 9..pos + 9 + len as usize])?;
        pos += 9 + len as usize;
    }
    mcap::read::Summary::read(bytes).map_err(|e| e.to_string())
}

/// Whether an MCAP file ends as a closed one does: a footer record (opcode 0x02, 20 bytes)
/// and the closing magic.
fn ends_closed(bytes: &[u8]) -> bool {
    const FOOTER: usize = 1 + 8 + 20;
    let n = bytes.len();
    n >= MAGIC.len() * 2 + FOOTER && bytes.ends_with(MAGIC) && {
        let f = &bytes[n - MAGIC.len() - FOOTER..n - MAGIC.len()];
        f[0] == 0x02 && u64::from_le_bytes(f[1..9].try_into().expect("8 bytes")) == 20
    }
}

/// What `recover` did.
#[derive(Clone, Debug)]
pub struct Recovered {
    pub messages: u64,
    pub damage: Vec<Damage>,
    /// Where the damaged original was kept; `None` when the bag was intact and left as it was.
    pub original: Option<PathBuf>,
}

/// Rebuilds a bag whose recording was cut off (or damaged): every readable message is
/// written into a new, complete MCAP file (summary, indexes, statistics) and metadata.yaml is
/// written from it. The original file is kept beside it as `NAME.mcap.damaged`.
pub fn recover(bag: &Path) -> Result<Recovered, BagError> {
    if !bag.is_dir() {
        return Err(io(bag, "not a bag directory"));
    }
    // Damaged metadata is rebuilt too: read the file(s) as if it were not there.
    let contents = match read_bag(bag) {
        Err(BagError::Metadata { .. }) => {
            let file = only_mcap_file(bag)?;
            read_mcap(&file)?
        }
        other => other?,
    };
    if contents.files.len() > 1 {
        return Err(io(bag, format!("the bag has {} files; recover rebuilds one-file bags", contents.files.len())));
    }
    let has_metadata = bag.join(metadata::FILE_NAME).exists();
    if contents.complete && contents.damage.is_empty() && contents.warnings.is_empty() && has_metadata {
        return Ok(Recovered { messages: contents.messages.len() as u64, damage: Vec::new(), original: None });
    }
    if contents.messages.is_empty() {
        let why = contents.damage.first().map_or("no message in it".to_string(), |d| d.to_string());
        return Err(io(&contents.file, format!("nothing readable to recover ({why}); the bag is left as it was")));
    }
    let file_name = contents.file.file_name().and_then(|s| s.to_str()).unwrap_or("bag_0.mcap").to_string();
    let original = bag.join(format!("{file_name}.damaged"));
    if original.exists() {
        return Err(io(&original, "exists already: this bag was recovered before"));
    }
    std::fs::rename(&contents.file, &original).map_err(|e| io(&contents.file, e))?;
    let _ = std::fs::remove_file(bag.join(metadata::FILE_NAME));
    let mut w = BagWriter::open_file(bag, file_name, DEFAULT_CHUNK_SIZE)?;
    for t in &contents.topics {
        w.add_topic(t.clone(), contents.schemas.get(&t.type_name).map_or("", |s| s.as_str()))?;
    }
    for m in &contents.messages {
        w.write(&m.topic, m.log_time, m.publish_time, &m.data)?;
    }
    let messages = w.message_count();
    w.finish()?;
    Ok(Recovered { messages, damage: contents.damage, original: Some(original) })
}

/// The one `.mcap` file of a bag directory, whatever its metadata says.
fn only_mcap_file(bag: &Path) -> Result<PathBuf, BagError> {
    let rd = std::fs::read_dir(bag).map_err(|e| io(bag, e))?;
    let files: Vec<PathBuf> = rd.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.extension().is_some_and(|x| x == "mcap")).collect();
    match files.as_slice() {
        [one] => Ok(one.clone()),
        _ => Err(io(bag, format!("{} .mcap files; recover rebuilds one-file bags", files.len()))),
    }
}
