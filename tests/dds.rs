//! The node set over DDS, every participant inside its own private network namespace.

mod netns;

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn cache(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("shepherd-dds-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn json(out: &std::process::Output, what: &str) -> serde_json::Value {
    assert!(out.status.success(), "{what} failed ({}):\n{}\n{}", out.status, String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{what}: not JSON ({e}):\n{}", String::from_utf8_lossy(&out.stdout)))
}

fn bits(v: &serde_json::Value) -> Vec<u64> {
    v.as_array().unwrap().iter().flat_map(|r| r.as_array().unwrap().iter().map(|x| x.as_f64().unwrap().to_bits())).collect()
}

/// Launches `config` in lockstep and compares it with the in-process game of the same seed.
/// `sim_rules` and `launch_rules` are the same rules, given to `shepherd sim` and to
/// `shepherd launch` (which hands them to every node as parameters).
fn lockstep_matches_in_process(preset: &str, config: &str, seed: u64, policy: &str, sim_rules: &[&str], launch_rules: &str) -> serde_json::Value {
    netns::require_unshare();
    netns::require_nodes();
    let cache = cache(&format!("{preset}-{seed}"));
    let seed_text = seed.to_string();
    let mut args = vec!["sim", "--preset", preset, "--policy", policy, "--seed", &seed_text, "--json"];
    args.extend_from_slice(sim_rules);
    let sim = std::process::Command::new(env!("CARGO_BIN_EXE_shepherd")).args(&args).env("SHEPHERD_CACHE_DIR", &cache).output().unwrap();
    let sim = json(&sim, "shepherd sim");
    let script = format!(
        "exec {} launch {} --arg seed:={seed} --arg policy:={policy} {launch_rules} --json --no-record --timeout 300",
        netns::bin("shepherd"),
        root().join("launch_configs").join(config).display()
    );
    let launched = netns::isolated(&script, "").env("SHEPHERD_CACHE_DIR", &cache).output().unwrap();
    let launched = json(&launched, "shepherd launch");
    let e = &sim["episodes"][0];
    assert_eq!(launched["finished"], true);
    assert_eq!(launched["herded"], e["herded"], "herded");
    assert_eq!(launched["lost"], e["lost"], "lost");
    assert_eq!(launched["collisions"], e["collisions"], "collisions");
    assert_eq!(launched["driven_distance_m"].as_f64().unwrap().to_bits(), e["driven_distance_m"].as_f64().unwrap().to_bits(), "d_sum bit for bit");
    assert_eq!(bits(&launched["final_robots"]), bits(&e["final_robots"]), "final robot states bit for bit");
    assert_eq!(launched["failed_nodes"].as_array().unwrap().len(), 0, "{launched}");
    std::fs::remove_dir_all(&cache).ok();
    launched
}

#[test]
fn lockstep_dds_game_equals_in_process_game_paper() {
    let _serial = netns::serial();
    let launched = lockstep_matches_in_process("paper", "sim.yaml", 3, "rollout", &[], "");
    assert_eq!(launched["final_robots"].as_array().unwrap().len(), 10);
}

/// Issue 19: the rigid-body quadrotor (sim_quadrotor.yaml) over DDS plays the in-process
/// game of `shepherd sim --vehicle quadrotor` bit for bit, the decider's predictor fitted on
/// the quadrotor by both (the launcher reads the plant's vehicle model).
#[test]
fn lockstep_dds_game_equals_in_process_game_quadrotor() {
    let _serial = netns::serial();
    let launched = lockstep_matches_in_process("paper", "sim_quadrotor.yaml", 2, "rollout", &["--vehicle", "quadrotor"], "");
    assert!(launched["driven_distance_m"].as_f64().unwrap() > 10.0, "the quadrotor hardly flew: {launched}");
}

/// Issue 19: the MPPI cruise, on the iarc preset (obstacle robots to avoid) with the
/// quadrotor, over DDS plays the in-process game bit for bit (its sampling noise is seeded
/// by step number, not by process).
#[test]
fn lockstep_dds_game_equals_in_process_game_iarc_quadrotor_mppi() {
    let _serial = netns::serial();
    let launched = lockstep_matches_in_process("iarc", "sim_quadrotor.yaml", 3, "rollout", &["--vehicle", "quadrotor", "--cruise", "mppi"], "--arg preset:=iarc --arg cruise:=mppi");
    assert!(launched["driven_distance_m"].as_f64().unwrap() > 10.0, "the quadrotor hardly flew: {launched}");
}

/// Issue 20: the camera-sensed game (sim_camera.yaml: iarc, quadrotor, anonymous
/// detections tracked by the estimator, a decider that searches) over DDS plays the
/// in-process game of `shepherd sim --sensor camera` bit for bit: the cameras' noise is
/// drawn once per step, the tracker and the search are deterministic in the step order.
#[test]
fn lockstep_dds_game_equals_in_process_game_camera() {
    let _serial = netns::serial();
    let launched = lockstep_matches_in_process("iarc", "sim_camera.yaml", 3, "rollout", &["--vehicle", "quadrotor", "--sensor", "camera"], "");
    assert!(launched["herded"].as_u64().unwrap() >= 1, "the camera game herded nothing: {launched}");
}

#[test]
fn the_dqn_runs_as_the_decider_node_like_in_process() {
    let _serial = netns::serial();
    netns::require_unshare();
    let dir = cache("dqn-weights");
    std::fs::create_dir_all(&dir).unwrap();
    let w = dir.join("dqn.safetensors");
    let f = w.display().to_string();
    let trained = std::process::Command::new(env!("CARGO_BIN_EXE_shepherd")).args(["-q", "dqn", "train", "--steps", "400", "--layers", "32", "--eval-every", "400", "--out", &f]).env("SHEPHERD_CACHE_DIR", &dir).output().unwrap();
    assert!(trained.status.success(), "{}", String::from_utf8_lossy(&trained.stderr));
    let launched = lockstep_matches_in_process("paper", "sim.yaml", 6, "dqn", &["--dqn", &f], &format!("--arg dqn_file:={f}"));
    assert!(launched["herded"].as_u64().is_some(), "{launched}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn lockstep_dds_game_follows_a_rules_file_and_single_rules_like_the_in_process_game() {
    let _serial = netns::serial();
    // A rules file through the launch file's rules_file argument, one rule through
    // `shepherd launch --set`: every node must play by both (7 robots, random-side top touches).
    let dir = cache("rules-file");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("seven.yaml");
    std::fs::write(&file, "robots:\n  count: 7\n").unwrap();
    let f = file.display().to_string();
    let launched = lockstep_matches_in_process("paper", "sim.yaml", 5, "rollout", &["--rules", &f, "--set", "robots.top_touch_turn=random_side"], &format!("--arg rules_file:={f} --set robots.top_touch_turn=random_side"));
    assert_eq!(launched["final_robots"].as_array().unwrap().len(), 7, "{launched}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn lockstep_dds_game_equals_in_process_game_iarc_paper_lut() {
    let _serial = netns::serial();
    // The launcher builds the decider's LUT with the decider's default M = 1200, as
    // `shepherd sim` does by default.
    netns::require_unshare();
    let cache = cache("iarc-lut");
    let sim = std::process::Command::new(env!("CARGO_BIN_EXE_shepherd"))
        .args(["sim", "--preset", "iarc", "--policy", "paper-lut", "--seed", "2", "--json"])
        .env("SHEPHERD_CACHE_DIR", &cache)
        .output()
        .unwrap();
    let sim = json(&sim, "shepherd sim");
    let script = format!("exec {} launch {} --arg seed:=2 --arg policy:=paper-lut --json --no-record --timeout 300", netns::bin("shepherd"), root().join("launch_configs/sim_iarc.yaml").display());
    let launched = json(&netns::isolated(&script, "").env("SHEPHERD_CACHE_DIR", &cache).output().unwrap(), "shepherd launch");
    let e = &sim["episodes"][0];
    assert_eq!(launched["herded"], e["herded"]);
    assert_eq!(bits(&launched["final_robots"]), bits(&e["final_robots"]), "final robot states bit for bit");
    std::fs::remove_dir_all(&cache).ok();
}

/// Issue 23 item 1: a node executable given `--help` prints its parameters (with their
/// descriptions) and exits 0 without starting as a node, which would run until stopped
/// (hence the time limit); an option outside `--ros-args` is an error naming it, with the
/// same listing, exit 2. Each node's listing names the parameters every game node has
/// (`use_sim_time`, as rclcpp declares it, and `lockstep`) and one of its own groups.
#[test]
fn a_node_given_help_lists_its_parameters_and_never_starts() {
    netns::require_unshare();
    netns::require_nodes();
    let cases = [("sim_plant", "px4.*"), ("sim_sensor", "sensor.*"), ("arena_estimator", "estimator.*"), ("decider", "policy = "), ("trajectory_planner", "planner.*"), ("px4_bridge", "supervisor.*"), ("mavlink_bridge", "supervisor.*")];
    // Every node of the registry but the recorder (which steps nothing: no lockstep).
    let registry: Vec<&str> = pipeline::nodes::NODES.iter().map(|n| n.exec).filter(|e| *e != "bag_recorder").collect();
    assert_eq!(cases.iter().map(|(n, _)| *n).collect::<Vec<_>>(), registry);
    for (node, own) in cases {
        let out = netns::isolated(&format!("exec timeout 20 {} --help", netns::bin(node)), "").output().unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        assert_eq!(out.status.code(), Some(0), "{node} --help: {}\n{text}{}", out.status, String::from_utf8_lossy(&out.stderr));
        assert!(text.starts_with(&format!("Usage: {node} [--ros-args")), "{node}: {text}");
        for want in ["use_sim_time = false", "lockstep = ", own] {
            assert!(text.contains(want), "{node} --help lacks '{want}':\n{text}");
        }
        assert!(text.lines().filter(|l| l.starts_with("      ") && l.trim().len() > 12).count() >= 5, "{node}: no descriptions:\n{text}");
        let bad = netns::isolated(&format!("exec timeout 20 {} --frobnicate --ros-args -p lockstep:=false", netns::bin(node)), "").output().unwrap();
        let err = String::from_utf8_lossy(&bad.stderr);
        assert_eq!(bad.status.code(), Some(2), "{node} --frobnicate: {}\n{err}", bad.status);
        assert!(err.contains("unknown option '--frobnicate'") && err.contains("use_sim_time = false"), "{node}: {err}");
    }
}

/// TX packets on the test's extra interface before and after a launched game.
fn packets_on_extra_interface(range: &str) -> (u64, u64) {
    packets_on_extra_interface_with(range, "")
}

/// As `packets_on_extra_interface`, with `env` (`NAME=VALUE ...`) before the launcher.
fn packets_on_extra_interface_with(range: &str, env: &str) -> (u64, u64) {
    netns::require_unshare();
    netns::require_nodes();
    let cache = cache(&format!("range-{range}-{}", env.len()));
    let setup = "ip link add shv0 type veth peer name shv1\n\
                 sysctl -qw net.ipv6.conf.shv0.disable_ipv6=1 net.ipv6.conf.shv1.disable_ipv6=1 2>/dev/null || true\n\
                 ip link set shv0 multicast on up\nip link set shv1 multicast on up\n\
                 ip addr add 192.0.2.1/24 dev shv0\nip addr add 192.0.2.2/24 dev shv1\n\
                 tx() { ip -s link show shv0 | awk '/TX:/{getline; print $2}'; }";
    let script = format!(
        "echo TX_BEFORE $(tx)\n{env} {} launch {} --arg discovery_range:={range} --arg seed:=4 --json --no-record --timeout 300 > /dev/null\necho TX_AFTER $(tx)",
        netns::bin("shepherd"),
        root().join("launch_configs/sim.yaml").display()
    );
    // The namespace check of the prologue runs before the extra interface exists.
    let out = netns::isolated(&script, setup).env("SHEPHERD_CACHE_DIR", &cache).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(out.status.success(), "{text}\n{}", String::from_utf8_lossy(&out.stderr));
    let get = |key: &str| text.lines().find_map(|l| l.strip_prefix(key)).and_then(|v| v.trim().parse::<u64>().ok()).unwrap_or_else(|| panic!("no {key} in {text}"));
    std::fs::remove_dir_all(&cache).ok();
    (get("TX_BEFORE"), get("TX_AFTER"))
}

#[test]
fn localhost_discovery_sends_nothing_on_other_interfaces() {
    let _serial = netns::serial();
    let (before, after) = packets_on_extra_interface("LOCALHOST");
    assert_eq!(after - before, 0, "LOCALHOST: {} packets went out on a non-loopback interface", after - before);
    // Control: the default range does use that interface, so the counter can see traffic.
    let (before, after) = packets_on_extra_interface("SUBNET");
    assert!(after - before > 0, "SUBNET sent nothing on the extra interface: the check would not see a leak");
}

/// Humble's `ROS_LOCALHOST_ONLY=1` (issue 10, item 10), with no discovery range given,
/// keeps discovery on this host as LOCALHOST does.
#[test]
fn ros_localhost_only_keeps_discovery_on_this_host() {
    let _serial = netns::serial();
    let (before, after) = packets_on_extra_interface_with("", "ROS_LOCALHOST_ONLY=1");
    assert_eq!(after - before, 0, "ROS_LOCALHOST_ONLY=1: {} packets went out on a non-loopback interface", after - before);
}

fn peer() -> String {
    root().join("tests/interop/peer.py").display().to_string()
}

#[test]
fn cyclonedds_peer_decodes_every_topic_and_sees_the_four_nodes() {
    let _serial = netns::serial();
    netns::require_unshare();
    netns::require_nodes();
    let cache = cache("interop");
    let script = format!(
        "{py} {peer} observe --seconds 120 --ready peer.ready > peer.json &\nfor i in $(seq 300); do [ -f peer.ready ] && break; sleep 0.1; done\n{shepherd} launch {cfg} --quiet-nodes --no-record > launch.txt 2>&1\nwait $!\ncat peer.json",
        py = netns::python(),
        peer = peer(),
        shepherd = netns::bin("shepherd"),
        cfg = root().join("launch_configs/sim_iarc.yaml").display()
    );
    let out = netns::isolated(&script, "").current_dir(&cache).env("SHEPHERD_CACHE_DIR", &cache).output().unwrap();
    let report = json(&out, "cyclonedds peer");
    assert_eq!(report["errors"].as_array().unwrap().len(), 0, "{report}");
    for n in ["/sim_plant", "/sim_sensor", "/arena_estimator", "/decider", "/trajectory_planner"] {
        assert!(report["nodes"].as_array().unwrap().iter().any(|x| x == n), "{n} not in {}", report["nodes"]);
    }
    assert!(report["counts"]["arena_state"].as_u64().unwrap() > 1000);
    assert_eq!(report["finished"], true);
    std::fs::remove_dir_all(&cache).ok();
}

#[test]
fn estimator_names_bad_input_and_keeps_working() {
    let _serial = netns::serial();
    netns::require_unshare();
    netns::require_nodes();
    let dir = cache("inject");
    let script = format!(
        "{est} --ros-args -p lockstep:=false 2> est.log &\n{py} {peer} inject > peer.json; s=$?\nkill -INT $!; wait\ncat peer.json; echo ===; cat est.log; exit $s",
        est = netns::bin("arena_estimator"),
        py = netns::python(),
        peer = peer()
    );
    let out = netns::isolated(&script, "").current_dir(&dir).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(out.status.success(), "{text}\n{}", String::from_utf8_lossy(&out.stderr));
    let (report, log) = text.split_once("===").unwrap();
    let report: serde_json::Value = serde_json::from_str(report).unwrap();
    assert_eq!(report["errors"].as_array().unwrap().len(), 0, "{report}");
    for needle in ["unknown robot id 42", "non-finite detection x", "Failed to deserialize sample bytes", "header.frame_id 'camera_optical' is not a frame"] {
        assert!(log.contains(needle), "estimator log lacks '{needle}':\n{log}");
    }
    // Frame checks (issue 10, item 7): the two camera-frame samples are named once.
    assert_eq!(log.matches("'camera_optical'").count(), 1, "a wrong frame is logged once:\n{log}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_parameter_files_are_named_and_refused() {
    let _serial = netns::serial();
    netns::require_unshare();
    netns::require_nodes();
    let dir = cache("params");
    let cases = [
        ("unknown.yaml", "arena_estimator:\n  ros__parameters:\n    estimator:\n      position_gian: 0.5\n", "unknown parameter 'estimator.position_gian'"),
        ("type.yaml", "arena_estimator:\n  ros__parameters:\n    control_rate_hz: fast\n", "expected a number, got a string"),
        ("range.yaml", "/**:\n  ros__parameters:\n    estimator:\n      position_gain: 2.0\n", "position_gain"),
        ("broken.yaml", "arena_estimator: [1, 2\n", "not YAML"),
    ];
    for (file, text, needle) in cases {
        let path = dir.join(file);
        std::fs::write(&path, text).unwrap();
        let script = format!("exec {} --ros-args --params-file {}", netns::bin("arena_estimator"), path.display());
        let out = netns::isolated(&script, "").output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr).to_string();
        assert_eq!(out.status.code(), Some(1), "{file}: {err}");
        assert!(err.contains(needle), "{file}: error does not say '{needle}': {err}");
        // A value from a file names the file; a check across values names the value.
        if file != "range.yaml" {
            assert!(err.contains(&path.display().to_string()), "{file}: error does not name the file: {err}");
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn parameters_get_and_set_in_the_rmw_cyclonedds_format() {
    let _serial = netns::serial();
    netns::require_unshare();
    netns::require_nodes();
    let dir = cache("params-cyclone");
    let script = format!(
        "{est} --ros-args -p lockstep:=false 2> est.log &\n{py} {peer} params > peer.json; s=$?\nkill -INT $!; wait\ncat peer.json; exit $s",
        est = netns::bin("arena_estimator"),
        py = netns::python(),
        peer = peer()
    );
    let out = netns::isolated(&script, "").current_dir(&dir).output().unwrap();
    let report = json(&out, "cyclonedds parameter client");
    assert_eq!(report["errors"].as_array().unwrap().len(), 0, "{report}");
    assert_eq!(report["first"], 0.4);
    assert_eq!(report["after"], 0.55);
    std::fs::remove_dir_all(&dir).ok();
}

/// A Fast DDS client that calls the parameter services exactly as rmw_fastrtps does (the
/// DDS under ROS 2's default RMW: related_sample_identity = its reply reader with an
/// unknown sequence number; a reply is its own only with the request's sequence number)
/// gets, sets and re-reads a parameter, and is refused an out-of-range value with the
/// reason.
#[test]
fn a_fast_dds_client_as_rmw_fastrtps_gets_and_sets_parameters() {
    let _serial = netns::serial();
    netns::require_unshare();
    netns::require_nodes();
    let peer = netns::fastdds_peer();
    let dir = cache("params-fastdds-peer");
    let script = format!(
        "{est} --ros-args -p lockstep:=false 2> est.log &\n{peer} params /arena_estimator estimator.heading_gain 0.25 7 > peer.json; s=$?\nkill -INT $!; wait\ncat peer.json; exit $s",
        est = netns::bin("arena_estimator"),
    );
    let out = netns::isolated(&script, "").current_dir(&dir).output().unwrap();
    let report = json(&out, "Fast DDS parameter client");
    assert_eq!(report["errors"].as_array().map(Vec::len), Some(0), "{report}");
    assert_eq!(report["unmatched_replies"], 0, "replies the client could not match to its requests: {report}");
    assert_eq!(report["first"], 0.4, "{report}");
    assert_eq!(report["set_ok"], true, "{report}");
    assert_eq!(report["after"], 0.25, "the set took effect: {report}");
    assert_eq!(report["bad_ok"], false, "{report}");
    assert!(report["bad_reason"].as_str().unwrap().contains("must be in (0, 1]"), "{report}");
    std::fs::remove_dir_all(&dir).ok();
}

/// The topic table of docs/nodes.md: (fully qualified name in the root namespace, publisher QoS,
/// subscription QoS) as its text states them.
/// The topic table's rows (docs/nodes.md): (name, publisher QoS, subscription QoS, publisher).
fn documented_topic_table() -> Vec<(String, String, String, String)> {
    let readme = std::fs::read_to_string(root().join("docs/nodes.md")).unwrap();
    readme
        .lines()
        .filter_map(|l| {
            let cells: Vec<&str> = l.trim().trim_matches('|').split('|').map(str::trim).collect();
            (l.starts_with("| `") && cells.len() == 7 && cells[1].contains("/msg/")).then(|| {
                let name = cells[0].trim_matches('`');
                (format!("/{}", name.trim_start_matches('/')), cells[2].to_string(), cells[3].to_string(), cells[4].to_string())
            })
        })
        .collect()
}

/// The flight-stack topics: published by PX4 (or the plant playing it) or only by a bridge.
fn flight_stack_topic(name: &str) -> bool {
    name.starts_with("/fmu/") || name.starts_with("/supervisor/")
}

/// QoS per topic (issue 10, item 5), endpoints announced through their node (item 4) and
/// peer part (b): a Fast DDS subscriber (the DDS under ROS 2's default RMW, types from IDL
/// derived by hand from the .msg files) decodes the arena state of a launched, recorded
/// game; what Fast DDS discovery reports of every publisher and every subscription of the
/// node set has the reliability and durability that docs/nodes.md's topic table promises
/// (sensor subscriptions best effort, `/clock` best effort, the score and the static
/// markers transient local); and every one of those endpoints (the parameter services and
/// the recorder's readers included) belongs to a node in `ros_discovery_info`, as
/// `ros2 node info` and `ros2 topic info -v` need.
#[test]
fn qos_per_topic_and_endpoints_per_node_as_fast_dds_sees_them_decoding_the_arena_state() {
    let _serial = netns::serial();
    netns::require_unshare();
    netns::require_nodes();
    let peer = netns::fastdds_peer();
    let dir = cache("fastdds-observe");
    let script = format!(
        "rm -rf f.ready g.ready bags\n{peer} observe 150 f.ready > peer.json &\nfor i in $(seq 300); do [ -f f.ready ] && break; sleep 0.1; done\n{shepherd} launch {cfg} --json --bag-dir bags > launch.json 2> launch.txt &\nL=$!\n{late}\nwait $L; s=$?\nwait\ncat peer.json; exit $s",
        shepherd = netns::bin("shepherd"),
        cfg = root().join("launch_configs/sim.yaml").display(),
        late = late_observer(&peer),
    );
    let out = netns::isolated(&script, "").current_dir(&dir).env("SHEPHERD_CACHE_DIR", &dir).output().unwrap();
    let report = json(&out, "Fast DDS observer");
    let graph = graph_report(&dir);
    assert_eq!(report["errors"].as_array().map(Vec::len), Some(0), "{}", report["errors"]);
    // The game ends at 600 s or once every robot is out (the plant's score, read by the
    // launcher: another node than the estimator); at 50 Hz from t = 0 that is
    // end / 0.02 + 1 states. The writer keeps the last 10 (the table's depth), so a reader
    // whose acknowledgements lag further on a loaded 2-core machine (the recorder and the
    // whole node set beside it) loses the oldest: about 1 % in the test suite; nearly all
    // arrive, in order, up to the game's last one. A step the lockstep plant re-sends (an
    // input it waited for was late) publishes that state again: the peer counts each game
    // time once.
    let launch: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("launch.json")).unwrap()).unwrap();
    let end = launch["sim_time_s"].as_f64().unwrap();
    assert!(end > 60.0 && end <= 600.0 + 1e-9, "game end {end} s: {launch}");
    let sent = (end / 0.02).round() as u64 + 1;
    let states = report["arena_states"].as_u64().unwrap();
    assert!(states * 100 >= sent * 95 && states <= sent, "{states} of {sent} arena states decoded (and {} a lockstep re-send repeated; first stamp {}, largest gap {} s after {} s)", report["repeated_states"], report["first_stamp"], report["max_gap"], report["max_gap_at"]);
    assert_eq!(report["max_robots"], 10);
    assert!((report["last_stamp"].as_f64().unwrap() - end).abs() < 1e-6, "last state at {} s, game over at {end} s", report["last_stamp"]);
    assert_eq!(report["frame_ids"], serde_json::json!(["map"]));
    // The two observers' own endpoints are not the node set's.
    let observers = [graph["self"].as_str().unwrap(), report["self"].as_str().unwrap()];
    let all_endpoints = graph["endpoints"].as_array().unwrap();
    let endpoints: Vec<serde_json::Value> = all_endpoints.iter().filter(|e| !observers.iter().any(|me| e["guid"].as_str().unwrap().starts_with(me))).cloned().collect();
    let owner = owners(&graph);
    // The direct plant's game: the flight-stack topics have their own test below.
    let table: Vec<_> = documented_topic_table().into_iter().filter(|t| !flight_stack_topic(&t.0)).collect();
    assert!(table.len() >= 11, "docs/nodes.md topic table: {table:?}");
    let words = |e: &serde_json::Value| format!("{}, {},", if e["reliable"] == true { "reliable" } else { "best effort" }, if e["transient_local"] == true { "transient local" } else { "volatile" });
    for (name, pub_qos, sub_qos, _) in &table {
        let dds = format!("rt{name}");
        let of = |kind: &str| endpoints.iter().filter(|e| e["kind"] == kind && e["topic"] == dds.as_str()).collect::<Vec<_>>();
        let (writers, readers) = (of("writer"), of("reader"));
        assert!(!writers.is_empty(), "{name}: no publisher discovered");
        for w in writers {
            assert!(pub_qos.starts_with(&words(w)), "{name}: a publisher offers {}; the table says {pub_qos}", words(w));
        }
        // The recorder subscribes as each publisher offers (as rosbag2 does), not as the table says.
        for r in readers.iter().filter(|r| owner.get(r["guid"].as_str().unwrap()).map(String::as_str) != Some("/bag_recorder")) {
            assert!(sub_qos.starts_with(&words(r)), "{name}: a subscription requests {}; the table says {sub_qos}", words(r));
        }
        // Markers and TF are for viewers and tf2 listeners, none of which runs here.
        if !name.contains("markers") && !name.starts_with("/tf") {
            assert!(!readers.is_empty(), "{name}: no subscription discovered");
        }
    }
    // Every endpoint of the graph (but the observers' own) is some node's.
    let orphans: Vec<String> = endpoints
        .iter()
        .filter(|e| !owner.contains_key(e["guid"].as_str().unwrap()))
        .map(|e| format!("{} {}", e["kind"], e["topic"]))
        .collect();
    assert!(orphans.is_empty(), "endpoints no node announces: {orphans:?}");
    let of_node = |topic: &str| endpoints.iter().filter(|e| e["topic"] == topic).map(|e| owner.get(e["guid"].as_str().unwrap()).cloned().unwrap_or_default()).collect::<Vec<_>>();
    assert_eq!(of_node("rq/arena_estimator/get_parametersRequest"), ["/arena_estimator"]);
    assert_eq!(of_node("rr/decider/set_parametersReply"), ["/decider"]);
    assert!(of_node("rt/arena/state").contains(&"/bag_recorder".to_string()), "the recorder's reader of /arena/state: {:?}", of_node("rt/arena/state"));
    std::fs::remove_dir_all(&dir).ok();
}

/// QoS of the flight-stack topics (issue 11): Fast DDS discovery of a free-running game
/// through `sim_px4.yaml` (free-running: in lockstep the plant reads `/fmu/in` reliably, so as
/// not to lose a step) sees PX4's side publish `/fmu/out/*` best effort + transient local and
/// `px4_bridge` read it best effort; the bridge's `/fmu/in/*` writers reliable (which a
/// best-effort PX4 reader matches) and the PX4 side's readers best effort;
/// `/supervisor/status` latched; every endpoint announced by its node.
#[test]
fn flight_stack_topics_have_the_qos_of_the_table_as_fast_dds_sees_them() {
    let _serial = netns::serial();
    netns::require_unshare();
    netns::require_nodes();
    let peer = netns::fastdds_peer();
    let dir = cache("fastdds-px4");
    let script = format!(
        "rm -rf g.ready\n{shepherd} launch {cfg} --arg lockstep:=false --arg real_time_factor:=4 --set arena.duration=40 --quiet-nodes --no-record > launch.txt 2>&1 &\nL=$!\n{late}\nwait $L; s=$?\nwait\nexit $s",
        shepherd = netns::bin("shepherd"),
        cfg = root().join("launch_configs/sim_px4.yaml").display(),
        late = late_observer(&peer),
    );
    let out = netns::isolated(&script, "").current_dir(&dir).env("SHEPHERD_CACHE_DIR", &dir).output().unwrap();
    assert!(out.status.success(), "launch failed: {}", String::from_utf8_lossy(&out.stderr));
    let report = graph_report(&dir);
    assert_eq!(report["errors"].as_array().map(Vec::len), Some(0), "{}", report["errors"]);
    let endpoints = report["endpoints"].as_array().unwrap();
    let owner = owners(&report);
    let words = |e: &serde_json::Value| format!("{}, {},", if e["reliable"] == true { "reliable" } else { "best effort" }, if e["transient_local"] == true { "transient local" } else { "volatile" });
    // PX4 1.16's names only, as sim_px4.yaml emulates: a row whose publisher names PX4
    // releases without 1.16 is another release's (the unversioned vehicle_status is 1.15's;
    // vehicle_status_v4, battery_status_v1 and vehicle_command_ack_v1 are 1.17's or 1.18's).
    let other_release = |publisher: &str| publisher.starts_with("PX4 1.") && !publisher.contains("1.16");
    let table: Vec<_> = documented_topic_table().into_iter().filter(|t| flight_stack_topic(&t.0) && !other_release(&t.3)).collect();
    assert!(table.iter().all(|t| t.0 != "/fmu/out/vehicle_status" && t.0 != "/fmu/out/vehicle_status_v4"), "{table:?}");
    assert!(table.len() >= 7, "docs/nodes.md flight-stack rows: {table:?}");
    for (name, pub_qos, sub_qos, _) in &table {
        let dds = format!("rt{name}");
        let of = |kind: &str| endpoints.iter().filter(|e| e["kind"] == kind && e["topic"] == dds.as_str()).collect::<Vec<_>>();
        let (writers, readers) = (of("writer"), of("reader"));
        assert!(!writers.is_empty(), "{name}: no publisher discovered");
        assert!(!readers.is_empty() || name.starts_with("/supervisor/"), "{name}: no subscription discovered");
        for e in writers.iter().chain(&readers) {
            let want = if e["kind"] == "writer" { pub_qos } else { sub_qos };
            assert!(want.starts_with(&words(e)), "{name}: a {} has {}; the table says {want}", e["kind"], words(e));
            assert!(owner.contains_key(e["guid"].as_str().unwrap()), "{name}: a {} no node announces", e["kind"]);
        }
    }
    let px4 = of_topic_owners(endpoints, &owner, "rt/fmu/in/trajectory_setpoint");
    assert!(px4.contains(&"/px4_bridge".to_string()) && px4.contains(&"/sim_plant".to_string()), "{px4:?}");
    // Every /tf_static writer, the bridge's too, is latched as tf2's StaticBroadcasterQoS
    // (reliable, transient local): a tf2 listener that joins later still gets map -> odom and
    // map -> the stack's local NED frame, each sent once.
    let statics: Vec<_> = endpoints.iter().filter(|e| e["kind"] == "writer" && e["topic"] == "rt/tf_static").collect();
    let static_owners = of_topic_owners(&statics.iter().map(|e| (*e).clone()).collect::<Vec<_>>(), &owner, "rt/tf_static");
    assert!(static_owners.contains(&"/px4_bridge".to_string()) && static_owners.contains(&"/arena_estimator".to_string()), "{static_owners:?}");
    for w in &statics {
        assert!(w["reliable"] == true && w["transient_local"] == true, "a /tf_static writer of {:?} is {}", owner.get(w["guid"].as_str().unwrap()), words(w));
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// A 90 s game through `config` as its launch file defaults (lockstep), its launch log and
/// (with `observe`) a late Fast DDS observer's graph report.
/// `boot_s`: when the emulated autopilot booted before the game (None: drawn from the seed).
fn lockstep_bridge_game(config: &str, name: &str, observe: bool, boot_s: Option<f64>) -> (serde_json::Value, String, Option<serde_json::Value>) {
    let peer = netns::fastdds_peer();
    let dir = cache(name);
    let mut plant = String::new();
    if let Some(b) = boot_s {
        let params = if config.contains("px4") { "px4.yaml" } else { "mavlink.yaml" };
        let text = std::fs::read_to_string(root().join("launch_configs/params").join(params)).unwrap();
        let block = "\nsim_plant:\n  ros__parameters:\n";
        assert!(text.contains(block), "{params} has the plant's block");
        let text = text.replace("$(dirname)", &root().join("launch_configs/params").display().to_string()).replacen(block, &format!("{block}    autopilot_boot_s: {b:?}\n"), 1);
        std::fs::write(dir.join("plant.yaml"), text).unwrap();
        plant = format!("--arg plant_params:={}", dir.join("plant.yaml").display());
    }
    let script = format!(
        "rm -rf g.ready\n{shepherd} launch {cfg} --arg seed:=4 {plant} --set arena.duration=90 --json --no-record --timeout 300 > launch.json 2> launch.log &\nL=$!\n{late}\nwait $L; s=$?\nwait\nexit $s",
        shepherd = netns::bin("shepherd"),
        cfg = root().join("launch_configs").join(config).display(),
        late = if observe { late_observer(&peer) } else { String::new() },
    );
    let out = netns::isolated(&script, "").current_dir(&dir).env("SHEPHERD_CACHE_DIR", &dir).output().unwrap();
    let log = std::fs::read_to_string(dir.join("launch.log")).unwrap_or_default();
    assert!(out.status.success(), "{config}: launch failed: {}\n{log}", String::from_utf8_lossy(&out.stderr));
    let launched: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("launch.json")).unwrap()).unwrap_or_else(|e| panic!("{config}: no launch report ({e})\n{log}"));
    let graph = observe.then(|| graph_report(&dir));
    std::fs::remove_dir_all(&dir).ok();
    (launched, log, graph)
}

/// Issue 23 item 0: both flight-stack launch files default to lockstep, and lockstep's
/// contract is that a seed plays one game: through each bridge (and the plant's emulated
/// autopilot on the other side of its wire) two launches of the same seed end bit for bit
/// alike (free-running, they would not), the drone having flown the game, with no node
/// warning (a supervisor failsafe, a refused command, bad input). The second launch's
/// autopilot booted at the game's start, the first's 5 to 65 s before it (drawn from the
/// seed): the bridges map its clock exactly (issue 18, item 2: MAVLink TIMESYNC; PX4's
/// UXRCE_DDS_SYNCT), so its boot time changes nothing. The MAVLink graph's
/// `/tf_static` writers, the bridge's too, are latched (reliable, transient local: tf2's
/// StaticBroadcasterQoS), as a late Fast DDS observer sees them.
#[test]
fn both_bridges_in_lockstep_play_a_seed_the_same_game_twice() {
    let _serial = netns::serial();
    netns::require_unshare();
    netns::require_nodes();
    for (config, bridge) in [("sim_px4.yaml", "px4_bridge"), ("sim_mavlink.yaml", "mavlink_bridge")] {
        let (a, log, graph) = lockstep_bridge_game(config, &format!("lockstep-{bridge}-a"), bridge == "mavlink_bridge", None);
        let (b, _, _) = lockstep_bridge_game(config, &format!("lockstep-{bridge}-b"), false, Some(0.0));
        assert!(!log.contains("[WARN]") && !log.contains("[ERROR]"), "{config}: the nodes warned:\n{log}");
        assert_eq!(a["finished"], true, "{a}");
        assert!(a["driven_distance_m"].as_f64().unwrap() > 10.0, "{config}: the drone hardly flew: {a}");
        assert_eq!(a["failed_nodes"].as_array().unwrap().len(), 0, "{a}");
        assert_eq!(a["herded"], b["herded"], "{config}: herded");
        assert_eq!(a["driven_distance_m"].as_f64().unwrap().to_bits(), b["driven_distance_m"].as_f64().unwrap().to_bits(), "{config}: d_sum bit for bit");
        assert_eq!(bits(&a["final_robots"]), bits(&b["final_robots"]), "{config}: final robot states bit for bit");
        if let Some(report) = graph {
            let endpoints = report["endpoints"].as_array().unwrap();
            let owner = owners(&report);
            let statics: Vec<_> = endpoints.iter().filter(|e| e["kind"] == "writer" && e["topic"] == "rt/tf_static").cloned().collect();
            let static_owners = of_topic_owners(&statics, &owner, "rt/tf_static");
            assert!(static_owners.contains(&"/mavlink_bridge".to_string()) && static_owners.contains(&"/arena_estimator".to_string()), "{static_owners:?}");
            for w in &statics {
                assert!(w["reliable"] == true && w["transient_local"] == true, "a /tf_static writer of {:?} is not latched: {w}", owner.get(w["guid"].as_str().unwrap()));
            }
        }
    }
}

/// Issue 19: the quadrotor flies the game through each bridge too (the emulated PX4 and
/// ArduPilot fly it through the plant's vehicle model; through PX4 with the MPPI cruise),
/// with no node warning. Without
/// `--json` the nodes' output is on the launcher's stderr, the plant's first line naming its
/// vehicle model, and the score in the launcher's closing lines.
#[test]
fn the_quadrotor_flies_a_game_through_each_bridge() {
    let _serial = netns::serial();
    netns::require_unshare();
    netns::require_nodes();
    // Through PX4 with the MPPI cruise as well.
    for (config, cruise) in [("sim_px4.yaml", "mppi"), ("sim_mavlink.yaml", "field")] {
        let dir = cache(&format!("quadrotor-{config}"));
        let script = format!(
            "exec {} launch {} --arg seed:=4 --arg vehicle_model:=quadrotor --arg cruise:={cruise} --set arena.duration=90 --no-record --timeout 300",
            netns::bin("shepherd"),
            root().join("launch_configs").join(config).display()
        );
        let out = netns::isolated(&script, "").env("SHEPHERD_CACHE_DIR", &dir).output().unwrap();
        let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
        assert!(out.status.success(), "{config}: the launch failed:\n{text}");
        assert!(text.contains("lockstep, quadrotor vehicle"), "{config}: the plant was not given the quadrotor:\n{text}");
        assert!(text.contains(if cruise == "mppi" { "cruise: path-integral (MPPI)" } else { "cruise: velocity field" }), "{config}: the planner was not given the {cruise} cruise:\n{text}");
        assert!(!text.contains("[WARN]") && !text.contains("[ERROR]"), "{config}: the nodes warned:\n{text}");
        let d_sum: f64 = text
            .lines()
            .find_map(|l| l.strip_prefix("game over: herded ").and_then(|r| r.split("d_sum ").nth(1)).and_then(|r| r.split_whitespace().next()).and_then(|x| x.parse().ok()))
            .unwrap_or_else(|| panic!("{config}: no closing score:\n{text}"));
        assert!(d_sum > 10.0, "{config}: the quadrotor hardly flew (d_sum {d_sum} m):\n{text}");
        std::fs::remove_dir_all(&dir).ok();
    }
}

/// Shell lines that start a second Fast DDS observer once the launched nodes are up (a
/// tool run beside a running node set, as `ros2 node info` is), writing `graph.json` when
/// the estimator has left. Discovery is read from it, not from an observer that was there
/// before the nodes: RustDDS pushes the endpoint announcements (SEDP) a participant made at
/// start-up to every reader it has just matched, and a Fast DDS participant still taking in
/// several new participants at once drops those of a participant it has not yet taken in
/// (it keeps them as received and so never takes their repair), so an observer that sees a
/// node set start may never learn of a node's first endpoints (seen in 1 run in 3 of the
/// flight-stack game: docs/dds-discovery.md). A late joiner gets them from each writer's
/// history on request.
fn late_observer(peer: &str) -> String {
    format!("sleep 3\n{peer} observe 150 g.ready graph > graph.json")
}

/// The late observer's report.
fn graph_report(dir: &std::path::Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("graph.json")).unwrap_or_default();
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("the late Fast DDS observer wrote no report ({e}): {text}"))
}

/// Who owns each endpoint GUID, by the `ros_discovery_info` an observer took in.
fn owners(report: &serde_json::Value) -> std::collections::BTreeMap<String, String> {
    let mut owner = std::collections::BTreeMap::new();
    for (fq, n) in report["nodes"].as_object().unwrap() {
        for g in n["readers"].as_array().unwrap().iter().chain(n["writers"].as_array().unwrap()) {
            owner.insert(g.as_str().unwrap().to_string(), fq.clone());
        }
    }
    owner
}

fn of_topic_owners(endpoints: &[serde_json::Value], owner: &std::collections::BTreeMap<String, String>, topic: &str) -> Vec<String> {
    endpoints.iter().filter(|e| e["topic"] == topic).map(|e| owner.get(e["guid"].as_str().unwrap()).cloned().unwrap_or_default()).collect()
}

/// `/clock` best effort (issue 10, item 2) and peer part (c): a Fast DDS publisher sends
/// `/clock` as `ros2 bag play --clock` does (best effort, keep last 1) from t = 1000 s; a
/// node with `use_sim_time` (the recorder, whose log times are its clock, as `ros2 bag
/// record --use-sim-time`) follows it. A reliable `/clock` subscription never matches such
/// a publisher, and the log times would stay at 0.
#[test]
fn a_node_with_use_sim_time_follows_a_best_effort_clock_from_fast_dds() {
    let _serial = netns::serial();
    netns::require_unshare();
    netns::require_nodes();
    let peer = netns::fastdds_peer();
    let dir = cache("fastdds-clock");
    let _ = std::fs::remove_dir_all(dir.join("bag"));
    let read = "import json, glob\nfrom mcap.reader import make_reader\nf = open(glob.glob('bag/*.mcap')[0], 'rb')\nprint(json.dumps([m.log_time for _, ch, m in make_reader(f).iter_messages() if ch.topic == '/clock']))";
    let script = format!(
        "{rec} --ros-args -p use_sim_time:=true -p output:=bag -p 'topics:=[/clock]' 2> rec.log &\n{peer} clock 1000 3 50 > peer.json; s=$?\nsleep 0.5; kill -INT $!; wait\n[ $s = 0 ] || {{ cat peer.json; exit $s; }}\n{py} -c \"{read}\"",
        rec = netns::bin("bag_recorder"),
        py = netns::python(),
    );
    let out = netns::isolated(&script, "").current_dir(&dir).output().unwrap();
    let log_times: Vec<u64> = serde_json::from_value(json(&out, "clock publisher and recorder")).unwrap();
    assert!(log_times.len() >= 100, "{} /clock samples recorded of 150 sent", log_times.len());
    let on_sim_time = log_times.iter().filter(|&&t| (1_000_000_000_000..1_004_000_000_000).contains(&t)).count();
    assert!(on_sim_time as f64 >= 0.95 * log_times.len() as f64, "only {on_sim_time} of {} log times on the published clock (1000..1004 s): first {:?}", log_times.len(), &log_times[..5]);
    assert!(*log_times.last().unwrap() >= 1_002_000_000_000, "the clock did not advance: last log time {}", log_times.last().unwrap());
    std::fs::remove_dir_all(&dir).ok();
}

/// `shepherd param` (ros2-client's client) in the Fast DDS request mapping.
#[test]
fn shepherd_param_gets_and_sets_in_the_fast_dds_mapping() {
    let _serial = netns::serial();
    netns::require_unshare();
    netns::require_nodes();
    let dir = cache("params-fastdds");
    let s = netns::bin("shepherd");
    let script = format!(
        "{est} --ros-args -p lockstep:=false 2> est.log &\n\
         echo GET1 $({s} param get /arena_estimator estimator.heading_gain --mapping fastdds)\n\
         {s} param set /arena_estimator estimator.heading_gain 0.25 --mapping fastdds\n\
         echo GET2 $({s} param get /arena_estimator estimator.heading_gain --mapping fastdds)\n\
         {s} param set /arena_estimator estimator.heading_gain 7 --mapping fastdds 2>&1 || echo BAD $?\n\
         kill -INT $!; wait",
        est = netns::bin("arena_estimator")
    );
    let out = netns::isolated(&script, "").current_dir(&dir).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(text.contains("GET1 0.4"), "{text}");
    assert!(text.contains("GET2 0.25"), "{text}");
    assert!(text.contains("must be in (0, 1]") && text.contains("BAD 1"), "{text}");
    std::fs::remove_dir_all(&dir).ok();
}

/// In lockstep a sample lost at start (here: the decider starts 4 s after the others, so
/// the first arena states reach nobody) must not stall the game: the plant re-sends the step
/// it waits on, and each node answers a re-sent step with its output again. The game then
/// plays out exactly as in process. It is given 10 minutes: the game usually takes 30 s, but
/// some runs of this node set step 5 to 10 times slower from the start (seen on an idle
/// machine and in CI; the cause is not known), and a stall would change the result anyway
/// (the plant holds the last setpoint after `setpoint_timeout_s`).
#[test]
fn a_node_that_starts_late_joins_the_lockstep_game_and_the_result_is_unchanged() {
    let _serial = netns::serial();
    netns::require_unshare();
    netns::require_nodes();
    let cache = cache("late");
    let sim = std::process::Command::new(env!("CARGO_BIN_EXE_shepherd")).args(["sim", "--preset", "paper", "--policy", "rollout", "--seed", "5", "--json"]).env("SHEPHERD_CACHE_DIR", &cache).output().unwrap();
    let sim = json(&sim, "shepherd sim");
    let cfg = root().join("launch_configs/sim.yaml");
    let file = shepherd::launch::LaunchPlan::load(&cfg, &[("seed".into(), "5".into())]).unwrap();
    let mut script = String::new();
    for (k, v) in &file.env {
        script.push_str(&format!("export {k}='{v}'\n"));
    }
    for n in &file.nodes {
        if n.exec == "decider" {
            continue;
        }
        let args: Vec<String> = n.ros_args.iter().map(|a| format!("'{a}'")).collect();
        script.push_str(&format!("{} {} > {}.txt 2>&1 &\n", netns::bin(&n.exec), args.join(" "), cache.join(&n.exec).display()));
    }
    let dec = file.nodes.iter().find(|n| n.exec == "decider").unwrap();
    // Started by hand, the decider is given its predictor file as `shepherd launch` would:
    // the one `shepherd sim` fitted into the cache above.
    let predictor = std::fs::read_dir(&cache).unwrap().filter_map(|e| e.ok()).map(|e| e.path()).find(|p| p.file_name().unwrap().to_string_lossy().starts_with("delay-")).expect("shepherd sim cached its predictor");
    let mut args: Vec<String> = dec.ros_args.iter().map(|a| format!("'{a}'")).collect();
    args.extend(["-p".into(), format!("'delay_file:={}'", predictor.display())]);
    let plant_log = cache.join("sim_plant.txt");
    script.push_str(&format!(
        "sleep 4\n{} {} > /dev/null 2>&1 &\nfor i in $(seq 6000); do grep -q 'game over' {p} && break; sleep 0.1; done\ncat {p}",
        netns::bin("decider"),
        args.join(" "),
        p = plant_log.display()
    ));
    let out = netns::isolated(&script, "").current_dir(root()).env("SHEPHERD_CACHE_DIR", &cache).output().unwrap();
    let log = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(out.status.success(), "{log}\n{}", String::from_utf8_lossy(&out.stderr));
    let over = log.lines().find(|l| l.contains("game over")).unwrap_or_else(|| panic!("the game did not finish:\n{log}"));
    let field = |name: &str| over.split(&format!("{name}: ")).nth(1).and_then(|r| r.split([',', ' ', '}']).next()).unwrap_or_else(|| panic!("no {name} in {over}")).to_string();
    let e = &sim["episodes"][0];
    assert_eq!(field("herded").parse::<u64>().unwrap(), e["herded"].as_u64().unwrap(), "{over}");
    assert_eq!(field("driven_distance").parse::<f64>().unwrap().to_bits(), e["driven_distance_m"].as_f64().unwrap().to_bits(), "{over}");
    std::fs::remove_dir_all(&cache).ok();
}

/// The decider loads its policy's asset file and never makes one: started without it (or
/// with one that cannot be used), it exits 1 with an error that says how to make one.
#[test]
fn a_decider_without_its_asset_file_says_how_to_make_one() {
    let _serial = netns::serial();
    netns::require_unshare();
    netns::require_nodes();
    let dir = cache("assets");
    let other = dir.join("iarc-delay.json");
    let fit = std::process::Command::new(env!("CARGO_BIN_EXE_shepherd")).args(["delay", "fit", "--preset", "iarc", "--flights", "20", "--out", other.to_str().unwrap()]).output().unwrap();
    assert!(fit.status.success(), "{}", String::from_utf8_lossy(&fit.stderr));
    let cases: [(&[&str], &[&str]); 4] = [
        (&["-p", "policy:=rollout"], &["policy 'rollout' needs an action-delay predictor", "-p delay_file:=FILE", "shepherd delay fit --preset paper"]),
        (&["-p", "policy:=paper-lut"], &["policy 'paper-lut' needs a reward lookup table", "-p lut_file:=FILE", "shepherd lut build --preset paper --samples 1200"]),
        (&["-p", "policy:=rollout", "-p", "delay_file:=/nonexistent/delay.json"], &["cannot read predictor file /nonexistent/delay.json"]),
        (&["-p", "policy:=rollout", "-p", &format!("delay_file:={}", other.display())], &["was fitted for the 'iarc' rules", "shepherd delay fit --preset paper"]),
    ];
    for (args, needles) in cases {
        let script = format!("exec {} --ros-args {}", netns::bin("decider"), args.join(" "));
        let out = netns::isolated(&script, "").env("SHEPHERD_CACHE_DIR", &dir).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr).to_string();
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        for n in needles {
            assert!(err.contains(n), "{args:?}: the error does not say '{n}': {err}");
        }
    }
    assert!(std::fs::read_dir(&dir).unwrap().all(|e| !e.unwrap().file_name().to_string_lossy().starts_with("delay-paper")), "the decider fitted a predictor itself");
    std::fs::remove_dir_all(&dir).ok();
}

/// A cache with the default predictor fitted, shared by the launcher tests.
fn launcher_cache() -> &'static PathBuf {
    static CACHE: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    CACHE.get_or_init(|| {
        let d = cache("launcher");
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_shepherd")).args(["sim", "--policy", "rollout", "--json"]).env("SHEPHERD_CACHE_DIR", &d).output().unwrap();
        json(&o, "shepherd sim (fitting the predictor)");
        d
    })
}

/// Shell: how many node processes run in this (PID) namespace, by name and state (not the
/// `exe` link, which reads as gone while a process is still exiting: the count then fell
/// to 0 and rose again), a zombie counting as gone.
const COUNT_NODES: &str = "nodes() { for p in /proc/[0-9]*/status; do awk '/^Name:/{n=$2} /^State:/{s=$2} END{if (s != \"Z\") print n}' $p; done 2>/dev/null | grep -c -E '^(sim_plant|sim_sensor|arena_estimator|decider|trajectory_plan|bag_recorder)$'; }";

/// Starts the real-time node set (with `launch_args` after the file), waits for its five
/// nodes, then runs `then` (with the launcher's pid in $L); prints NODES_BEFORE, then what
/// `then` prints.
fn with_running_launch(launch_args: &str, then: &str) -> String {
    netns::require_unshare();
    netns::require_nodes();
    let script = format!(
        "{COUNT_NODES}\n{sh} launch {cfg} {launch_args} --no-record > launch.txt 2>&1 &\nL=$!\nfor i in $(seq 300); do [ \"$(nodes)\" -ge 5 ] && break; sleep 0.1; done\necho NODES_BEFORE $(nodes)\n{then}",
        sh = netns::bin("shepherd"),
        cfg = root().join("launch_configs/sim_realtime.yaml").display()
    );
    let dir = cache("launcher-run");
    let out = netns::isolated(&script, "").current_dir(&dir).env("SHEPHERD_CACHE_DIR", launcher_cache()).output().unwrap();
    let text = format!("{}\n{}\n{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr), std::fs::read_to_string(dir.join("launch.txt")).unwrap_or_default());
    std::fs::remove_dir_all(&dir).ok();
    text
}

fn number_after(text: &str, key: &str) -> i64 {
    text.lines().find_map(|l| l.strip_prefix(key)).and_then(|v| v.trim().parse().ok()).unwrap_or_else(|| panic!("no {key} in:\n{text}"))
}

/// Killed outright (SIGKILL: no chance to stop them), the launcher still takes its nodes
/// with it.
#[test]
fn the_nodes_die_with_a_killed_launcher() {
    let _serial = netns::serial();
    let text = with_running_launch("", "kill -KILL $L\nfor i in $(seq 50); do [ \"$(nodes)\" = 0 ] && break; sleep 0.1; done\necho NODES_AFTER $(nodes)");
    assert_eq!(number_after(&text, "NODES_BEFORE"), 5, "{text}");
    assert_eq!(number_after(&text, "NODES_AFTER"), 0, "nodes outlived their launcher:\n{text}");
}

/// Ctrl-C (SIGINT) and SIGTERM stop every node cleanly; the launcher exits 130.
#[test]
fn ctrl_c_and_sigterm_stop_every_node_and_exit_130() {
    let _serial = netns::serial();
    for sig in ["INT", "TERM"] {
        let text = with_running_launch("", &format!("sleep 1\nkill -{sig} $L\nrc=0; wait $L || rc=$?\necho LAUNCH_EXIT $rc\necho NODES_AFTER $(nodes)"));
        assert_eq!(number_after(&text, "NODES_BEFORE"), 5, "{sig}: {text}");
        assert_eq!(number_after(&text, "LAUNCH_EXIT"), 130, "{sig}: {text}");
        assert_eq!(number_after(&text, "NODES_AFTER"), 0, "{sig}: {text}");
        assert!(!text.contains("was killed") && !text.contains("escalating") && !text.contains("stopped with"), "{sig}: a node did not stop on SIGINT:\n{text}");
    }
}

/// A node that dies without `on_exit: shutdown` is reported ("process has died", as launch's
/// ExecuteLocal logs it) and the others go on, as under `ros2 launch`: the free-running game
/// plays to its end, the plant's exit ends the launch, and the launcher exits 1 naming the
/// node that died. (Before launch parity, any exit ended the launch at once.)
#[test]
fn the_launcher_exits_non_zero_naming_a_node_that_died() {
    let _serial = netns::serial();
    let text = with_running_launch("--arg real_time_factor:=10 --set arena.duration=60", "for p in /proc/[0-9]*; do case $(readlink $p/exe) in */decider) kill -KILL ${p#/proc/};; esac; done\nrc=0; wait $L || rc=$?\necho LAUNCH_EXIT $rc\necho NODES_AFTER $(nodes)");
    assert_eq!(number_after(&text, "NODES_BEFORE"), 5, "{text}");
    assert!(text.contains("[decider] process has died [pid ") && text.contains("exit code -9"), "{text}");
    assert!(text.contains("decider died; the others go on"), "{text}");
    assert!(text.contains("game over"), "the game did not go on to its end without the decider:\n{text}");
    assert_eq!(number_after(&text, "LAUNCH_EXIT"), 1, "{text}");
    assert!(text.contains("node failure: decider died (signal: 9 (SIGKILL))"), "{text}");
    assert_eq!(number_after(&text, "NODES_AFTER"), 0, "{text}");
}

/// The plant is marked `on_exit: shutdown` in sim.yaml: its exit ends the launch at once,
/// mid-game too (launch's ExecuteProcess turns `on_exit: shutdown` into a Shutdown action).
#[test]
fn the_plants_exit_ends_the_launch_as_on_exit_shutdown() {
    let _serial = netns::serial();
    let text = with_running_launch("", "sleep 1\nfor p in /proc/[0-9]*; do case $(readlink $p/exe) in */sim_plant) kill -KILL ${p#/proc/};; esac; done\nrc=0; wait $L || rc=$?\necho LAUNCH_EXIT $rc\necho NODES_AFTER $(nodes)");
    assert_eq!(number_after(&text, "NODES_BEFORE"), 5, "{text}");
    assert!(text.contains("sim_plant exited and is marked on_exit: shutdown: stopping the launch"), "{text}");
    assert_eq!(number_after(&text, "LAUNCH_EXIT"), 1, "{text}");
    assert!(text.contains("sim_plant died"), "{text}");
    assert_eq!(number_after(&text, "NODES_AFTER"), 0, "the other nodes were not stopped:\n{text}");
    assert!(!text.contains("escalating"), "a node did not stop on SIGINT:\n{text}");
}

/// `ROS_DOMAIN_ID` separates graphs: a node on domain 7 answers on 7 and is not seen on 0.
#[test]
fn ros_domain_id_separates_graphs() {
    let _serial = netns::serial();
    netns::require_unshare();
    netns::require_nodes();
    let s = netns::bin("shepherd");
    let script = format!(
        "ROS_DOMAIN_ID=7 {est} --ros-args -p lockstep:=false 2> est.log &\n\
         echo SAME $(ROS_DOMAIN_ID=7 {s} param get /arena_estimator estimator.heading_gain --timeout 10 2>&1)\n\
         echo OTHER $(ROS_DOMAIN_ID=0 {s} param get /arena_estimator estimator.heading_gain --timeout 3 2>&1)",
        est = netns::bin("arena_estimator")
    );
    let dir = cache("domain");
    let out = netns::isolated(&script, "").current_dir(&dir).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(text.contains("SAME 0.4"), "{text}");
    assert!(text.contains("OTHER error: no reply from /arena_estimator/get_parameters"), "{text}");
    let bad = netns::isolated(&format!("ROS_DOMAIN_ID=500 {}", netns::bin("arena_estimator")), "").output().unwrap();
    assert_eq!(bad.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("ROS_DOMAIN_ID=500"), "{}", String::from_utf8_lossy(&bad.stderr));
    std::fs::remove_dir_all(&dir).ok();
}

/// Free-running (no lockstep), at 20x real time: the game runs to its end on its own clock,
/// the drone acts and herds, and the plant measures detection-to-setpoint latency.
#[test]
fn a_free_running_game_plays_to_the_end() {
    let _serial = netns::serial();
    netns::require_unshare();
    netns::require_nodes();
    let script = format!("exec {} launch {} --arg real_time_factor:=20 --no-record --timeout 120", netns::bin("shepherd"), root().join("launch_configs/sim_realtime.yaml").display());
    let out = netns::isolated(&script, "").env("SHEPHERD_CACHE_DIR", launcher_cache()).output().unwrap();
    let text = format!("{}\n{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{text}");
    assert!(text.contains("game over"), "{text}");
    let herded = text.lines().find_map(|l| l.split("herded ").nth(1)).and_then(|r| r.split_whitespace().next()).and_then(|n| n.parse::<u32>().ok()).unwrap_or_else(|| panic!("{text}"));
    assert!(herded >= 1, "the drone herded nothing free-running: {text}");
    assert!(text.contains("free-running at 20x") && text.contains("detection-to-setpoint latency"), "{text}");
    // The plant keeps its own clock: about 20x real time (lockstep runs at some 50x). The
    // game may end early, when every robot is herded, so the speed is what is checked.
    let speed: f64 = text.lines().filter(|l| l.contains("x real time")).find_map(|l| l.split("x real time").next().and_then(|p| p.rsplit(' ').next()).and_then(|v| v.trim_start_matches('=').parse().ok())).unwrap_or_else(|| panic!("{text}"));
    assert!(speed > 14.0 && speed < 21.0, "{speed}x real time: the plant did not keep its own clock at 20x");
}

/// The in-process game of `seed` (paper rules, rollout) as `shepherd sim --json` reports it.
fn in_process_game(seed: u64, cache: &Path) -> serde_json::Value {
    let sim = std::process::Command::new(env!("CARGO_BIN_EXE_shepherd")).args(["sim", "--preset", "paper", "--policy", "rollout", "--seed", &seed.to_string(), "--json"]).env("SHEPHERD_CACHE_DIR", cache).output().unwrap();
    json(&sim, "shepherd sim")["episodes"][0].clone()
}

/// Relative topic names (issue 10, item 6): two full node sets in one graph, pushed into
/// /uav1 and /uav2 by `launch_configs/two_vehicles.yaml` (groups, push_ros_namespace,
/// set_remap, include), each play their own game; each game's result equals the single
/// game of its seed bit for bit, so no sample crossed from one vehicle to the other.
#[test]
fn two_vehicles_in_one_graph_each_play_their_single_vehicle_game() {
    let _serial = netns::serial();
    netns::require_unshare();
    netns::require_nodes();
    let cache = cache("two-vehicles");
    let script = format!(
        "exec {} launch {} --arg seed1:=3 --arg seed2:=6 --json --no-record --timeout 400",
        netns::bin("shepherd"),
        root().join("launch_configs/two_vehicles.yaml").display()
    );
    let launched = json(&netns::isolated(&script, "").env("SHEPHERD_CACHE_DIR", &cache).output().unwrap(), "shepherd launch two_vehicles.yaml");
    assert_eq!(launched["failed_nodes"].as_array().map(Vec::len), Some(0), "{}", launched["failed_nodes"]);
    let games = launched["games"].as_array().unwrap();
    assert_eq!(games.iter().map(|g| g["namespace"].as_str().unwrap()).collect::<Vec<_>>(), ["/uav1", "/uav2"]);
    for (g, seed) in games.iter().zip([3, 6]) {
        let e = in_process_game(seed, &cache);
        assert_eq!(g["finished"], true, "{g}");
        assert_eq!(g["herded"], e["herded"], "{}: herded", g["namespace"]);
        assert_eq!(g["driven_distance_m"].as_f64().unwrap().to_bits(), e["driven_distance_m"].as_f64().unwrap().to_bits(), "{}: d_sum bit for bit", g["namespace"]);
        assert_eq!(bits(&g["final_robots"]), bits(&e["final_robots"]), "{}: final robot states bit for bit", g["namespace"]);
    }
    for n in ["uav1/sim_plant", "uav2/decider", "uav2/arena_estimator"] {
        assert!(launched["peak_rss_kib"].get(n).is_some() || n.ends_with("sim_plant"), "{n} not among the launched nodes: {}", launched["peak_rss_kib"]);
    }
    std::fs::remove_dir_all(&cache).ok();
}

/// The plant ends cleanly at game over (issue 10, item 8): free-running on its own, with
/// nothing to stop it (as under `ros2 launch`), it plays its 2 s game, announces the score
/// for `linger_s` and exits with status 0.
#[test]
fn the_plant_ends_cleanly_at_game_over_on_its_own() {
    let _serial = netns::serial();
    netns::require_unshare();
    netns::require_nodes();
    let dir = cache("plant-ends");
    let script = format!(
        "timeout 60 {} --ros-args -p lockstep:=false -p real_time_factor:=4.0 -p 'rules_set:=[arena.duration=2]' -p linger_s:=0.5 2> plant.log; s=$?\necho EXIT $s\ncat plant.log",
        netns::bin("sim_plant")
    );
    let out = netns::isolated(&script, "").current_dir(&dir).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(text.contains("EXIT 0\n"), "the plant did not exit cleanly by itself (124 = still running after 60 s):\n{text}");
    assert!(text.contains("game over at t = 2.00 s") && text.contains("exiting after 0.5 s"), "{text}");
    assert!(!text.contains("[ERROR]"), "errors on the way out:\n{text}");
    std::fs::remove_dir_all(&dir).ok();
}

/// `respawn` (issue 10, item 8): a decider declared `respawn: true` that is killed mid-game
/// is started again after its `respawn_delay`, rejoins the lockstep game, and the game
/// plays to its end; the launcher reports the respawn, not a failure.
#[test]
fn a_respawning_node_killed_mid_game_is_started_again_and_the_game_ends() {
    let _serial = netns::serial();
    netns::require_unshare();
    netns::require_nodes();
    let dir = cache("respawn");
    let sim = std::fs::read_to_string(root().join("launch_configs/sim.yaml")).unwrap();
    let params = root().join("launch_configs/params").canonicalize().unwrap();
    let text = sim.replace("$(dirname)/params", &params.display().to_string()).replace("      name: decider\n", "      name: decider\n      respawn: true\n      respawn_delay: 0.5\n");
    assert!(text.contains("respawn: true"), "sim.yaml no longer names its decider decider");
    std::fs::write(dir.join("respawn.yaml"), text).unwrap();
    let script = format!(
        "{} launch respawn.yaml --json --no-record --timeout 300 > out.json 2> err.txt &\nL=$!\nfor i in $(seq 600); do pidof decider > /dev/null && break; sleep 0.1; done\nsleep 3\nkill -9 $(pidof decider)\nwait $L; s=$?\ncat out.json; exit $s",
        netns::bin("shepherd")
    );
    let out = netns::isolated(&script, "").current_dir(&dir).env("SHEPHERD_CACHE_DIR", &dir).output().unwrap();
    let launched = json(&out, "shepherd launch with a respawning decider");
    assert_eq!(launched["finished"], true, "{launched}");
    assert_eq!(launched["failed_nodes"].as_array().map(Vec::len), Some(0), "{}", launched["failed_nodes"]);
    assert_eq!(launched["respawned"]["decider"], 1, "{}", launched["respawned"]);
    std::fs::remove_dir_all(&dir).ok();
}

/// Logging as rcutils (issue 10, item 10): the console line follows
/// `RCUTILS_CONSOLE_OUTPUT_FORMAT` (and carries a wall-clock time by default), `--log-level
/// NAME:=LEVEL` sets that logger's level, `--disable-rosout-logs` keeps a node off
/// `/rosout`, `--disable-stdout-logs` off the console, and `/rosout` records are stamped
/// with the system clock even in a node with `use_sim_time` (read by the Cyclone DDS peer).
#[test]
fn logging_follows_rcutils_format_levels_and_switches_with_wall_time_stamps() {
    let _serial = netns::serial();
    netns::require_unshare();
    netns::require_nodes();
    let dir = cache("logging");
    let plant = |name: &str, extra: &str| {
        format!("{} --ros-args -r __node:={name} -p lockstep:=false -p real_time_factor:=4.0 -p 'rules_set:=[arena.duration=2]' -p linger_s:=0.5 {extra}", netns::bin("sim_plant"))
    };
    let script = format!(
        "rm -f r.ready\n{py} {peer} rosout --seconds 12 --ready r.ready > peer.json &\nP=$!\nfor i in $(seq 300); do [ -f r.ready ] && break; sleep 0.1; done\n\
         {loud} 2> loud.log\n\
         RCUTILS_CONSOLE_OUTPUT_FORMAT='<{{severity}}|{{name}}|{{time_as_nanoseconds}}> {{message}}' {fmt} 2> fmt.log\n\
         {quiet} 2> quiet.log\n\
         {warn} 2> warn.log\n\
         {mute} 2> mute.log\n\
         wait $P\ncat peer.json",
        py = netns::python(),
        peer = peer(),
        loud = plant("loud", "-p use_sim_time:=true"),
        fmt = plant("fmt", ""),
        quiet = plant("quiet", "--disable-rosout-logs"),
        warn = plant("warn", "--log-level warn:=warn"),
        mute = plant("mute", "--disable-stdout-logs"),
    );
    let out = netns::isolated(&script, "").current_dir(&dir).output().unwrap();
    let report = json(&out, "rosout reader");
    let log = |f: &str| std::fs::read_to_string(dir.join(f)).unwrap_or_default();
    let records = &report["records"];
    // The default console line: [SEVERITY] [seconds.nanoseconds] [name]: message, wall time.
    let line = log("loud.log").lines().find(|l| l.contains("game over at")).map(String::from).unwrap_or_default();
    let stamp: f64 = line.split("] [").nth(1).and_then(|t| t.parse().ok()).unwrap_or(0.0);
    assert!(line.starts_with("[INFO] [") && line.contains("] [loud]: game over at") && stamp > 1.7e9, "default console line: {line:?}\n{}", log("loud.log"));
    assert!(line.split("] [").nth(1).is_some_and(|t| t.split_once('.').is_some_and(|(_, ns)| ns.len() == 9)), "{{time}} has nine decimals: {line}");
    // The custom format, token by token.
    let fmt = log("fmt.log");
    let custom = fmt.lines().find(|l| l.contains("game over at")).unwrap_or_default();
    let ns: i64 = custom.strip_prefix("<INFO|fmt|").and_then(|r| r.split_once('>')).and_then(|(t, _)| t.parse().ok()).unwrap_or(0);
    assert!(ns > 1_700_000_000_000_000_000, "RCUTILS_CONSOLE_OUTPUT_FORMAT not followed: {custom:?}\n{fmt}");
    // A per-logger level: the warn logger prints no info line.
    assert!(!log("warn.log").contains("[INFO]"), "--log-level warn:=warn printed info:\n{}", log("warn.log"));
    assert!(records["warn"].is_null(), "a logger at warn sent info records to /rosout: {}", records["warn"]);
    // The switches.
    assert!(log("mute.log").trim().is_empty(), "--disable-stdout-logs still printed:\n{}", log("mute.log"));
    assert!(records["mute"].as_array().is_some_and(|r| !r.is_empty()), "/rosout must still carry the console-muted node: {records}");
    assert!(records["quiet"].is_null(), "--disable-rosout-logs still published: {}", records["quiet"]);
    assert!(log("quiet.log").contains("[quiet]: game over at"), "the console still shows a rosout-muted node");
    // /rosout stamps: the system clock, also with use_sim_time (game time would be < 10 s).
    let loud = records["loud"].as_array().expect("loud's records on /rosout");
    assert!(loud.iter().all(|r| r[0].as_f64().unwrap() > 1.7e9), "use_sim_time node's /rosout stamps are not wall time: {loud:?}");
    std::fs::remove_dir_all(&dir).ok();
}

/// Two hosts joined by a link that carries no multicast: a veth pair between this test's
/// namespace (host A, 10.9.0.1, the estimator, started with `node_env`) and a second one
/// (host B, 10.9.0.2, the Cyclone DDS parameter client with multicast off and no peer list:
/// it listens on its unicast discovery port and learns only of who announces to it).
fn across_a_unicast_only_link(node_env: &str) -> std::process::Output {
    let dir = cache("static-peers");
    let uri = "<CycloneDDS><Domain Id=\"any\"><General><AllowMulticast>false</AllowMulticast><Interfaces><NetworkInterface name=\"vb\"/></Interfaces></General><Discovery><ParticipantIndex>auto</ParticipantIndex></Discovery></Domain></CycloneDDS>";
    std::fs::write(dir.join("cyclone.xml"), uri).unwrap();
    let _ = std::fs::remove_file(dir.join("go"));
    let script = format!(
        "ip link add va type veth peer name vb\n\
         unshare --net sh -c 'while [ ! -f go ]; do sleep 0.05; done; ip link set lo up; ip addr add 10.9.0.2/24 dev vb; ip link set vb multicast off up; CYCLONEDDS_URI=file://$PWD/cyclone.xml {py} {peer} params > peer.json 2> peer.err' &\n\
         B=$!\nsleep 0.3\nip link set vb netns $B\n\
         ip addr add 10.9.0.1/24 dev va\nip link set va multicast off up\n\
         {env} {est} --ros-args -p lockstep:=false 2> est.log &\n\
         touch go\ns=0; wait $B || s=$?\ncat peer.json; exit $s",
        py = netns::python(),
        peer = peer(),
        env = node_env,
        est = netns::bin("arena_estimator"),
    );
    netns::isolated(&script, "").current_dir(&dir).output().unwrap()
}

/// `ROS_STATIC_PEERS` (issue 10, item 10): with no multicast between the hosts, a node
/// given the other host in ROS_STATIC_PEERS is found by it and answers its parameter
/// calls; without it (the control) the peer never finds the node.
#[test]
fn ros_static_peers_discover_across_a_link_without_multicast() {
    let _serial = netns::serial();
    netns::require_unshare();
    netns::require_nodes();
    let with = across_a_unicast_only_link("ROS_STATIC_PEERS=10.9.0.2");
    let report = json(&with, "Cyclone peer across a unicast-only link, with ROS_STATIC_PEERS");
    assert_eq!(report["errors"].as_array().map(Vec::len), Some(0), "{report}");
    assert_eq!(report["after"], 0.55, "{report}");
    let without = across_a_unicast_only_link("");
    let text = String::from_utf8_lossy(&without.stdout);
    assert!(!without.status.success() && text.contains("never matched"), "without static peers the node was found anyway (the link is not unicast-only?):\n{text}");
}
