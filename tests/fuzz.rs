//! Fuzzing every input a user or a peer hands the node set (issue 21, item 2): CDR samples
//! of every message type, MAVLink datagrams into the bridge, `--ros-args`, parameter files,
//! launch files, rules files, LUT, predictor and DQN files, and bag files.
//!
//! Each target mutates a corpus of valid inputs (this repository's files and encodings made
//! here) with seeded, deterministic mutations: bit flips, interesting bytes, inserted,
//! deleted, duplicated and spliced ranges, truncation. It is mutation fuzzing, not
//! coverage-guided (the stable toolchain here has no libFuzzer instrumentation). Every input
//! must not panic, must finish within `HANG_S`, and no single allocation may exceed
//! `MAX_ALLOCATION` (the counting allocator below refuses it and names the target). Each
//! target runs for `SHEPHERD_FUZZ_MS` milliseconds (default 1500; longer on demand:
//! `SHEPHERD_FUZZ_MS=600000 cargo test --release -p shepherd --test fuzz -- --nocapture`)
//! from seed `SHEPHERD_FUZZ_SEED` (default 1), and prints its number of executions.

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// The largest single allocation an input may cause.
const MAX_ALLOCATION: usize = 1 << 30;
/// An input that takes longer than this is a hang.
const HANG_S: f64 = 5.0;

struct Guarded;
static FUZZING: AtomicBool = AtomicBool::new(false);
static TARGET: std::sync::Mutex<&'static str> = std::sync::Mutex::new("");
static ITERATION: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Guarded {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if layout.size() > MAX_ALLOCATION && FUZZING.load(Ordering::Relaxed) {
            refuse(layout.size());
            return std::ptr::null_mut();
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if new_size > MAX_ALLOCATION && FUZZING.load(Ordering::Relaxed) {
            refuse(new_size);
            return std::ptr::null_mut();
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Says which input asked for too much (the process then aborts on the failed allocation).
fn refuse(size: usize) {
    let it = ITERATION.load(Ordering::Relaxed);
    let target = TARGET.try_lock().map(|t| *t).unwrap_or("?");
    let msg = format!("\nfuzz: target {target}, input {it}: an allocation of {size} bytes (more than {MAX_ALLOCATION}) was refused\n");
    // SAFETY: write(2) on stderr with a valid buffer; no allocation happens here after format.
    unsafe { libc_write(2, msg.as_ptr(), msg.len()) };
}

extern "C" {
    #[link_name = "write"]
    fn libc_write(fd: i32, buf: *const u8, count: usize) -> isize;
}

#[global_allocator]
static ALLOCATOR: Guarded = Guarded;

/// SplitMix64: the mutations' seeded stream.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            (self.next() % n as u64) as usize
        }
    }
}

const INTERESTING: [u8; 10] = [0, 1, 0x7f, 0x80, 0xff, b'[', b'{', b'"', b':', b'\n'];

/// One mutation of `input` (sometimes several), spliced with `corpus` entries now and then.
fn mutate(rng: &mut Rng, input: &[u8], corpus: &[Vec<u8>]) -> Vec<u8> {
    let mut v = input.to_vec();
    for _ in 0..1 + rng.below(4) {
        let len = v.len();
        match rng.below(9) {
            0 if len > 0 => {
                let i = rng.below(len);
                v[i] ^= 1 << rng.below(8);
            }
            1 if len > 0 => {
                let i = rng.below(len);
                v[i] = INTERESTING[rng.below(INTERESTING.len())];
            }
            2 => {
                let i = rng.below(len + 1);
                let n = 1 + rng.below(16);
                let bytes: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
                v.splice(i..i, bytes);
            }
            3 if len > 0 => {
                let i = rng.below(len);
                let n = 1 + rng.below((len - i).min(64));
                v.drain(i..i + n);
            }
            4 if len > 0 => {
                let i = rng.below(len);
                let n = 1 + rng.below((len - i).min(256));
                let copy = v[i..i + n].to_vec();
                let at = rng.below(len + 1);
                v.splice(at..at, copy);
            }
            5 if len > 0 => v.truncate(rng.below(len)),
            6 if !corpus.is_empty() => {
                let other = &corpus[rng.below(corpus.len())];
                if !other.is_empty() {
                    let i = rng.below(other.len());
                    let n = 1 + rng.below((other.len() - i).min(512));
                    let at = rng.below(len + 1);
                    v.splice(at..at, other[i..i + n].iter().copied());
                }
            }
            7 if len >= 4 => {
                // A little-endian u32 somewhere set to a boundary value (a length, a count).
                let i = rng.below(len - 3);
                let x: u32 = [0, 1, 0x7fff_ffff, 0xffff_ffff, 0x0100_0000, 65_536][rng.below(6)];
                v[i..i + 4].copy_from_slice(&x.to_le_bytes());
            }
            _ => {
                let i = rng.below(len + 1);
                v.insert(i, INTERESTING[rng.below(INTERESTING.len())]);
            }
        }
    }
    v
}

fn budget() -> Duration {
    Duration::from_millis(std::env::var("SHEPHERD_FUZZ_MS").ok().and_then(|s| s.parse().ok()).unwrap_or(1500))
}

fn seed() -> u64 {
    std::env::var("SHEPHERD_FUZZ_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(1)
}

static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Runs `target` on mutations of `corpus` for the budget; fails on a panic or a hang,
/// saving the input under `target/fuzz-failures/`.
fn fuzz(name: &'static str, corpus: Vec<Vec<u8>>, target: impl Fn(&[u8])) {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    assert!(!corpus.is_empty(), "{name}: an empty corpus");
    *TARGET.lock().unwrap() = name;
    let mut rng = Rng(seed() ^ name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)));
    // The corpus itself must be handled too.
    let mut inputs: Vec<Vec<u8>> = corpus.clone();
    let start = Instant::now();
    let mut n = 0usize;
    let quiet = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let mut failure = None;
    while start.elapsed() < budget() || n < corpus.len() {
        let input = if n < corpus.len() {
            corpus[n].clone()
        } else {
            let pick = rng.below(inputs.len());
            mutate(&mut rng, &inputs[pick], &corpus)
        };
        ITERATION.store(n, Ordering::Relaxed);
        FUZZING.store(true, Ordering::Relaxed);
        let t = Instant::now();
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| target(&input)));
        let took = t.elapsed().as_secs_f64();
        FUZZING.store(false, Ordering::Relaxed);
        if r.is_err() || took > HANG_S {
            failure = Some((input, if r.is_err() { "panicked".to_string() } else { format!("took {took:.1} s") }));
            break;
        }
        // Keep some mutants as seeds of further mutation (a crude queue).
        if n >= corpus.len() && rng.below(16) == 0 && inputs.len() < 4096 {
            inputs.push(input);
        }
        n += 1;
    }
    std::panic::set_hook(quiet);
    if let Some((input, why)) = failure {
        let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("fuzz-failures");
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join(format!("{name}-{}-{n}.bin", seed()));
        std::fs::write(&file, &input).unwrap();
        // Run it again outside catch_unwind's silence, to show the panic.
        let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| target(&input)));
        panic!("fuzz target {name}: input {n} (seed {}) {why}; saved as {}", seed(), file.display());
    }
    println!("fuzz {name}: {n} inputs in {:.1} s, no panic, hang or oversized allocation (seed {})", start.elapsed().as_secs_f64(), seed());
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn files(dir: &str, ext: &str) -> Vec<Vec<u8>> {
    let mut out: Vec<Vec<u8>> = std::fs::read_dir(root().join(dir)).unwrap().filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.extension().is_some_and(|x| x == ext)).map(|p| std::fs::read(p).unwrap()).collect();
    out.sort();
    out
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

#[test]
fn cdr_samples_of_every_message_type() {
    use node_runtime::raw::{decode_serialized, encode};
    let mut corpus = Vec::new();
    macro_rules! encoded {
        ($t:ty, $name:expr) => {{
            let mut v = vec![0u8, 1, 0, 0];
            v.extend(encode(&<$t>::default()));
            corpus.push(v);
        }};
    }
    shepherd_msgs::for_each_message_type!(encoded);
    macro_rules! decode {
        ($t:ty, $name:expr) => {{
            let _ = decode_serialized::<$t>(DATA.with(|d| d.borrow().clone()).as_slice());
        }};
    }
    thread_local! { static DATA: std::cell::RefCell<Vec<u8>> = const { std::cell::RefCell::new(Vec::new()) }; }
    fuzz("cdr", corpus, |bytes| {
        DATA.with(|d| *d.borrow_mut() = bytes.to_vec());
        shepherd_msgs::for_each_message_type!(decode);
    });
}

#[test]
fn mavlink_datagrams_into_the_bridge() {
    use mavlink_bridge::wire::{parse_datagram, MavHeader, MavMessage};
    use mavlink::dialects::common as c;
    let h = MavHeader { system_id: 1, component_id: 1, sequence: 7 };
    let msgs = [
        MavMessage::HEARTBEAT(c::HEARTBEAT_DATA { autopilot: c::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA, ..Default::default() }),
        MavMessage::LOCAL_POSITION_NED(c::LOCAL_POSITION_NED_DATA { time_boot_ms: 1000, x: 1.0, y: 2.0, z: -1.0, ..Default::default() }),
        MavMessage::ATTITUDE_QUATERNION(c::ATTITUDE_QUATERNION_DATA { time_boot_ms: 1000, q1: 1.0, ..Default::default() }),
        MavMessage::ODOMETRY(c::ODOMETRY_DATA { time_usec: 1_000_000, q: [1.0, 0.0, 0.0, 0.0], ..Default::default() }),
        MavMessage::TIMESYNC(c::TIMESYNC_DATA { tc1: 5, ts1: 9, ..Default::default() }),
        MavMessage::EXTENDED_SYS_STATE(c::EXTENDED_SYS_STATE_DATA::default()),
        MavMessage::SYS_STATUS(c::SYS_STATUS_DATA::default()),
        MavMessage::COMMAND_ACK(c::COMMAND_ACK_DATA::default()),
    ];
    let mut corpus = Vec::new();
    for m in &msgs {
        let mut v = Vec::new();
        mavlink::write_versioned_msg(&mut v, mavlink::MavlinkVersion::V2, h, m).unwrap();
        corpus.push(v);
    }
    corpus.push(corpus.concat());
    let bridge = std::cell::RefCell::new(mavlink_bridge::MavlinkBridge::from_params(&mavlink_bridge::MavlinkBridgeNodeParams::default()).unwrap());
    let t = std::cell::Cell::new(0.0f64);
    fuzz("mavlink", corpus, |bytes| {
        let (got, _) = parse_datagram(bytes);
        for (h, m) in got {
            t.set(t.get() + 0.01);
            let _ = bridge.borrow_mut().receive(&h, &m, t.get());
            let _ = bridge.borrow_mut().due_requests(t.get());
        }
    });
}

#[test]
fn ros_args_command_lines() {
    let corpus: Vec<Vec<u8>> = [
        "--ros-args -p use_sim_time:=true -p planner.rho:=1.5 --params-file p.yaml -r __node:=dec2 -r __ns:=/team -r /a:=/b -r other:__node:=x -- tail",
        "--verbose --ros-args --log-level WARN --log-level team.dec:=debug -e /enclave --disable-rosout-logs",
        "--ros-args -p 'rules:=[1, {a: b}]' -r ~/x:=y",
    ]
    .iter()
    .map(|s| s.as_bytes().to_vec())
    .collect();
    fuzz("ros_args", corpus, |bytes| {
        let argv: Vec<String> = text(bytes).split(' ').map(String::from).collect();
        let _ = node_runtime::RosArgs::parse(argv, "decider");
    });
}

#[test]
fn parameter_files() {
    fuzz("param_file", files("launch_configs/params", "yaml"), |bytes| {
        let _ = node_runtime::args::params_from_yaml(&text(bytes), "/team/decider");
    });
}

#[test]
fn launch_files() {
    let dir = root().join("launch_configs");
    let path = dir.join("fuzzed.yaml");
    fuzz("launch", files("launch_configs", "yaml"), |bytes| {
        let _ = launcher::plan::LaunchPlan::parse(&text(bytes), &path, &[]);
    });
}

#[test]
fn rules_files() {
    let mut corpus = files("docs/rules", "yaml");
    corpus.push(game_model::Rules::iarc().to_yaml().into_bytes());
    corpus.push(serde_json::to_vec(&game_model::Rules::paper()).unwrap());
    fuzz("rules", corpus, |bytes| {
        let t = text(bytes);
        let _ = game_model::Rules::layered(game_model::PresetName::Iarc, Some(("fuzzed.yaml", &t)), &[]);
        let first = t.lines().next().unwrap_or_default().to_string();
        let _ = game_model::Rules::layered(game_model::PresetName::Paper, None, &[first]);
    });
}

fn predictor() -> game_model::ActionDelayPredictor {
    game_model::ActionDelayPredictor { cruise_intercept_s: 0.6, cruise_s_per_m: 0.35, track_s: 0.84, approach_head_s: 2.2, approach_top_s: 1.3, detour_clearance_m: 2.5, detour_s_per_m: 5.4 }
}

#[test]
fn lut_files() {
    let rules = game_model::Rules::paper();
    let lut = policies::Lut::build(&rules, &predictor(), 1, 1, &|_| {}).unwrap();
    fuzz("lut", vec![lut.to_json().into_bytes()], |bytes| {
        let _ = policies::Lut::from_json(&text(bytes), &rules);
    });
}

#[test]
fn predictor_files() {
    let rules = game_model::Rules::iarc();
    let file = pipeline::decider::assets::PredictorFile {
        format: pipeline::decider::assets::PREDICTOR_FORMAT.into(),
        preset: rules.preset,
        rules_fingerprint: rules.fingerprint(),
        predictor: predictor(),
        quantile: 0.97,
        obstacle_feature: true,
        coverage_fit: 0.97,
        coverage_fresh: 0.968,
        coverage_fresh_clear: 0.975,
        coverage_fresh_obstructed: 0.96,
        flights: 400,
        seed: 1,
        fitted_on: String::new(),
    };
    let dir = std::env::temp_dir().join(format!("shepherd-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("delay.json");
    fuzz("predictor", vec![serde_json::to_vec_pretty(&file).unwrap()], |bytes| {
        std::fs::write(&path, bytes).unwrap();
        let _ = pipeline::decider::assets::PredictorFile::load(&path, &rules);
    });
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn dqn_weight_files() {
    let rules = game_model::Rules::paper();
    let net = policies::QNet::new(policies::dqn::state_dim(10), &[16, 8], policies::dqn::action_count(10), &mut game_model::rng::stream(1, game_model::rng::Stream::Dqn, 0)).unwrap();
    let meta = policies::DqnMeta { format: policies::dqn::DQN_FORMAT.into(), preset: rules.preset, rules_fingerprint: rules.fingerprint(), predictor: predictor(), hidden: vec![16, 8], robots: 10, steps: 0, seed: 1, gamma: 0.9 };
    fuzz("dqn", vec![net.to_safetensors(&meta).unwrap()], |bytes| {
        let _ = policies::QNet::from_safetensors(bytes, &rules);
    });
}

#[test]
fn bag_files() {
    let dir = std::env::temp_dir().join(format!("shepherd-fuzz-bag-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let src = dir.join("src");
    let mut w = rosbag::BagWriter::create_with(&src, 2048).unwrap();
    let qos = rosbag::OfferedQos { reliable: true, transient_local: false, depth: 10 };
    for t in ["/a", "/b"] {
        w.add_topic(rosbag::TopicInfo { name: t.into(), type_name: "std_msgs/msg/String".into(), qos }, "string data\n").unwrap();
    }
    for k in 0..60u64 {
        let mut data = vec![0u8, 1, 0, 0, 9, 0, 0, 0];
        data.extend_from_slice(format!("message{k:01}\0").as_bytes());
        w.write(if k % 2 == 0 { "/a" } else { "/b" }, 1_000 + k * 1_000_000, 0, &data).unwrap();
    }
    let done = w.finish().unwrap();
    let mcap = rosbag::mcap_path(&done).unwrap();
    let fuzzed = dir.join("fuzzed.mcap");
    fuzz("bag", vec![std::fs::read(&mcap).unwrap()], |bytes| {
        std::fs::write(&fuzzed, bytes).unwrap();
        let _ = rosbag::read_bag(&fuzzed);
    });
    std::fs::remove_dir_all(&dir).ok();
}
