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
    assert!(r.original.as_ref().unwrap().exists());
    // Half the file is about half the messages: everything in the whole chunks is kept
    // (a 4 KiB chunk holds about 20).
    assert!(r.messages > 200 && r.messages < 500, "{}", r.messages);
    let c = read_bag(&dir).unwrap();
    assert!(c.complete && c.damage.is_empty(), "{:?}", c.damage);
    assert_eq!(c.messages.len() as u64, r.messages);
    assert!(c.messages.iter().zip(&payloads).all(|(m, p)| &m.data == p));
    let meta = std::fs::read_to_string(dir.join("metadata.yaml")).unwrap();
    assert!(meta.contains(&format!("message_count: {}", r.messages)), "{meta}");
    // The bag is whole now: a second recover leaves it, and the kept original, as they are.
    let kept = std::fs::read(r.original.as_ref().unwrap()).unwrap();
    assert!(recover(&dir).unwrap().original.is_none(), "a second recover rewrote a complete bag");
    assert_eq!(std::fs::read(r.original.as_ref().unwrap()).unwrap(), kept);
    assert_eq!(independent_readback(&dir)["messages"], r.messages);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn recover_leaves_an_intact_bag_as_it_is_and_refuses_to_keep_nothing() {
    let dir = tmp("recover-intact");
    write_bag(&dir, 100);
    let file = mcap_file(&dir);
    let before = std::fs::read(&file).unwrap();
    let r = recover(&dir).unwrap();
    assert!(r.original.is_none() && r.messages == 100, "{r:?}");
    assert_eq!(std::fs::read(&file).unwrap(), before, "an intact bag is not rewritten");
    assert!(!dir.join(format!("{}.damaged", file.file_name().unwrap().to_string_lossy())).exists(), "nor relabelled damaged");
    // Nothing readable: an error, and the file stays where it was.
    std::fs::write(&file, &before[..40]).unwrap();
    std::fs::remove_file(dir.join("metadata.yaml")).unwrap();
    let e = recover(&dir).err().expect("nothing to recover is an error").to_string();
    assert!(e.contains("nothing readable to recover"), "{e}");
    assert!(file.exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_file_cut_after_its_data_is_damage_not_complete() {
    let dir = tmp("no-footer");
    write_bag(&dir, 100);
    let file = mcap_file(&dir);
    let bytes = std::fs::read(&file).unwrap();
    // Cut off the closing magic, then the whole footer: the data is all there, the file is not closed.
    for cut in [8, 37, 200] {
        std::fs::write(&file, &bytes[..bytes.len() - cut]).unwrap();
        let c = read_bag(&file).unwrap();
        assert!(!c.complete, "cut {cut}: reported complete");
        assert_eq!(c.damage.len(), 1, "cut {cut}: {:?}", c.damage);
        assert_eq!(c.messages.len(), 100, "cut {cut}: the messages are all there");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// `metadata.yaml` is read and checked: what it cannot describe is an error naming it, what
/// disagrees with the files is a warning naming both, and only the files it lists are read.
#[test]
fn metadata_is_checked_against_the_files() {
    let dir = tmp("metadata");
    write_bag(&dir, 50);
    let meta_path = dir.join("metadata.yaml");
    let meta = std::fs::read_to_string(&meta_path).unwrap();
    let name = mcap_file(&dir).file_name().unwrap().to_string_lossy().into_owned();
    let listed = format!("    - {name}\n  files");
    assert!(meta.contains(&listed));
    assert!(read_bag(&dir).unwrap().warnings.is_empty());
    let errors = [
        ("", "no rosbag2_bagfile_information"),
        ("[unclosed", "not YAML"),
        ("rosbag2_bagfile_information: {}", "version"),
        (&meta.replace("version: 8", "version: 42"), "version 42"),
        (&meta.replace("storage_identifier: mcap", "storage_identifier: sqlite3"), "storage 'sqlite3'"),
        (&meta.replace(&listed, "    - ../elsewhere_0.mcap\n  files"), "not inside the bag directory"),
        (&meta.replace(&listed, "    - other_0.mcap\n  files"), "does not hold"),
    ];
    for (text, needle) in errors {
        std::fs::write(&meta_path, text).unwrap();
        let e = read_bag(&dir).err().unwrap_or_else(|| panic!("{needle}: accepted")).to_string();
        assert!(e.contains("metadata.yaml") && e.contains(needle), "{needle}: {e}");
    }
    // False counts: read, with a warning naming the metadata and what the file holds.
    std::fs::write(&meta_path, meta.replace("message_count: 50", "message_count: 51")).unwrap();
    let c = read_bag(&dir).unwrap();
    assert_eq!(c.messages.len(), 50);
    assert!(c.warnings.iter().any(|w| w.contains("metadata.yaml says 51 messages, the bag holds 50")), "{:?}", c.warnings);
    // A second .mcap file: metadata says which one; without metadata it is an error naming both.
    std::fs::write(&meta_path, &meta).unwrap();
    std::fs::copy(mcap_file(&dir), dir.join("aaa_0.mcap")).unwrap();
    let c = read_bag(&dir).unwrap();
    assert_eq!(c.files, vec![dir.join(&name)], "only the listed file is read");
    std::fs::remove_file(&meta_path).unwrap();
    let e = read_bag(&dir).err().expect("two files and no metadata: which one?").to_string();
    assert!(e.contains("aaa_0.mcap") && e.contains(&name) && e.contains("which of its 2"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

/// A FIFO where a bag file should be is refused at once instead of blocking the reader.
#[test]
fn a_fifo_is_not_read() {
    let dir = tmp("fifo");
    std::fs::create_dir_all(&dir).unwrap();
    let fifo = dir.join("f_0.mcap");
    let ok = std::process::Command::new("mkfifo").arg(&fifo).status().unwrap().success();
    assert!(ok, "mkfifo");
    let (tx, rx) = std::sync::mpsc::channel();
    let d = dir.clone();
    std::thread::spawn(move || tx.send(read_bag(&d).map(|_| ()).map_err(|e| e.to_string())).unwrap());
    let r = rx.recv_timeout(std::time::Duration::from_secs(10)).expect("read_bag blocked on a FIFO");
    let e = r.unwrap_err();
    assert!(e.contains("f_0.mcap") && e.contains("not a regular file"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_bag_file_that_links_out_of_the_bag_is_refused_and_a_fifo_is_not_read() {
    // A bag is a directory of its own files: a .mcap that is a symlink to a file elsewhere
    // (here another bag's, with or without metadata naming it) is refused, not read.
    let other = tmp("outside");
    write_bag(&other, 4);
    let outside = mcap_file(&other);
    let bag = tmp("links-out");
    write_bag(&bag, 4);
    let inside = mcap_file(&bag);
    std::fs::remove_file(&inside).unwrap();
    std::os::unix::fs::symlink(&outside, &inside).unwrap();
    let e = read_bag(&bag).unwrap_err().to_string();
    assert!(e.contains("outside the bag directory"), "{e}");
    std::fs::remove_file(bag.join("metadata.yaml")).unwrap();
    let e = read_bag(&bag).unwrap_err().to_string();
    assert!(e.contains("outside the bag directory"), "{e}");
    // A link inside the bag is fine.
    std::fs::remove_file(&inside).unwrap();
    std::fs::copy(&outside, bag.join("real.mcap.data")).unwrap();
    std::os::unix::fs::symlink(bag.join("real.mcap.data"), &inside).unwrap();
    assert_eq!(read_bag(&bag).unwrap().messages.len(), 4);
    // Metadata that is a FIFO is refused at once.
    let fifo = bag.join("metadata.yaml");
    assert!(std::process::Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let e = read_bag(&bag).unwrap_err().to_string();
    assert!(e.contains("not a regular file"), "{e}");
}

#[test]
fn a_record_length_that_does_not_fit_its_record_is_damage_not_an_allocation() {
    // A string's length prefix inside a record claiming 4 GB (found by tests/fuzz.rs: the
    // mcap reader allocated it up front) is named as damage; reading goes on.
    let dir = tmp("huge-length");
    write_bag(&dir, 20);
    let file = mcap_file(&dir);
    let mut bytes = std::fs::read(&file).unwrap();
    assert_eq!(bytes[8], 0x01, "the header record follows the magic");
    bytes[17..21].copy_from_slice(&0xff00_0000u32.to_le_bytes());
    std::fs::write(&file, &bytes).unwrap();
    let c = read_bag(&dir).unwrap();
    assert!(c.damage.iter().any(|d| d.to_string().contains("profile claims 4278190080 bytes")), "{:?}", c.damage);
    assert_eq!(c.messages.len(), 20, "the messages after it are read");
}

#[test]
fn custom_data_goes_into_the_metadata_and_independent_readers_accept_it() {
    // The recorder's lost-sample counts travel in rosbag2's custom_data map.
    let dir = tmp("custom-data");
    let mut w = BagWriter::create(&dir).unwrap();
    let qos = OfferedQos { reliable: true, transient_local: false, depth: 10 };
    w.add_topic(TopicInfo { name: "/a".into(), type_name: "test_msgs/msg/Blob".into(), qos }, SCHEMA).unwrap();
    w.write("/a", 1_000, 0, &[0, 1, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0]).unwrap();
    w.set_custom_data("lost_samples", "3");
    w.set_custom_data("lost_samples/a", "3");
    w.set_custom_data("a \"quoted\" key", "line\nbreak");
    w.finish().unwrap();
    let m = rosbag::metadata::read(&dir).unwrap().unwrap();
    assert_eq!(m.custom_data.get("lost_samples").map(String::as_str), Some("3"));
    assert_eq!(m.custom_data.get("lost_samples/a").map(String::as_str), Some("3"));
    assert_eq!(m.custom_data.get("a \"quoted\" key").map(String::as_str), Some("line\nbreak"));
    independent_readback(&dir);
}
