//! A lossy, thin link between the vehicle and the ground (issue 21, item 1): the free-running
//! 1x game split across two network namespaces joined by a veth pair. The ground host runs
//! the plant and the sensor (the simulated world) and records; the vehicle host runs the
//! onboard nodes (estimator, decider, planner) and records too, on its own side. Loss is
//! made with nftables (`numgen random mod 100 < N drop` on each side's output to the link)
//! and a thin link with the `tbf` qdisc (this kernel has no netem).
//!
//! Each condition reports herding, the plant's detection-to-setpoint latency (the wall time
//! from a sensor frame to the setpoint that answers it, both ways over the link; frames
//! never answered are counted apart), and the ground bag's completeness: what its recorder
//! counted as lost (sequence gaps, in the bag's metadata) against the vehicle's own lossless
//! recording of the same topics. The suite plays 40 s games; `SHEPHERD_LINK_GAME_S=600`
//! plays whole ones for the figures.

#[allow(dead_code)]
mod netns;

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn game_s() -> u64 {
    std::env::var("SHEPHERD_LINK_GAME_S").ok().and_then(|s| s.parse().ok()).unwrap_or(40)
}

/// The script that builds the two hosts and plays the game: `$LOSS` percent dropped each
/// way, `$RATE` (tbf) when set.
const SPLIT: &str = r#"
S="$SHEPHERD"; L="$LAUNCH"; D="$GAME_S"
COMMON="--arg lockstep:=false --arg discovery_range:=SUBNET --set arena.duration=$D --timeout $((D+120)) --json"
# The vehicle host: a network namespace of its own, waiting for its end of the link.
# It records only what it publishes (an onboard recorder; the ground one records all).
VREC="$RECORDER --ros-args -p output:=vbags/vehicle -p 'topics:=[/planner/setpoint, /arena/state, /decider/decision, /planner/status]'"
unshare --net sh -c "while ! ip -o addr show veth1 2>/dev/null | grep -q 10.0.0.2; do sleep 0.05; done; mkdir -p vbags; $VREC 2> vrec.err & R=\$!; $S launch $L --arg run_ground:=false $COMMON --no-record; kill -INT \$R; wait \$R" > vehicle.json 2> vehicle.err &
VPID=$!
sleep 0.3
ip link add veth0 type veth peer name veth1
ip link set veth1 netns $VPID
ip addr add 10.0.0.1/24 dev veth0; ip link set veth0 multicast on; ip link set veth0 up
ip route del 224.0.0.0/4 dev lo; ip route add 224.0.0.0/4 dev veth0
nsenter -t $VPID -n sh -c 'ip link set lo up; ip link set lo multicast on; ip addr add 10.0.0.2/24 dev veth1; ip link set veth1 multicast on; ip link set veth1 up; ip route add 224.0.0.0/4 dev veth1'
for side in ground vehicle; do
  if [ $side = ground ]; then X=""; IF=veth0; else X="nsenter -t $VPID -n"; IF=veth1; fi
  if [ "$LOSS" -gt 0 ]; then printf 'table inet loss {\n chain out {\n  type filter hook output priority 0;\n  oifname "%s" numgen random mod 100 < %s drop\n }\n}\n' $IF $LOSS | $X nft -f -; fi
  if [ -n "$RATE" ]; then $X tc qdisc add dev $IF root tbf rate $RATE burst 32kbit latency 400ms; fi
done
$S launch $L --arg run_vehicle:=false $COMMON --bag-dir gbags $GROUND_TOPICS > ground.json 2> ground.err || echo "ground launch exited $?" >> ground.err
ip -s link show veth0 > link.txt 2>&1 || true
wait $VPID || echo "vehicle launch exited $?" >> vehicle.err
"#;

struct Run {
    ground: serde_json::Value,
    ground_bag: rosbag::BagContents,
    ground_meta: rosbag::metadata::Metadata,
    vehicle_bag: rosbag::BagContents,
}

fn only_dir(d: &Path) -> PathBuf {
    std::fs::read_dir(d).unwrap().filter_map(|e| e.ok().map(|e| e.path())).find(|p| p.is_dir() && p.join("metadata.yaml").exists()).unwrap_or_else(|| panic!("no bag in {}", d.display()))
}

fn split_game(name: &str, loss_pct: u32, rate: Option<&str>, ground_topics: &[&str]) -> Run {
    netns::require_unshare();
    netns::require_nodes();
    assert!(std::process::Command::new("nft").arg("--version").output().is_ok_and(|o| o.status.success()), "the link tests need nftables' nft (tests/run.sh installs it)");
    let dir = std::env::temp_dir().join(format!("shepherd-link-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let out = netns::isolated(SPLIT, "")
        .current_dir(&dir)
        .env("SHEPHERD", netns::bin("shepherd"))
        .env("RECORDER", netns::bin("bag_recorder"))
        .env("LAUNCH", root().join("launch_configs/sim.yaml"))
        .env("GAME_S", game_s().to_string())
        .env("LOSS", loss_pct.to_string())
        .env("RATE", rate.unwrap_or(""))
        .env("GROUND_TOPICS", if ground_topics.is_empty() { String::new() } else { format!("--record-topics {}", ground_topics.join(" ")) })
        .env("SHEPHERD_CACHE_DIR", std::env::temp_dir().join("shepherd-link-cache"))
        .output()
        .unwrap();
    let err = |f: &str| std::fs::read_to_string(dir.join(f)).unwrap_or_default().lines().filter(|l| !l.contains("[INFO]")).collect::<Vec<_>>().join("\n");
    assert!(out.status.success(), "{}\nground: {}\nvehicle: {}", String::from_utf8_lossy(&out.stderr), err("ground.err"), err("vehicle.err"));
    let ground: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("ground.json")).unwrap()).unwrap_or_else(|e| panic!("ground: {e}: {}", err("ground.err")));
    let g = only_dir(&dir.join("gbags"));
    let v = only_dir(&dir.join("vbags"));
    Run { ground, ground_bag: rosbag::read_bag(&g).unwrap(), ground_meta: rosbag::metadata::read(&g).unwrap().unwrap(), vehicle_bag: rosbag::read_bag(&v).unwrap() }
}

/// The plant's latency line from the ground bag's /rosout: (frames answered, p50, p99) ms.
fn latency(bag: &rosbag::BagContents) -> Option<(u64, f64, f64)> {
    for m in bag.messages.iter().filter(|m| m.topic == "/rosout") {
        let Some(log) = node_runtime::raw::decode_serialized::<shepherd_msgs::rcl_interfaces::msg::Log>(&m.data) else { continue };
        if let Some(rest) = log.msg.strip_prefix("detection-to-setpoint latency over ") {
            let n: u64 = rest.split(' ').next()?.parse().ok()?;
            let num = |key: &str| -> Option<f64> { rest.split(key).nth(1)?.split(' ').next()?.parse().ok() };
            return Some((n, num("p50 ")?, num("p99 ")?));
        }
    }
    None
}

fn count(bag: &rosbag::BagContents, topic: &str) -> u64 {
    bag.messages.iter().filter(|m| m.topic == topic).count() as u64
}

/// The header stamp of a message whose type starts with std_msgs/Header (CDR: the 4-byte
/// encapsulation, then sec and nanosec), ns.
fn stamp(m: &rosbag::StoredMessage) -> i64 {
    let sec = i32::from_le_bytes(m.data[4..8].try_into().unwrap());
    let nsec = u32::from_le_bytes(m.data[8..12].try_into().unwrap());
    i64::from(sec) * 1_000_000_000 + i64::from(nsec)
}

/// The stamps of `topic`'s messages in `bag`.
fn stamps(bag: &rosbag::BagContents, topic: &str) -> Vec<i64> {
    bag.messages.iter().filter(|m| m.topic == topic).map(stamp).collect()
}

fn lost(meta: &rosbag::metadata::Metadata, topic: &str) -> u64 {
    meta.custom_data.get(&format!("lost_samples{topic}")).map_or(0, |v| v.parse().unwrap())
}

/// One condition: the game is played to its end; the vehicle answers frames; the ground bag
/// holds, with what its recorder counted as lost, what the vehicle published (its own bag).
fn check(name: &str, loss_pct: u32, rate: Option<&str>, ground_topics: &[&str]) -> (u64, u64) {
    let _serial = netns::serial();
    let r = split_game(name, loss_pct, rate, ground_topics);
    let frames = count(&r.ground_bag, "/arena/detections");
    let (answered, p50, p99) = latency(&r.ground_bag).unwrap_or((0, f64::NAN, f64::NAN));
    let all = ["/planner/setpoint", "/arena/state", "/decider/decision", "/planner/status"];
    let topics: Vec<&str> = all.iter().copied().filter(|t| ground_topics.is_empty() || ground_topics.contains(t)).collect();
    let mut cells = Vec::new();
    for t in topics {
        let (gs, l, vs) = (stamps(&r.ground_bag, t), lost(&r.ground_meta, t), stamps(&r.vehicle_bag, t));
        let (first, last) = (gs.iter().min().copied().unwrap_or(i64::MAX), gs.iter().max().copied().unwrap_or(i64::MIN));
        // What the vehicle published (its own bag) between the first and the last sample the
        // ground received: each one reached the ground bag or was counted lost. Before the
        // first and after the last, the ground's recorder cannot know of a sample (no later
        // one shows the gap): those are reported, not counted.
        let within = vs.iter().filter(|&&x| x >= first && x <= last).count() as u64;
        let (before, after) = (vs.iter().filter(|&&x| x < first).count(), vs.iter().filter(|&&x| x > last).count());
        let g = gs.len() as u64;
        cells.push(format!("{t} {g} + {l} lost of {within} (and {before} before, {after} after the ground's first and last)"));
        assert!((g + l).abs_diff(within) <= 2 + within / 200, "{name}: {t}: the ground bag holds {g}, its recorder counted {l} lost, the vehicle published {within} in that span");
        if loss_pct == 0 && rate.is_none() {
            assert_eq!(l, 0, "{name}: {t}: nothing is lost on a clean link");
        }
    }
    println!(
        "link {name}: herded {} d_sum {:.1} m; latency p50 {p50:.1} ms p99 {p99:.1} ms over {answered} of {frames} frames; lost_samples {}; {}",
        r.ground["herded"],
        r.ground["driven_distance_m"].as_f64().unwrap_or(f64::NAN),
        r.ground_meta.custom_data.get("lost_samples").map_or("-", |s| s.as_str()),
        cells.join(", ")
    );
    assert_eq!(r.ground["finished"], true, "{name}: {}", r.ground);
    assert_eq!(r.ground["sim_time_s"].as_f64(), Some(game_s() as f64), "{name}: the plant plays the whole game at 1x");
    assert!(r.ground_meta.custom_data.contains_key("lost_samples"), "the bag's metadata says what was lost: {:?}", r.ground_meta.custom_data);
    (answered, frames)
}

/// Loss: the control loop goes on through the link; most frames are answered by a setpoint
/// within a second (reliable topics repair what was dropped).
#[test]
fn a_clean_link() {
    let (answered, frames) = check("clean", 0, None, &[]);
    assert!(answered * 10 >= frames * 9, "{answered} of {frames} frames answered");
}

#[test]
fn five_percent_loss() {
    let (answered, frames) = check("loss5", 5, None, &[]);
    assert!(answered * 10 >= frames * 8, "{answered} of {frames} frames answered");
}

#[test]
fn twenty_percent_loss() {
    let (answered, frames) = check("loss20", 20, None, &[]);
    assert!(answered * 2 >= frames, "{answered} of {frames} frames answered");
}

/// 1 Mbit/s: the set's own traffic across the link (odometry, detections, clock and score
/// one way at 50 Hz and 10 Hz, setpoints, status and telemetry the other) is about what the
/// link carries, the setpoints queue behind it and the loop starves: measured, reported in
/// docs/faults.md as a missed goal. What holds: the game is played to its end and the bag
/// says what it holds and what it lost.
#[test]
fn a_one_megabit_link() {
    check("1mbit", 0, Some("1mbit"), &[]);
}
