//! The flight-stack bridges against independent implementations of the stacks' sides
//! (issue 11): a Cyclone DDS PX4 with px4_msgs built from the vendored .msg files, and a
//! pymavlink ArduPilot; and the supervisor's failsafes in full node sets through the
//! PX4-like plant (free-running, a short game), read back from the recorded bag by the
//! Python MCAP reader. Every run must end with the vehicle disarmed.

mod netns;

use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("shepherd-flight-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn peers() -> String {
    root().join("tests/interop/flight_peers.py").display().to_string()
}

fn report(out: &std::process::Output, what: &str) -> serde_json::Value {
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().rev().find(|l| l.starts_with('{')).unwrap_or_else(|| panic!("{what} printed no report:\n{text}\n{}", String::from_utf8_lossy(&out.stderr)));
    serde_json::from_str(line).unwrap_or_else(|e| panic!("{what}: {e}: {line}"))
}

fn require_bridges() {
    netns::require_unshare();
    netns::require_nodes();
    for b in ["px4_bridge", "mavlink_bridge"] {
        assert!(std::path::Path::new(&netns::bin(b)).exists(), "{} is missing: run ./tests/run.sh", netns::bin(b));
    }
}

/// Runs `peer_args` of flight_peers.py against `bridge` (free-running, wall clock).
fn against_peer(bridge: &str, peer_args: &str) -> serde_json::Value {
    against_peer_with(bridge, "", peer_args)
}

fn against_peer_with(bridge: &str, bridge_args: &str, peer_args: &str) -> serde_json::Value {
    let _serial = netns::serial();
    require_bridges();
    let d = dir(&format!("{bridge}-{}", bridge_args.replace(|c: char| !c.is_ascii_alphanumeric(), "_")));
    let script = format!(
        "{bridge} --ros-args -p supervisor.hold_s:=1.0 -p supervisor.takeoff_altitude:=1.6 {bridge_args} 2> bridge.log &\n{py} {peers} {peer_args} > peer.json; s=$?\nkill -INT $!; wait\ncat peer.json; exit $s",
        bridge = netns::bin(bridge),
        py = netns::python(),
        peers = peers(),
    );
    let out = netns::isolated(&script, "").current_dir(&d).env("PYTHONPATH", root().join("tests/interop")).output().unwrap();
    let r = report(&out, bridge);
    let log = std::fs::read_to_string(d.join("bridge.log")).unwrap_or_default();
    assert_eq!(r["errors"].as_array().map(Vec::len), Some(0), "{r}\nbridge log:\n{log}");
    std::fs::remove_dir_all(&d).ok();
    r
}

#[test]
fn px4_bridge_against_a_cyclone_dds_px4() {
    let r = against_peer("px4_bridge", "px4 --seconds 40");
    assert!(r["ocm_rate_hz"].as_f64().unwrap() >= 10.0, "{r}");
    let states: Vec<&str> = r["states"].as_array().unwrap().iter().map(|s| s[0].as_str().unwrap()).collect();
    for s in ["arming", "taking_off", "offboarding", "game", "hold", "landing", "disarming", "done"] {
        assert!(states.contains(&s), "the supervisor never reported {s}: {states:?}");
    }
}

/// PX4 without UXRCE_DDS_SYNCT stamps with its boot clock (here booted 37 s before the
/// peer): with `px4_clock:=boot` the bridge maps it to ours by the samples' arrival, and
/// the peer checks `/drone/odom`'s stamp against the wall time it sent the odometry at.
/// (With PX4's default, SYNCT on, the peer stamps on our clock and publishes
/// timesync_status: `px4_bridge_against_a_cyclone_dds_px4`.)
#[test]
fn px4_bridge_maps_px4s_boot_clock_without_uxrce_dds_synct() {
    let r = against_peer_with("px4_bridge", "-p px4_clock:=boot", "px4 --seconds 40 --synct 0 --boot-s 37");
    let states: Vec<&str> = r["states"].as_array().unwrap().iter().map(|s| s[0].as_str().unwrap()).collect();
    assert!(states.contains(&"game") && states.contains(&"done"), "{states:?}");
}

/// PX4 1.15 publishes the unversioned `vehicle_status`; with `px4_version:=v1.15` the bridge
/// reads it (and flies the same sequence).
#[test]
fn px4_bridge_reads_px4_1_15s_unversioned_status() {
    let r = against_peer_with("px4_bridge", "-p px4_version:=v1.15", "px4 --seconds 40 --release 1.15");
    let states: Vec<&str> = r["states"].as_array().unwrap().iter().map(|s| s[0].as_str().unwrap()).collect();
    assert!(states.contains(&"game") && states.contains(&"done"), "{states:?}");
}

/// PX4 1.18 publishes `vehicle_status_v4` (another layout: `system_id` and `failsafe` sit
/// elsewhere), `battery_status_v1` (no `serial_number`) and `vehicle_command_ack_v1`; the
/// peer builds them from PX4/px4_msgs `release/1.18`. With `px4_version:=v1.18` the bridge
/// learns the vehicle's system id from the v4 status (every command addressed to system 2,
/// checked by the peer), flies the sequence, and the v1 battery falling to 10 % one second
/// into the game puts the vehicle on hold for `battery_low`.
#[test]
fn px4_bridge_reads_px4_1_18s_versioned_layouts() {
    let r = against_peer_with("px4_bridge", "-p px4_version:=v1.18", "px4 --seconds 40 --release 1.18 --battery-low-after 1.0");
    let states: Vec<(&str, &str)> = r["states"].as_array().unwrap().iter().map(|s| (s[0].as_str().unwrap(), s[1].as_str().unwrap())).collect();
    assert!(states.contains(&("hold", "battery_low")), "{states:?}");
    assert!(states.iter().any(|s| s.0 == "done"), "{states:?}");
}

/// PX4 1.17: the status keeps 1.16's name and fields, the battery is `battery_status_v1`.
#[test]
fn px4_bridge_reads_px4_1_17s_battery() {
    let r = against_peer_with("px4_bridge", "-p px4_version:=v1.17", "px4 --seconds 40 --release 1.17 --battery-low-after 1.0");
    let states: Vec<(&str, &str)> = r["states"].as_array().unwrap().iter().map(|s| (s[0].as_str().unwrap(), s[1].as_str().unwrap())).collect();
    assert!(states.contains(&("hold", "battery_low")), "{states:?}");
}

/// Two bridges of kind `bridge` (each with its own `bridge_args`) and two peers (each with
/// its `peer_args`) in one namespace, the peers at once; their reports, each checked
/// error-free.
fn two_vehicles(name: &str, bridge: &str, bridge_args: [&str; 2], peer_args: [&str; 2]) -> Vec<serde_json::Value> {
    let _serial = netns::serial();
    require_bridges();
    let d = dir(name);
    let (bin, py, peers) = (netns::bin(bridge), netns::python(), peers());
    let script = format!(
        "{bin} --ros-args -p supervisor.hold_s:=1.0 -p supervisor.takeoff_altitude:=1.6 {b1} 2> bridge1.log &\n\
         {bin} --ros-args -p supervisor.hold_s:=1.0 -p supervisor.takeoff_altitude:=1.6 {b2} 2> bridge2.log &\n\
         {py} {peers} {p1} > peer1.json & P1=$!\n\
         {py} {peers} {p2} > peer2.json; s2=$?\n\
         wait $P1; s1=$?\n\
         pkill -INT -f '^{bin} '; wait\n\
         cat peer1.json; echo; cat peer2.json; exit $((s1 + s2))",
        b1 = bridge_args[0],
        b2 = bridge_args[1],
        p1 = peer_args[0],
        p2 = peer_args[1],
    );
    let out = netns::isolated(&script, "").current_dir(&d).env("PYTHONPATH", root().join("tests/interop")).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    let reports: Vec<serde_json::Value> = text.lines().filter(|l| l.starts_with('{')).map(|l| serde_json::from_str(l).unwrap()).collect();
    let logs: String = (1..=2).map(|n| std::fs::read_to_string(d.join(format!("bridge{n}.log"))).unwrap_or_default()).collect::<Vec<_>>().join("\n---\n");
    assert_eq!(reports.len(), 2, "two reports: {text}\n{}\n{logs}", String::from_utf8_lossy(&out.stderr));
    for (k, r) in reports.iter().enumerate() {
        assert_eq!(r["errors"].as_array().map(Vec::len), Some(0), "{name}, vehicle {}: {r}\nbridge logs:\n{logs}", k + 1);
    }
    std::fs::remove_dir_all(&d).ok();
    reports
}

/// Issue 18, item 3: two PX4s in one graph, SITL instances 1 and 2 (MAV_SYS_ID 2 and 3)
/// under the namespaces `px4_1` and `px4_2` (as the uXRCE-DDS agent names them), each with
/// its own bridge in its namespace: each PX4 peer flies the whole sequence and sees every
/// command addressed to its own system id, none to the other's.
#[test]
fn two_px4s_in_one_graph_are_each_commanded_by_their_own_id() {
    let reports = two_vehicles("two-px4", "px4_bridge", ["-r __ns:=/px4_1", "-r __ns:=/px4_2"], ["px4 --seconds 40 --ns px4_1 --system-id 2", "px4 --seconds 40 --ns px4_2 --system-id 3"]);
    for (k, r) in reports.iter().enumerate() {
        let states: Vec<&str> = r["states"].as_array().unwrap().iter().map(|s| s[0].as_str().unwrap()).collect();
        assert!(states.contains(&"game") && states.contains(&"done"), "PX4 {}: {states:?}", k + 1);
    }
}

/// Issue 18, item 3: two ArduPilots (SYSID_THISMAV 2 and 3), each on its own link to its
/// own bridge: each bridge takes its vehicle's ids from its heartbeat, and each autopilot
/// flies the whole sequence with every command and target addressed to it.
#[test]
fn two_ardupilots_are_each_commanded_by_their_own_id() {
    two_vehicles(
        "two-ardupilot",
        "mavlink_bridge",
        ["-r __ns:=/copter_1 -p mavlink_url:=udpin:127.0.0.1:14551", "-r __ns:=/copter_2 -p mavlink_url:=udpin:127.0.0.1:14552"],
        ["mavlink --seconds 40 --ns copter_1 --port 14551 --system-id 2", "mavlink --seconds 40 --ns copter_2 --port 14552 --system-id 3"],
    );
}

#[test]
fn mavlink_bridge_against_a_pymavlink_ardupilot() {
    let r = against_peer("mavlink_bridge", "mavlink --seconds 40");
    let states: Vec<&str> = r["states"].as_array().unwrap().iter().map(|s| s[0].as_str().unwrap()).collect();
    for s in ["guided", "arming", "taking_off", "game", "hold", "landing", "done"] {
        assert!(states.contains(&s), "the supervisor never reported {s}: {states:?}");
    }
}

/// An autopilot without `MAV_CMD_SET_MESSAGE_INTERVAL` (it answers UNSUPPORTED) streams
/// by ArduPilot's groups: the bridge asks for POSITION and EXTRA1 with `REQUEST_DATA_STREAM`
/// and makes odometry of `LOCAL_POSITION_NED` and `ATTITUDE` (the peer checks the pose by
/// hand); with no `EXTENDED_SYS_STATE` in any group, landed comes from the height.
#[test]
fn mavlink_bridge_asks_by_stream_groups_when_intervals_are_refused() {
    let r = against_peer("mavlink_bridge", "mavlink --seconds 40 --legacy-streams");
    let states: Vec<&str> = r["states"].as_array().unwrap().iter().map(|s| s[0].as_str().unwrap()).collect();
    for s in ["guided", "arming", "taking_off", "game", "hold", "landing", "done"] {
        assert!(states.contains(&s), "the supervisor never reported {s}: {states:?}");
    }
}

/// A free-running game through sim_px4.yaml (40 s of game at 2x), recorded; `during` runs
/// in the namespace once the supervisor reports the game. Returns the bag's flight report
/// and the launch log.
fn px4_game_with(name: &str, plant_faults: &str, during: &str) -> (serde_json::Value, String) {
    let _serial = netns::serial();
    require_bridges();
    let d = dir(name);
    // The plant's flight-stack parameters, with the faults to inject.
    let px4 = std::fs::read_to_string(root().join("launch_configs/params/px4.yaml")).unwrap();
    // px4.yaml ends with the plant's own block: the faults go into it.
    assert!(px4.trim_end().ends_with("px4_system_id: 2") && px4.contains("\nsim_plant:\n  ros__parameters:\n"), "px4.yaml's last block is sim_plant's");
    std::fs::write(d.join("plant.yaml"), format!("{}\n{plant_faults}", px4.trim_end())).unwrap();
    let script = format!(
        "{shepherd} launch {cfg} --arg lockstep:=false --arg real_time_factor:=2 --arg plant_params:=plant.yaml --set arena.duration=40 --bag-dir bags > launch.log 2>&1 &\nL=$!\nfor i in $(seq 900); do grep -q 'offboarding -> game' launch.log && break; sleep 0.1; done\n{during}\nwait $L\n{py} {bagpy} bags/*/ > bag.json",
        shepherd = netns::bin("shepherd"),
        cfg = root().join("launch_configs/sim_px4.yaml").display(),
        py = netns::python(),
        bagpy = root().join("tests/interop/flight_bag.py").display(),
    );
    let out = netns::isolated(&script, "").current_dir(&d).env("PYTHONPATH", root().join("tests/interop")).env("SHEPHERD_CACHE_DIR", d.join("cache")).output().unwrap();
    let log = std::fs::read_to_string(d.join("launch.log")).unwrap_or_default();
    assert!(out.status.success(), "{name}: {}\n{log}", String::from_utf8_lossy(&out.stderr));
    let bag: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("bag.json")).unwrap()).unwrap_or_else(|e| panic!("{name}: bag report: {e}\n{log}"));
    std::fs::remove_dir_all(&d).ok();
    (bag, log)
}

fn transition<'a>(bag: &'a serde_json::Value, state: &str) -> &'a serde_json::Value {
    bag["transitions"].as_array().unwrap().iter().find(|t| t["state"] == state).unwrap_or_else(|| panic!("no transition to {state}: {bag}"))
}

fn ends_disarmed_on_the_ground(bag: &serde_json::Value, log: &str) {
    let last = bag["px4"].as_array().unwrap().last().unwrap();
    assert_eq!(last["armed"], false, "PX4's last status says armed: {bag}");
    assert!(bag["last_odom_z"].as_f64().unwrap() < 0.05, "not on the ground: {bag}");
    assert!(log.contains("the flight stack's vehicle is disarmed"), "{log}");
}

#[test]
fn estimator_killed_mid_game_holds_then_lands_and_disarms() {
    let (bag, log) = px4_game_with("estimator", "", "sleep 4\npkill -INT -f '^[^ ]*/arena_estimator '");
    let hold = transition(&bag, "hold");
    assert_eq!(hold["reason"], "estimate_stale", "{bag}");
    // The supervisor's defaults: estimate_timeout_s 1, hold_s 3.
    let last = bag["last_estimate"].as_f64().unwrap();
    let t_hold = hold["t"].as_f64().unwrap();
    assert!((1.0..1.5).contains(&(t_hold - last)), "hold {:.2} s after the last estimate (timeout 1 s): {bag}", t_hold - last);
    let t_land = transition(&bag, "landing")["t"].as_f64().unwrap();
    assert!((t_land - t_hold - 3.0).abs() < 0.15, "landing {:.2} s after the hold (hold_s 3): {bag}", t_land - t_hold);
    // PX4 was put in Hold (AUTO_LOITER, 4), then Land (AUTO_LAND, 18), unless the vehicle
    // was on the ground already (a head-block touchdown): then it is disarmed where it is.
    let navs: Vec<u64> = bag["px4"].as_array().unwrap().iter().map(|p| p["nav_state"].as_u64().unwrap()).collect();
    let on_ground = transition(&bag, "landing")["landed"] == true;
    assert!(navs.windows(2).any(|w| w == [14, 4]), "PX4 modes {navs:?}: no Hold from offboard");
    assert!(on_ground || navs.windows(2).any(|w| w == [4, 18]), "PX4 modes {navs:?}: no Land after the Hold");
    assert_eq!(transition(&bag, "done")["reason"], "estimate_stale");
    ends_disarmed_on_the_ground(&bag, &log);
}

#[test]
fn when_the_setpoints_stop_reaching_px4_it_leaves_offboard_and_the_supervisor_reports_it() {
    // PX4's input link is down from t = 8 s for 3 s: no offboard stream, no setpoint, no
    // command reaches it. (A stopped bridge process would do, but RustDDS's event loop dies
    // on the EINTR that SIGSTOP/SIGCONT leaves, so the plant injects the fault instead.)
    let (bag, log) = px4_game_with("link", "    link_down_at_s: 8.0\n    link_down_s: 3.0\n", "");
    let px4 = bag["px4"].as_array().unwrap();
    let left = px4.iter().find(|p| p["nav_state"] == 4 && p["failsafe"] == true).unwrap_or_else(|| panic!("PX4 never left offboard for Hold on its own: {bag}"));
    // COM_OF_LOSS_T = 1 s after the last heartbeat (just before 8 s).
    let t_left = left["t"].as_f64().unwrap();
    assert!((8.9..9.2).contains(&t_left), "PX4 left offboard at {t_left} s (link down at 8 s, COM_OF_LOSS_T 1 s): {bag}");
    let hold = transition(&bag, "hold");
    assert_eq!(hold["reason"], "offboard_lost", "{bag}");
    assert!(hold["t"].as_f64().unwrap() >= t_left - 0.05, "{bag}");
    ends_disarmed_on_the_ground(&bag, &log);
}

/// An operator lands the vehicle mid-game with `ros2 param set /px4_bridge land true`
/// (here `shepherd param set`, which speaks the same services). Free-running, the request
/// may find the drone in the air or touched down on a head block; either way it is the
/// operator's request that ends the game's flight.
#[test]
fn an_operator_lands_the_vehicle_with_the_land_parameter() {
    // The parameter client must first discover the bridge, which under load can take longer
    // than one try allows: it tries again until the set is accepted.
    let during = format!("sleep 3\nfor i in $(seq 20); do {} param set /px4_bridge land true >> param.txt 2>&1 && break; sleep 0.5; done", netns::bin("shepherd"));
    let (bag, log) = px4_game_with("land", "", &during);
    // The first state after the game is the operator's: landing, or, when the request finds
    // the vehicle touched down (a head block), disarming on the spot (the supervisor enters
    // landing and leaves it in the same tick, so the status stream shows disarming).
    let transitions = bag["transitions"].as_array().unwrap();
    let game = transitions.iter().position(|t| t["state"] == "game").unwrap_or_else(|| panic!("no game: {bag}"));
    let next = transitions.get(game + 1).unwrap_or_else(|| panic!("nothing after the game: {bag}"));
    assert_eq!(next["reason"], "commanded", "{bag}");
    assert!(next["state"] == "landing" || (next["state"] == "disarming" && next["landed"] == true), "{bag}");
    assert!(log.contains("land requested (parameter land)"), "{log}");
    ends_disarmed_on_the_ground(&bag, &log);
}

#[test]
fn a_low_battery_holds_then_lands() {
    // A battery at 25 % that empties in 100 s armed: under battery_low (20 %) 5 s after arming.
    let (bag, log) = px4_game_with("battery", "    px4:\n      battery_start: 0.25\n      endurance_s: 100.0\n", "");
    let hold = transition(&bag, "hold");
    assert_eq!(hold["reason"], "battery_low", "{bag}");
    let armed = transition(&bag, "taking_off")["t"].as_f64().unwrap();
    let t = hold["t"].as_f64().unwrap();
    assert!((4.9..5.6).contains(&(t - armed)), "hold {:.2} s after arming (5 s to 20 %): {bag}", t - armed);
    assert_eq!(transition(&bag, "landing")["reason"], "battery_low");
    ends_disarmed_on_the_ground(&bag, &log);
}

#[test]
fn a_setpoint_out_of_the_arena_breaks_the_geofence_and_holds() {
    // The planner dies; a bad one sends the vehicle 6 m past the arena's east edge.
    // (It starts before the planner is stopped, so the setpoints never go stale.)
    // The real planner stops once the bad one's setpoints flow (its discovery takes a while).
    let during = format!("{} {} push --x 26 --y 10 --seconds 14 --ready push.ready > push.json &\nfor i in $(seq 200); do [ -f push.ready ] && break; sleep 0.05; done\npkill -INT -f '^[^ ]*/trajectory_planner '\nwait $!", netns::python(), peers());
    let (bag, log) = px4_game_with("geofence", "", &during);
    let hold = transition(&bag, "hold");
    assert_eq!(hold["reason"], "geofence", "{bag}");
    assert_eq!(transition(&bag, "landing")["reason"], "geofence");
    ends_disarmed_on_the_ground(&bag, &log);
}
