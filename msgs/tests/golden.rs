//! Golden vectors: the CDR bytes of the generated Rust types equal what rosbags serializes
//! from the same .msg and .srv definitions (tests/interop/golden.py), for every message type
//! and every half of every service, each with a full value and an empty one (empty sequences
//! and strings), and rosbags' bytes decode to the same value.

use byteorder::LittleEndian;
use shepherd_msgs::{for_each_message_type, for_each_service_half, RosMessage};

fn python() -> String {
    std::env::var("SHEPHERD_PYTHON").unwrap_or_else(|_| {
        let venv = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../.venv/bin/python");
        assert!(venv.exists(), "the golden-vector test needs Python with rosbags: run ./tests/run.sh (it creates .venv) or set SHEPHERD_PYTHON");
        venv.display().to_string()
    })
}

fn hex(s: &str) -> Vec<u8> {
    (0..s.len()).step_by(2).map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap()).collect()
}

fn check<T: RosMessage + PartialEq + std::fmt::Debug>(name: &str, golden: &serde_json::Value) {
    check_one::<T>(name, golden);
    check_one::<T>(&format!("{name}#empty"), golden);
}

fn check_one<T: RosMessage + PartialEq + std::fmt::Debug>(name: &str, golden: &serde_json::Value) {
    let g = &golden[name];
    assert!(!g.is_null(), "rosbags made no vector for {name}");
    let value: T = serde_json::from_value(g["value"].clone()).unwrap_or_else(|e| panic!("{name}: value does not fit the Rust type: {e}"));
    let want = hex(g["cdr"].as_str().unwrap());
    assert_eq!(&want[..4], &[0, 1, 0, 0], "{name}: little-endian plain CDR header");
    let ours = cdr_encoding::to_vec::<T, LittleEndian>(&value).unwrap();
    assert_eq!(ours, want[4..], "{name}: CDR bytes differ from rosbags'");
    let (back, used) = cdr_encoding::from_bytes::<T, LittleEndian>(&want[4..]).unwrap();
    assert_eq!(back, value, "{name}: rosbags' bytes decode to another value");
    assert_eq!(used, want.len() - 4, "{name}: bytes left over");
}

#[test]
fn cdr_bytes_equal_rosbags_for_every_message_type() {
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/interop/golden.py");
    let out = std::process::Command::new(python()).arg(&script).output().expect("python runs");
    assert!(out.status.success(), "golden.py failed: {}", String::from_utf8_lossy(&out.stderr));
    let golden: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let mut n = 0;
    macro_rules! one {
        ($t:ty, $name:expr) => {
            check::<$t>($name, &golden);
            n += 1;
        };
    }
    for_each_message_type!(one);
    assert_eq!(n, shepherd_msgs::ALL_TYPES.len());
    for_each_service_half!(one);
    assert!(n > shepherd_msgs::ALL_TYPES.len() + 10, "the service halves are checked too");
    assert_eq!(2 * n, golden.as_object().unwrap().len(), "every .msg and .srv file has its vectors and a Rust type");
}

/// The upstream layouts under msgs/upstream/ are the real ones: rosbags' built-in ROS 2 Jazzy
/// store (an independent copy of common_interfaces, rcl_interfaces, rosgraph_msgs) has the
/// same fields, types and constants for each.
#[test]
fn upstream_layouts_equal_the_ros2_jazzy_definitions() {
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/interop/upstream_check.py");
    let out = std::process::Command::new(python()).arg(&script).output().expect("python runs");
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|_| panic!("upstream_check.py: {}", String::from_utf8_lossy(&out.stderr)));
    assert_eq!(report["errors"], serde_json::json!([]), "{report}");
    assert!(report["checked"].as_u64().unwrap() >= 20, "{report}");
    assert!(out.status.success());
}
