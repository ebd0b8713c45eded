//! Bags: a launched game is recorded over DDS, read back by independent readers, evaluated,
//! replayed offline through the cores and over DDS into fresh nodes, and survives a killed
//! recorder and a cut-off file. Every DDS participant runs in a private network namespace.

mod netns;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("shepherd-bags-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn json(out: &std::process::Output, what: &str) -> serde_json::Value {
    assert!(out.status.success(), "{what} failed ({}):\n{}\n{}", out.status, String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{what}: not JSON ({e}):\n{}", String::from_utf8_lossy(&out.stdout)))
}

/// The CLI with the recorded game's cache (never the user's own).
fn shepherd(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_shepherd")).args(args).env("SHEPHERD_CACHE_DIR", &recorded_game().2).output().unwrap()
}

fn readbag(bag: &str) -> serde_json::Value {
    json(&Command::new(netns::python()).arg(root().join("tests/interop/readbag.py")).arg(bag).output().unwrap(), "readbag.py")
}

/// One launched, recorded game (paper preset, lockstep, seed 5) shared by the tests here:
/// (the launcher's JSON summary, the bag directory, the cache of fitted predictors).
fn recorded_game() -> &'static (serde_json::Value, String, PathBuf) {
    static GAME: OnceLock<(serde_json::Value, String, PathBuf)> = OnceLock::new();
    GAME.get_or_init(|| {
        let _serial = netns::serial();
        netns::require_unshare();
        netns::require_nodes();
        let dir = scratch("game");
        let script = format!("exec {} launch {} --arg seed:=5 --json --bag-dir {} --timeout 300", netns::bin("shepherd"), root().join("launch_configs/sim.yaml").display(), dir.join("bags").display());
        let launched = json(&netns::isolated(&script, "").env("SHEPHERD_CACHE_DIR", &dir).output().unwrap(), "shepherd launch");
        let bag = launched["bag"].as_str().expect("the launcher records by default").to_string();
        (launched, bag, dir)
    })
}

#[test]
fn recorded_game_opens_in_independent_readers_and_evaluates_to_the_launched_score() {
    let (launched, bag, _) = recorded_game();
    // Heavy work (readers, replays, table builds) waits for the DDS tests beside it.
    let _serial = netns::serial();
    let report = readbag(bag);
    assert_eq!(report["errors"].as_array().unwrap().len(), 0, "{report}");
    assert!(report["messages"].as_u64().unwrap() > 100_000);
    let topics: Vec<&str> = report["topics"].as_array().unwrap().iter().map(|t| t.as_str().unwrap()).collect();
    for t in ["/clock", "/arena/detections", "/drone/odom", "/arena/state", "/decider/decision", "/planner/status", "/planner/setpoint", "/sim/ground_truth", "/sim/score", "/arena/markers", "/rosout"] {
        assert!(topics.contains(&t), "{t} was not recorded: {topics:?}");
    }
    let eval = json(&shepherd(&["eval", bag, "--json"]), "shepherd eval");
    for k in ["herded", "lost", "collisions"] {
        assert_eq!(eval[k], launched[k], "{k}");
    }
    assert_eq!(eval["driven_distance_m"].as_f64().unwrap().to_bits(), launched["driven_distance_m"].as_f64().unwrap().to_bits());
    assert_eq!(eval["final_robots"], launched["final_robots"]);
    // One herd time per herded robot, in game time, in order.
    let herds = eval["herd_times"].as_array().unwrap();
    assert_eq!(herds.len() as u64, launched["herded"].as_u64().unwrap());
    let times: Vec<f64> = herds.iter().map(|h| h[1].as_f64().unwrap()).collect();
    assert!(times.windows(2).all(|w| w[0] <= w[1]) && times.iter().all(|t| *t > 0.0 && *t <= 600.0), "{times:?}");
    // The timeline: nearly every decision with a target has an outcome (only the action in
    // flight when the game ended may have none), after the decision.
    let timeline = eval["timeline"].as_array().unwrap();
    assert!(timeline.len() > 20);
    let ended: Vec<&serde_json::Value> = timeline.iter().filter(|x| !x["outcome"].is_null()).collect();
    assert!(ended.len() + 1 >= timeline.len(), "{} of {} decisions have an outcome", ended.len(), timeline.len());
    assert!(ended.iter().all(|x| x["end_t"].as_f64().unwrap() >= x["t"].as_f64().unwrap()));
    assert!(ended.iter().any(|x| x["outcome"] == "accomplished"));
    assert!(eval["delay_error_mean_s"].as_f64().unwrap().abs() < 2.0, "{}", eval["delay_error_mean_s"]);
}

/// `shepherd delay fit --bags` (a flight stack's own timing, from its recorded games): every
/// accomplished action of the recorded game becomes a flight (its arena state is in the
/// bag, as `shepherd eval` counts them), and as the game flew the same planner and plant as
/// the in-process fit, with each action's hold for the due time taken out, the track and
/// approach times come out as that fit's (within 0.2 s). The file is a predictor the
/// decider takes.
/// Issue 20, item 2's cross-check: on the recorded detections of a camera game (iarc,
/// quadrotor, 150 s), Stone Soup's global-nearest-neighbour tracker (Hungarian assignment on
/// Mahalanobis distance, Kalman filters on a constant-velocity model, birth after three
/// detections, death by covariance or 20 frames unseen; given the game's start as ours is)
/// tracks the same robots; motmetrics scores both against ground truth. Ours is at least as
/// good on MOTA and IDF1, and motmetrics' figures for our tracks are `shepherd eval`'s own.
#[test]
fn our_tracker_scores_at_least_stone_soups_on_the_same_detections() {
    let _serial = netns::serial();
    netns::require_unshare();
    netns::require_nodes();
    let dir = scratch("camera-bag");
    let script = format!(
        "exec {} launch {} --arg seed:=4 --set arena.duration=150 --json --bag-dir {} --timeout 600",
        netns::bin("shepherd"),
        root().join("launch_configs/sim_camera.yaml").display(),
        dir.join("bags").display()
    );
    let launched = json(&netns::isolated(&script, "").env("SHEPHERD_CACHE_DIR", dir.join("cache")).output().unwrap(), "shepherd launch");
    let bag = launched["bag"].as_str().expect("the launcher records by default").to_string();
    let python = std::env::var("SHEPHERD_PYTHON").unwrap_or_else(|_| root().join(".venv/bin/python").display().to_string());
    let out = std::process::Command::new(&python).arg(root().join("tests/interop/tracker_crosscheck.py")).arg(&bag).args(["--miss-limit", "20"]).output().unwrap();
    let x = json(&out, "tracker_crosscheck.py");
    println!("{x}");
    let (ours, theirs) = (&x["ours"], &x["stonesoup"]);
    assert!(x["frames"].as_u64().unwrap() >= 700, "5 Hz for 150 s: {x}");
    let f = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap();
    assert!(f(ours, "mota") >= f(theirs, "mota"), "MOTA: ours {} < Stone Soup's {}: {x}", f(ours, "mota"), f(theirs, "mota"));
    assert!(f(ours, "idf1") >= f(theirs, "idf1"), "IDF1: ours {} < Stone Soup's {}: {x}", f(ours, "idf1"), f(theirs, "idf1"));
    assert!(f(theirs, "mota") > 0.0 && f(theirs, "idf1") > 0.05, "Stone Soup tracked nothing: a broken comparison, not a win: {x}");
    // Our own scorer (the one of every in-process game) against motmetrics on our tracks.
    // (Not `shepherd()`: that one records its own game, which waits for this test's lock.)
    let eval = json(&Command::new(env!("CARGO_BIN_EXE_shepherd")).args(["eval", &bag, "--json"]).output().unwrap(), "shepherd eval");
    let t = &eval["tracking"];
    assert_eq!(t["frames"].as_u64(), x["frames"].as_u64(), "{t}");
    assert_eq!(t["id_switches"], ours["id_switches"], "{t} vs motmetrics {ours}");
    assert_eq!(t["misses"], ours["misses"], "{t} vs motmetrics {ours}");
    assert_eq!(t["false_positives"], ours["false_positives"], "{t} vs motmetrics {ours}");
    for k in ["mota", "idf1", "position_rmse_m"] {
        assert!((f(t, k) - f(ours, k)).abs() < 1e-6, "{k}: ours {} vs motmetrics {}", f(t, k), f(ours, k));
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_delay_predictor_fitted_on_a_recorded_game_has_the_in_process_phases() {
    let (_, bag, cache) = recorded_game();
    let _serial = netns::serial();
    let eval = json(&shepherd(&["eval", bag, "--json"]), "shepherd eval");
    let accomplished = eval["timeline"].as_array().unwrap().iter().filter(|x| x["outcome"] == "accomplished").count();
    assert!(accomplished > 20, "{accomplished}");
    let inproc = std::fs::read_dir(cache).unwrap().filter_map(|e| e.ok()).map(|e| e.path()).find(|p| p.file_name().unwrap().to_string_lossy().starts_with("delay-paper-")).expect("the launch fitted its predictor into the cache");
    let out = cache.join("refit.json");
    let fit = shepherd(&["delay", "fit", "--bags", bag, "--check-bags", bag, "--against", inproc.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&fit.stdout).to_string();
    assert!(fit.status.success(), "{text}\n{}", String::from_utf8_lossy(&fit.stderr));
    assert!(text.contains(&format!("--bags: {accomplished} accomplished actions, {accomplished} flights (0 without")), "{text}");
    let read = |p: &Path| -> serde_json::Value { serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap() };
    let (refit, base) = (read(&out), read(&inproc));
    for k in ["track_s", "approach_head_s", "approach_top_s"] {
        let (a, b) = (refit["predictor"][k].as_f64().unwrap(), base["predictor"][k].as_f64().unwrap());
        assert!((a - b).abs() <= 0.2, "{k}: {a} from the bag, {b} in process\n{text}");
    }
    assert!(refit["fitted_on"].as_str().unwrap().starts_with("1 recorded games"), "{}", refit["fitted_on"]);
    let sim = shepherd(&["sim", "--delay", out.to_str().unwrap(), "--seed", "5", "--json"]);
    assert!(json(&sim, "shepherd sim --delay")["episodes"][0]["herded"].as_u64().is_some());
    // A fit under other rules than the bag's, or on a bag that is not there, is refused, naming it.
    let other = shepherd(&["delay", "fit", "--preset", "iarc", "--bags", bag, "--check-bags", bag, "--out", out.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&other.stderr).to_string();
    assert!(!other.status.success() && err.contains(bag.as_str()) && err.contains("paper") && err.contains("iarc"), "{err}");
    let missing = shepherd(&["delay", "fit", "--bags", "/nonexistent/bag", "--check-bags", bag, "--out", out.to_str().unwrap()]);
    assert!(!missing.status.success() && String::from_utf8_lossy(&missing.stderr).contains("/nonexistent/bag"), "{}", String::from_utf8_lossy(&missing.stderr));
}

/// Bags on one time base (issue 10, item 9): the launcher records a game on its own time, as
/// `ros2 bag record --use-sim-time`, so log times run from 0 to the game's end, and
/// each recorded `/clock` sample's log time is the time it carries, up to the recorder's
/// lag. `ros2 bag play --clock`, which publishes the log time and replays the recorded
/// clock too, then publishes one time, not two.
#[test]
fn a_recorded_game_has_one_time_base_log_time_is_game_time() {
    let (launched, bag, _) = recorded_game();
    let _serial = netns::serial();
    let c = rosbag::read_bag(Path::new(bag)).unwrap();
    let end = (launched["sim_time_s"].as_f64().unwrap() * 1e9) as u64;
    let first = c.messages.iter().map(|m| m.log_time).min().unwrap();
    let last = c.messages.iter().map(|m| m.log_time).max().unwrap();
    assert!(first < 1_000_000_000, "log times start at game time 0, not at the wall clock: first {first} ns");
    assert!(last.abs_diff(end) <= 1_000_000_000, "the last log time is the game's end ({end} ns): {last} ns");
    let mut lag: Vec<i64> = c
        .messages
        .iter()
        .filter(|m| m.topic == "/clock")
        .map(|m| (m.log_time as i64 - node_runtime::raw::decode_exact::<shepherd_msgs::rosgraph_msgs::msg::Clock>(&m.data[4..]).unwrap().clock.to_nanos()).abs())
        .collect();
    assert!(lag.len() > 1000, "{} /clock samples recorded", lag.len());
    lag.sort_unstable();
    let median = lag[lag.len() / 2];
    let p99 = lag[lag.len() * 99 / 100];
    // The same time base: apart by the recorder's lag behind the game (tens of ms of game
    // time at 40x on 2 cores), where a wall-clock log time would be 1.7e9 s away.
    assert!(median <= 500_000_000 && p99 <= 2_000_000_000, "recorded /clock against its log time: median {median} ns, p99 {p99} ns");
}

#[test]
fn replaying_the_bags_inputs_through_the_cores_reproduces_the_recorded_decisions() {
    let (_, bag, _) = recorded_game();
    // Heavy work (readers, replays, table builds) waits for the DDS tests beside it.
    let _serial = netns::serial();
    let out = json(&shepherd(&["eval", bag, "--reproduce", "--json"]), "shepherd eval --reproduce");
    let r = &out["reproduce"];
    assert_eq!(r["identical"], true, "{r}");
    assert!(r["recorded"].as_u64().unwrap() > 100, "{r}");
    // Another policy offline: every idle step compared, and it does choose differently.
    let out = json(&shepherd(&["eval", bag, "--policy", "paper-lut", "--json"]), "shepherd eval --policy");
    let c = &out["policy_comparison"];
    assert_eq!(c["recorded_policy"], "rollout");
    assert_eq!(c["compared"], r["recorded"], "{c}");
    assert_eq!(c["same"].as_u64().unwrap() + c["differ"].as_array().unwrap().len() as u64, c["compared"].as_u64().unwrap());
    assert!(!c["differ"].as_array().unwrap().is_empty());
}

#[test]
fn eval_plot_draws_trajectories_and_timeline() {
    let (_, bag, _) = recorded_game();
    // Heavy work (readers, replays, table builds) waits for the DDS tests beside it.
    let _serial = netns::serial();
    let dir = scratch("plot");
    let out = shepherd(&["eval", bag, "--plot", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for f in ["trajectories.png", "trajectories.svg", "timeline.png", "timeline.svg"] {
        let bytes = std::fs::read(dir.join(f)).unwrap_or_else(|_| panic!("{f} missing"));
        assert!(bytes.len() > 2000, "{f} is nearly empty");
    }
    assert_eq!(&std::fs::read(dir.join("timeline.png")).unwrap()[..4], b"\x89PNG");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_cut_off_bag_is_evaluated_as_far_as_it_reads_and_the_damage_is_named() {
    let (launched, bag, _) = recorded_game();
    let _serial = netns::serial();
    let dir = scratch("cut");
    let src = rosbag::mcap_path(Path::new(bag)).unwrap();
    let bytes = std::fs::read(&src).unwrap();
    let copy = dir.join("cut_0.mcap");
    std::fs::write(&copy, &bytes[..bytes.len() / 2]).unwrap();
    let out = shepherd(&["eval", copy.to_str().unwrap(), "--json"]);
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    let e = json(&out, "shepherd eval of a cut-off bag");
    assert!(stderr.contains(copy.to_str().unwrap()) && stderr.contains("at byte"), "the warning names the file and offset: {stderr}");
    let damage = e["damage"].as_array().unwrap();
    assert_eq!(damage.len(), 1, "{damage:?}");
    // Half the file is about half the game: an earlier score, no more than the final one.
    let t = e["sim_time_s"].as_f64().unwrap();
    assert!(t > 100.0 && t < 500.0, "{t}");
    assert!(e["herded"].as_u64().unwrap() <= launched["herded"].as_u64().unwrap());
    // play warns the same way and plays the readable part.
    let script = format!("exec {} play {} --rate 50 --wait-for-subscribers 0.2 --topics /sim/score", netns::bin("shepherd"), copy.display());
    let out = netns::isolated(&script, "").output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains(copy.to_str().unwrap()) && stderr.contains("at byte"), "{stderr}");
    let played: u64 = stderr.split("played ").nth(1).and_then(|r| r.split(' ').next()).and_then(|n| n.parse().ok()).unwrap_or_else(|| panic!("{stderr}"));
    assert!(played > 1000, "{stderr}");
    // Garbage is an error that names the file.
    let junk = dir.join("junk_0.mcap");
    std::fs::write(&junk, b"not a bag at all").unwrap();
    let out = shepherd(&["eval", junk.to_str().unwrap()]);
    assert!(!out.status.success());
    let msg = String::from_utf8_lossy(&out.stderr);
    assert!(msg.contains("junk_0.mcap") && msg.contains("not an MCAP file"), "{msg}");
    std::fs::remove_dir_all(&dir).ok();
}

/// The recorded decisions.
fn decisions(bag: &Path) -> Vec<shepherd_msgs::shepherd_msgs::msg::Decision> {
    let c = rosbag::read_bag(bag).unwrap();
    assert!(c.damage.is_empty(), "{:?}", c.damage);
    sim_harness::eval::recorded_decisions(&c)
}

#[test]
fn play_with_clock_drives_fresh_estimator_and_decider_to_the_recorded_decisions() {
    let (_, bag, cache) = recorded_game();
    let _serial = netns::serial();
    let dir = scratch("replay");
    let saved: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(Path::new(bag).join("launch.json")).unwrap()).unwrap();
    let args_of = |exec: &str| -> String {
        let n = saved["nodes"].as_array().unwrap().iter().find(|n| n["exec"] == exec).unwrap();
        n["ros_args"].as_array().unwrap().iter().map(|a| format!("'{}'", a.as_str().unwrap())).collect::<Vec<_>>().join(" ")
    };
    let out_bag = dir.join("replayed");
    // Fresh nodes with the recorded parameters (use_sim_time among them), following the
    // player's /clock; a recorder takes down what the fresh decider decides.
    let script = format!(
        "cd {bag}\n{est} {ea} -p use_sim_time:=true > {d}/est.txt 2>&1 &\nEST=$!\n{dec} {da} -p use_sim_time:=true > {d}/dec.txt 2>&1 &\nDEC=$!\n\
         {rec} --ros-args -p output:={out} -p 'topics:=[/decider/decision, /arena/state, /clock]' 2> {d}/rec.txt &\nREC=$!\n\
         for i in $(seq 600); do grep -q 'recording /decider/decision' {d}/rec.txt && break; sleep 0.1; done\n\
         {sh} play {bag} --clock --rate 20 --wait-for-subscribers 2 --topics /arena/detections /drone/odom /planner/status\n\
         sleep 2\nkill -INT $REC $EST $DEC\nwait $REC\ncat {d}/est.txt {d}/dec.txt >&2",
        bag = bag,
        d = dir.display(),
        est = netns::bin("arena_estimator"),
        ea = args_of("arena_estimator"),
        dec = netns::bin("decider"),
        da = args_of("decider"),
        rec = netns::bin("bag_recorder"),
        out = out_bag.display(),
        sh = netns::bin("shepherd"),
    );
    let out = netns::isolated(&script, "").env("SHEPHERD_CACHE_DIR", cache).output().unwrap();
    let log = format!("{}\n{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{log}");
    assert_eq!(readbag(out_bag.to_str().unwrap())["errors"], serde_json::json!([]));
    let c = rosbag::read_bag(&out_bag).unwrap();
    // The player's /clock carries the bag's time and goes forward.
    let clocks: Vec<i64> = c.messages.iter().filter(|m| m.topic == "/clock").map(|m| node_runtime::raw::decode_exact::<shepherd_msgs::rosgraph_msgs::msg::Clock>(&m.data[4..]).unwrap().clock.to_nanos()).collect();
    assert!(clocks.len() > 50 && clocks.windows(2).all(|w| w[0] <= w[1]), "{} /clock messages", clocks.len());
    // The bag is on game time, so the player's clock runs over the game, from 0 to its end.
    let end = rosbag::read_bag(Path::new(bag)).unwrap().messages.iter().map(|m| m.log_time as i64).max().unwrap();
    assert!(clocks[0] < 5_000_000_000 && (*clocks.last().unwrap() - end).abs() < 2_000_000_000, "player's clock from {} to {} ns; the game ends at {end} ns", clocks[0], clocks.last().unwrap());
    let replayed = sim_harness::eval::recorded_decisions(&c);
    let recorded = decisions(Path::new(bag));
    assert!(recorded.len() > 100);
    // Should the replay differ, say whether the fresh estimator's states reached the
    // recorder step for step (a step lost on the way, as a decider starved beyond its
    // reliable keep-last-10 reader can lose one, changes every decision after it).
    let state_stamps = |c: &rosbag::BagContents| -> Vec<i64> {
        c.messages.iter().filter(|m| m.topic == "/arena/state").map(|m| node_runtime::raw::decode_exact::<shepherd_msgs::shepherd_msgs::msg::ArenaState>(&m.data[4..]).unwrap().header.stamp.to_nanos()).collect()
    };
    for (k, (a, b)) in recorded.iter().zip(&replayed).enumerate() {
        if a != b {
            let (was, now) = (state_stamps(&rosbag::read_bag(Path::new(bag)).unwrap()), state_stamps(&c));
            let now_set: std::collections::BTreeSet<i64> = now.iter().copied().collect();
            let missing: Vec<i64> = was.iter().copied().filter(|t| !now_set.contains(t)).take(5).collect();
            panic!("decision {k} differs:\nrecorded {a:?}\nreplayed {b:?}\narena states: {} recorded, {} replayed; first missing from the replay (ns): {missing:?}\n{log}", was.len(), now.len());
        }
    }
    assert_eq!(replayed.len(), recorded.len(), "the fresh decider made {} decisions, the bag has {}:\n{log}", replayed.len(), recorded.len());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_killed_recorder_loses_at_most_its_open_chunk_and_bag_recover_restores_the_rest() {
    let (_, bag, _) = recorded_game();
    let _serial = netns::serial();
    let dir = scratch("kill");
    let out_bag = dir.join("killed");
    let chunk_kib = 64;
    // The recorder takes the whole game played at 10x, then is killed outright.
    let script = format!(
        "{rec} --ros-args -p output:={out} -p chunk_size_kib:={chunk_kib} -p 'topics:=[/drone/odom, /sim/ground_truth, /decider/decision]' 2> rec.txt &\nREC=$!\nfor i in $(seq 300); do grep -q 'recording to' rec.txt && break; sleep 0.1; done\n{sh} play {bag} --rate 10 --wait-for-subscribers 2 --topics /drone/odom /sim/ground_truth /decider/decision 2> play.txt\nsleep 2\nkill -KILL $REC\nwait $REC || true\ncat play.txt >&2",
        rec = netns::bin("bag_recorder"),
        out = out_bag.display(),
        sh = netns::bin("shepherd"),
    );
    let out = netns::isolated(&script, "").current_dir(&dir).output().unwrap();
    let log = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "{log}");
    assert!(!out_bag.join("metadata.yaml").exists(), "a killed recorder cannot have finished the bag");
    // What was published, from the original bag.
    let original = rosbag::read_bag(Path::new(bag)).unwrap();
    let sent: Vec<&rosbag::StoredMessage> = original.messages.iter().filter(|m| ["/drone/odom", "/sim/ground_truth", "/decider/decision"].contains(&m.topic.as_str())).collect();
    assert!(log.contains(&format!("played {} messages", sent.len())), "{log}");
    let r = shepherd(&["bag", "recover", out_bag.to_str().unwrap()]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let report = readbag(out_bag.to_str().unwrap());
    assert_eq!(report["errors"].as_array().unwrap().len(), 0, "the recovered bag reads cleanly: {report}");
    let got = rosbag::read_bag(&out_bag).unwrap();
    // Recovered messages are intact samples of what was sent, in order per topic, and what
    // is missing is at most one chunk's worth of bytes (plus one message that overflowed it).
    let mut missing_bytes = 0usize;
    let mut max_len = 0usize;
    for t in ["/drone/odom", "/sim/ground_truth", "/decider/decision"] {
        let s: Vec<&Vec<u8>> = sent.iter().filter(|m| m.topic == t).map(|m| &m.data).collect();
        let g: Vec<&Vec<u8>> = got.messages.iter().filter(|m| m.topic == t).map(|m| &m.data).collect();
        assert!(g.len() <= s.len());
        assert_eq!(&s[..g.len()], &g[..], "{t}: the recovered messages are the first ones sent, unchanged");
        missing_bytes += s[g.len()..].iter().map(|d| d.len()).sum::<usize>();
        max_len = max_len.max(s.iter().map(|d| d.len()).max().unwrap_or(0));
    }
    assert!(missing_bytes <= chunk_kib * 1024 + max_len, "lost {missing_bytes} bytes, more than one {chunk_kib} KiB chunk");
    std::fs::remove_dir_all(&dir).ok();
}

/// `--reproduce` fails (exit 1) when the replay decides otherwise, and says where, readably.
#[test]
fn reproduce_fails_and_shows_the_first_difference_when_the_replay_differs() {
    let (_, bag, _) = recorded_game();
    // Heavy work (readers, replays, table builds) waits for the DDS tests beside it.
    let _serial = netns::serial();
    let dir = scratch("reproduce-differs");
    let copy = dir.join("bag");
    std::fs::create_dir_all(&copy).unwrap();
    for e in std::fs::read_dir(bag).unwrap() {
        let p = e.unwrap().path();
        if p.is_file() {
            std::fs::copy(&p, copy.join(p.file_name().unwrap())).unwrap();
        } else {
            let sub = copy.join(p.file_name().unwrap());
            std::fs::create_dir_all(&sub).unwrap();
            for f in std::fs::read_dir(&p).unwrap() {
                let f = f.unwrap().path();
                std::fs::copy(&f, sub.join(f.file_name().unwrap())).unwrap();
            }
        }
    }
    // The decider's rollouts drew other random numbers in this "recording".
    let launch = copy.join("launch.json");
    let text = std::fs::read_to_string(&launch).unwrap().replace("\"seed:=5\"", "\"seed:=6\"");
    std::fs::write(&launch, text).unwrap();
    let out = shepherd(&["eval", copy.to_str().unwrap(), "--reproduce"]);
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(text.contains("reproduce: decision") && text.contains("differs") && text.contains("recorded at ") && text.contains("replayed at "), "{text}");
    assert!(String::from_utf8_lossy(&out.stderr).contains("does not make the recorded decisions"));
    std::fs::remove_dir_all(&dir).ok();
}

/// `bag info` lists every topic with its type and count, the span and whether it is complete.
#[test]
fn bag_info_lists_topics_counts_and_completeness() {
    let (_, bag, _) = recorded_game();
    // Heavy work (readers, replays, table builds) waits for the DDS tests beside it.
    let _serial = netns::serial();
    let out = shepherd(&["bag", "info", bag]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    let c = rosbag::read_bag(Path::new(bag)).unwrap();
    assert!(text.contains("complete: true"), "{text}");
    assert!(text.contains(&format!("messages: {}", c.messages.len())), "{text}");
    for t in &c.topics {
        let n = c.messages.iter().filter(|m| m.topic == t.name).count();
        assert!(text.contains(&format!("  {} | {} | {n} msgs", t.name, t.type_name)), "{}: {text}", t.name);
    }
}

/// `play --loop` plays the chosen span again and again until stopped.
#[test]
fn play_loop_plays_the_span_again() {
    let (_, bag, _) = recorded_game();
    let _serial = netns::serial();
    let c = rosbag::read_bag(Path::new(bag)).unwrap();
    let first = c.messages.iter().map(|m| m.log_time).min().unwrap();
    let first_score = c.messages.iter().filter(|m| m.topic == "/sim/score").map(|m| m.log_time).min().unwrap();
    // The span starts a whole millisecond after the first score (play takes an offset in
    // seconds) and lasts 0.5 s.
    let offset_ms = (first_score - first) / 1_000_000 + 1;
    let from = first + offset_ms * 1_000_000;
    let one_pass = c.messages.iter().filter(|m| m.topic == "/sim/score" && m.log_time >= from && m.log_time <= from + 500_000_000).count();
    assert!(one_pass > 0);
    let script = format!("{} play {bag} --topics /sim/score --start-offset {} --duration 0.5 --rate 5 --loop --wait-for-subscribers 0 2> play.txt &\nP=$!\nsleep 4\nkill -INT $P\nwait $P\ncat play.txt >&2", netns::bin("shepherd"), offset_ms as f64 / 1000.0);
    let dir = scratch("loop");
    let out = netns::isolated(&script, "").current_dir(&dir).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    let played: usize = err.split("played ").nth(1).and_then(|r| r.split(' ').next()).and_then(|n| n.parse().ok()).unwrap_or_else(|| panic!("{err}"));
    assert!(err.contains("(interrupted)"), "{err}");
    // 0.5 s of bag at 5x is 0.1 s a pass: in 4 s, many passes.
    assert!(played >= 5 * one_pass, "played {played}, one pass is {one_pass}: {err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// The player's writers are announced by its node (issue 10, item 4): a Fast DDS peer that
/// watches a replay finds the writers of `/arena/state` and `/sim/score` under
/// `/shepherd_play` in `ros_discovery_info`, as `ros2 topic info -v` would show them.
#[test]
fn the_players_writers_are_announced_by_its_node() {
    let (_, bag, _) = recorded_game();
    let _serial = netns::serial();
    let peer = netns::fastdds_peer();
    let dir = scratch("play-announce");
    let script = format!(
        "{peer} observe 60 f.ready > peer.json &\nP=$!\nfor i in $(seq 300); do [ -f f.ready ] && break; sleep 0.1; done\n\
         {sh} play {bag} --rate 100 --duration 100 --wait-for-subscribers 2 --topics /arena/state /sim/score 2> play.txt\n\
         wait $P || true\ncat peer.json",
        sh = netns::bin("shepherd"),
    );
    let out = netns::isolated(&script, "").current_dir(&dir).output().unwrap();
    let report = json(&out, "Fast DDS observer of a replay");
    assert!(report["arena_states"].as_u64().unwrap() > 1000, "{}", report["arena_states"]);
    let owner: std::collections::BTreeMap<String, String> = report["nodes"]
        .as_object()
        .unwrap()
        .iter()
        .flat_map(|(fq, n)| n["writers"].as_array().unwrap().iter().map(move |g| (g.as_str().unwrap().to_string(), fq.clone())))
        .collect();
    for topic in ["rt/arena/state", "rt/sim/score"] {
        let owners: Vec<&str> = report["endpoints"].as_array().unwrap().iter().filter(|e| e["kind"] == "writer" && e["topic"] == topic).map(|e| owner.get(e["guid"].as_str().unwrap()).map_or("(none)", String::as_str)).collect();
        assert_eq!(owners, ["/shepherd_play"], "writers of {topic}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// A loop whose every message is due at once (a span of 1 ms at 100x) neither grows
/// without bound nor ignores Ctrl-C (hostile probe: 900 MB and deaf to SIGINT).
#[test]
fn play_loop_of_a_tiny_span_stays_bounded_and_hears_ctrl_c() {
    let (_, bag, _) = recorded_game();
    let _serial = netns::serial();
    let script = format!(
        "{} play {bag} --duration 0.001 --rate 100 --loop --wait-for-subscribers 0 2> play.txt &\nP=$!\nsleep 8\necho rss1 $(awk '/VmRSS/{{print $2}}' /proc/$P/status)\nsleep 8\necho rss2 $(awk '/VmRSS/{{print $2}}' /proc/$P/status)\nkill -INT $P\nfor i in $(seq 50); do kill -0 $P 2>/dev/null || break; sleep 0.1; done\nkill -0 $P 2>/dev/null && echo still-running\nwait $P\ncat play.txt >&2",
        netns::bin("shepherd")
    );
    let dir = scratch("tiny-loop");
    let out = netns::isolated(&script, "").current_dir(&dir).output().unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout).to_string(), String::from_utf8_lossy(&out.stderr).to_string());
    let rss = |k: &str| -> u64 { stdout.lines().find_map(|l| l.strip_prefix(k)).and_then(|v| v.trim().parse().ok()).unwrap_or_else(|| panic!("{stdout} {stderr}")) };
    assert!(!stdout.contains("still-running"), "SIGINT did not end the loop within 5 s: {stderr}");
    assert!(stderr.contains("(interrupted)"), "{stderr}");
    // From 8 s to 16 s of a loop publishing as fast as it may (past RustDDS's 6-s writer
    // cache cleaning): its memory is flat (it grew by 700 MB in 4 s).
    assert!(rss("rss2 ") < rss("rss1 ") + 20_000, "RSS grew from {} kB to {} kB", rss("rss1 "), rss("rss2 "));
    std::fs::remove_dir_all(&dir).ok();
}

/// Issue 21 item 3: the recorder's disk fills up (a 512 KiB tmpfs in the test's own mount
/// namespace). The recorder names the error and ends, the launcher says the recording
/// stopped early, the game plays to its end, and the bag reads up to its last complete
/// chunk: every message in it is whole and in order.
#[test]
fn a_full_disk_stops_the_recording_not_the_game_and_the_bag_reads_to_its_last_chunk() {
    netns::require_unshare();
    netns::require_nodes();
    let (_, full_bag, cache) = recorded_game();
    let _serial = netns::serial();
    let dir = scratch("diskfull");
    for d in ["bags", "copied"] {
        std::fs::create_dir_all(dir.join(d)).unwrap();
    }
    // The mount lives as long as the namespace: the bag is copied out before it ends.
    let script = format!(
        "mount -t tmpfs -o size=512k tmpfs bags\n{sh} launch {file} --arg seed:=5 --json --bag-dir bags --timeout 300 > out.json 2> err.txt || true\ncp -r bags/. copied/",
        sh = netns::bin("shepherd"),
        file = root().join("launch_configs/sim.yaml").display()
    );
    let out = netns::isolated(&script, "").current_dir(&dir).env("SHEPHERD_CACHE_DIR", cache).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let err = std::fs::read_to_string(dir.join("err.txt")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("out.json")).unwrap()).unwrap_or_else(|e| panic!("{e}: {err}"));
    // The game went on to its end, as the recorded game of the same seed did.
    assert_eq!(v["finished"], true, "{v}");
    assert_eq!(v["sim_time_s"].as_f64(), Some(600.0), "{v}");
    assert_eq!(v["herded"], recorded_game().0["herded"], "the same game as with a recorder that had room");
    // The recorder named the cause and what it keeps; the launcher said the recording stopped.
    assert!(err.contains("recording stopped") && err.contains("No space left on device"), "{err}");
    assert!(err.contains("the recording stopped early"), "{err}");
    assert!(v["failed_nodes"].as_array().unwrap().iter().any(|f| f.as_str().unwrap().contains("bag_recorder")), "{v}");
    // The bag reads up to its last complete chunk: what it holds is the start of what the
    // full recording of the same game holds, topic by topic, every message whole.
    let bag = std::fs::read_dir(dir.join("copied")).unwrap().filter_map(|e| e.ok().map(|e| e.path())).find(|p| p.is_dir() && p.file_name().is_some_and(|n| n != "params")).expect("a bag directory");
    let cut = rosbag::read_bag(&bag).unwrap();
    assert!(!cut.complete, "the bag is known to be cut off");
    assert!(cut.damage.iter().any(|d| d.to_string().contains("unfinished chunk record") || d.to_string().contains("truncated")), "{:?}", cut.damage);
    assert!(cut.messages.len() > 100, "{} messages kept", cut.messages.len());
    let full = rosbag::read_bag(Path::new(full_bag)).unwrap();
    for t in ["/sim/ground_truth", "/arena/state", "/decider/decision"] {
        let a: Vec<&Vec<u8>> = cut.messages.iter().filter(|m| m.topic == t).map(|m| &m.data).collect();
        let b: Vec<&Vec<u8>> = full.messages.iter().filter(|m| m.topic == t).map(|m| &m.data).collect();
        assert!(a.len() < b.len(), "{t}: the cut bag holds less");
        assert_eq!(&b[..a.len()], &a[..], "{t}: the kept messages are the first ones of the game, unchanged");
    }
    std::fs::remove_dir_all(&dir).ok();
}
