//! Bags that were cut off or damaged: everything readable is read, the damage is named with
//! the file and the byte offset, and `recover` makes a complete bag of the rest.

use rosbag::{read_bag, recover, BagWriter, OfferedQos, TopicInfo};
use std::path::PathBuf;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rosbag-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

const SCHEMA: &str = "uint32 k\nuint8[] pad\n";

/// A bag of `n` messages of ~200 bytes on two topics, with 4 KiB chunks.
fn write_bag(dir: &std::path::Path, n: u32) -> Vec<Vec<u8>> {
    let mut w = BagWriter::create_with(dir, 4096).unwrap();
    let qos = OfferedQos { reliable: true, transient_local: false, depth: 10 };
    for t in ["/a", "/b"] {
        w.add_topic(TopicInfo { name: t.into(), type_name: "test_msgs/msg/Blob".into(), qos }, SCHEMA).unwrap();
    }
    let mut payloads = Vec::new();
    for k in 0..n {
        let mut data = vec![0, 1, 0, 0];
        data.extend_from_slice(&k.to_le_bytes());
        data.extend_from_slice(&192u32.to_le_bytes());
        data.extend((0..192).map(|i| (i as u32 * 7 + k) as u8));
        w.write(if k % 2 == 0 { "/a" } else { "/b" }, 1_000 + u64::from(k) * 1_000_000, 0, &data).unwrap();
        payloads.push(data);
    }
    w.finish().unwrap();
    payloads
}

/// Reads the bag with the independent readers (Python `mcap` + `mcap-ros2-support`, and
/// `rosbags`' AnyReader): every message decodes, counts match metadata.yaml.
fn independent_readback(dir: &std::path::Path) -> serde_json::Value {
    let python = std::env::var("SHEPHERD_PYTHON").unwrap_or_else(|_| concat!(env!("CARGO_MANIFEST_DIR"), "/../../.venv/bin/python").to_string());
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/interop/readbag.py");
    let out = std::process::Command::new(&python).arg(script).arg(dir).output().unwrap_or_else(|e| panic!("{python}: {e} (run ./tests/run.sh, which makes .venv, or set SHEPHERD_PYTHON)"));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|_| panic!("readbag.py: {}", String::from_utf8_lossy(&out.stderr)));
    assert_eq!(v["errors"], serde_json::json!([]), "{v}");
    v
}

fn mcap_file(dir: &std::path::Path) -> PathBuf {
    rosbag::mcap_path(dir).unwrap()
}

#[test]
fn a_complete_bag_reads_back_exactly() {
    let dir = tmp("complete");
    let payloads = write_bag(&dir, 500);
    let c = read_bag(&dir).unwrap();
    assert!(c.complete && c.damage.is_empty(), "{:?}", c.damage);
    assert_eq!(c.messages.len(), 500);
    assert!(c.messages.iter().zip(&payloads).all(|(m, p)| &m.data == p));
    assert_eq!(c.topics.len(), 2);
    assert_eq!(c.topics[0].qos, OfferedQos { reliable: true, transient_local: false, depth: 10 });
    assert_eq!(c.schemas["test_msgs/msg/Blob"], SCHEMA);
    assert_eq!(independent_readback(&dir)["messages"], 500);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_truncated_bag_keeps_every_whole_chunk_and_names_the_offset() {
    let dir = tmp("truncated");
    let payloads = write_bag(&dir, 500);
    let file = mcap_file(&dir);
    let bytes = std::fs::read(&file).unwrap();
    let cut = bytes.len() * 6 / 10;
    std::fs::write(&file, &bytes[..cut]).unwrap();
    let c = read_bag(&dir).unwrap();
    assert!(!c.complete);
    assert_eq!(c.damage.len(), 1, "{:?}", c.damage);
    let d = &c.damage[0];
    assert_eq!(d.file, file.display().to_string());
    assert!(d.offset > 0 && d.offset < cut as u64, "{d}");
    assert!(d.to_string().contains(&format!("at byte {}", d.offset)) && d.why.contains("truncated"), "{d}");
    // What is read is a prefix of what was written, intact, and only the cut chunk is lost:
    // a 4 KiB chunk holds about 20 of these messages.
    let n = c.messages.len();
    assert!(n > 200 && n < 500, "{n}");
    assert!(c.messages.iter().zip(&payloads).all(|(m, p)| &m.data == p));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_corrupted_chunk_is_skipped_and_reading_goes_on() {
    let dir = tmp("corrupt");
    write_bag(&dir, 500);
    let file = mcap_file(&dir);
    let mut bytes = std::fs::read(&file).unwrap();
    let at = bytes.len() / 3;
    for b in &mut bytes[at..at + 64] {
        *b ^= 0x5a;
    }
    std::fs::write(&file, &bytes).unwrap();
    let c = read_bag(&dir).unwrap();
    assert!(!c.damage.is_empty());
    assert!(c.damage.iter().all(|d| d.file == file.display().to_string() && d.offset <= at as u64 + 64), "{:?}", c.damage);
    // Messages from chunks after the damaged one are still there.
    let last = c.messages.last().map(|m| u32::from_le_bytes(m.data[4..8].try_into().unwrap())).unwrap();
    assert!(last > 450, "reading went on after the damage (last message {last})");
    assert!(c.messages.len() < 500);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_damaged_first_chunk_does_not_orphan_the_channels_it_defined() {
    let dir = tmp("first-chunk");
    write_bag(&dir, 500);
    let file = mcap_file(&dir);
    let mut bytes = std::fs::read(&file).unwrap();
    // The first chunk starts right after the magic and the header record; its channel
    // records go with it. The summary at the end of a closed file still has them.
    for b in &mut bytes[200..264] {
        *b ^= 0x5a;
    }
    std::fs::write(&file, &bytes).unwrap();
    let c = read_bag(&dir).unwrap();
    assert!(c.damage.iter().any(|d| d.why.contains("chunk skipped")), "{:?}", c.damage);
    assert_eq!(c.topics.len(), 2);
    assert!(c.messages.len() > 400 && c.messages.len() < 500, "{}", c.messages.len());
    assert!(c.messages.iter().all(|m| m.topic == "/a" || m.topic == "/b"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn not_an_mcap_file_is_an_error_naming_it() {
    let dir = tmp("garbage");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("x_0.mcap"), b"hello, this is not a bag").unwrap();
    let e = read_bag(&dir).unwrap_err().to_string();
    assert!(e.contains("x_0.mcap") && e.contains("at byte 0") && e.contains("not an MCAP file"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn recover_rebuilds_a_complete_bag_from_a_cut_off_one() {
    let dir = tmp("recover");
    let payloads = write_bag(&dir, 500);
    let file = mcap_file(&dir);
    let bytes = std::fs::read(&file).unwrap();
    std::fs::write(&file, &bytes[..bytes.len() / 2]).unwrap();
    std::fs::remove_file(dir.join("metadata.yaml")).unwrap();
    let r = recover(&dir).unwrap();
    assert!(r.original.exists());
    let c = read_bag(&dir).unwrap();
    assert!(c.complete && c.damage.is_empty(), "{:?}", c.damage);
    assert_eq!(c.messages.len() as u64, r.messages);
    assert!(c.messages.iter().zip(&payloads).all(|(m, p)| &m.data == p));
    let meta = std::fs::read_to_string(dir.join("metadata.yaml")).unwrap();
    assert!(meta.contains(&format!("message_count: {}", r.messages)), "{meta}");
    assert!(recover(&dir).is_err(), "a second recover would overwrite the kept original");
    assert_eq!(independent_readback(&dir)["messages"], r.messages);
    std::fs::remove_dir_all(&dir).ok();
}
