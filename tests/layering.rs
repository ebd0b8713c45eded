//! The layering, as the workspace's dependency graph shows it (`cargo metadata` for who
//! depends on whom, `cargo tree -p PACKAGE -e normal` for what each package links):
//!
//! - the cores (`nodes/cores/*`) import no DDS, no MAVLink, no async runtime and no bag storage;
//! - `node_runtime` is generic ROS plumbing: no game crate;
//! - `node_kit` (topics, conversions, frames, the lockstep join, the Stepper seam and its
//!   hosts) stands on `game_model`, `node_runtime` and `shepherd_msgs` only;
//! - the flight-stack bridges (`px4_bridge`, `mavlink_bridge`, each its wire and node, and
//!   their shared `flight_bridge` loop) link neither the simulator, nor the other cores, nor
//!   any ML crate: a real-vehicle build of a bridge carries none of them;
//! - the pipeline (the game nodes' steppers and executables) depends on the cores,
//!   `node_kit`, the two wire crates (the emulated autopilots' sides share their messages and
//!   transport), `node_runtime` and `shepherd_msgs` only among this workspace's crates, and
//!   neither it, the bridges nor `bag_io` (the recorder node and playback) links the CLI,
//!   the harness, plotters, indicatif or clap's derive macros;
//! - the launcher (launch files and the process supervisor) is generic: no game crate, no DDS;
//! - the CLI (`shepherd`) is a leaf: nothing depends on it; only the CLI uses the harness
//!   and `bag_io`.

use std::collections::{BTreeMap, BTreeSet};

struct Graph {
    /// package name -> names of its normal dependencies (direct).
    deps: BTreeMap<String, BTreeSet<String>>,
    workspace: BTreeSet<String>,
}

fn graph() -> &'static Graph {
    static GRAPH: std::sync::OnceLock<Graph> = std::sync::OnceLock::new();
    GRAPH.get_or_init(read_graph)
}

fn read_graph() -> Graph {
    let manifest = concat!(env!("CARGO_MANIFEST_DIR"), "/../../Cargo.toml");
    // Resolved for this host only, as `cargo tree` shows it (other platforms' crates are
    // not downloaded).
    let rustc = std::process::Command::new("rustc").arg("-vV").output().expect("rustc runs");
    let host = String::from_utf8_lossy(&rustc.stdout).lines().find_map(|l| l.strip_prefix("host: ").map(str::to_string)).expect("rustc -vV names the host");
    let out = std::process::Command::new(env!("CARGO")).args(["metadata", "--format-version", "1", "--offline", "--filter-platform", &host, "--manifest-path", manifest]).output().expect("cargo metadata runs");
    assert!(out.status.success(), "cargo metadata failed: {}", String::from_utf8_lossy(&out.stderr));
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout).expect("cargo metadata prints JSON");
    let name_of: BTreeMap<String, String> = meta["packages"].as_array().unwrap().iter().map(|p| (p["id"].as_str().unwrap().to_string(), p["name"].as_str().unwrap().to_string())).collect();
    let workspace = meta["workspace_members"].as_array().unwrap().iter().map(|id| name_of[id.as_str().unwrap()].clone()).collect();
    let mut deps = BTreeMap::new();
    for node in meta["resolve"]["nodes"].as_array().unwrap() {
        let from = name_of[node["id"].as_str().unwrap()].clone();
        let normal: BTreeSet<String> = node["deps"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|d| d["dep_kinds"].as_array().unwrap().iter().any(|k| k["kind"].is_null()))
            .map(|d| name_of[d["pkg"].as_str().unwrap()].clone())
            .collect();
        deps.entry(from).or_insert_with(BTreeSet::new).extend(normal);
    }
    Graph { deps, workspace }
}

impl Graph {
    /// Every package `root` links, transitively, with the features `root` itself asks for:
    /// `cargo tree -p ROOT -e normal` (the metadata graph unifies features across the
    /// whole workspace, so the CLI's clap derive would show up everywhere).
    fn closure(&self, root: &str) -> BTreeSet<String> {
        let manifest = concat!(env!("CARGO_MANIFEST_DIR"), "/../../Cargo.toml");
        let out = std::process::Command::new(env!("CARGO")).args(["tree", "--offline", "-e", "normal", "--prefix", "none", "-p", root, "--manifest-path", manifest]).output().expect("cargo tree runs");
        assert!(out.status.success(), "cargo tree -p {root} failed: {}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8_lossy(&out.stdout).lines().skip(1).filter_map(|l| l.split_whitespace().next().map(str::to_string)).collect()
    }

    fn workspace_deps(&self, root: &str) -> BTreeSet<String> {
        self.deps[root].iter().filter(|d| self.workspace.contains(*d)).cloned().collect()
    }

    fn dependents(&self, of: &str) -> Vec<String> {
        self.deps.iter().filter(|(_, ds)| ds.contains(of)).map(|(p, _)| p.clone()).collect()
    }
}

const CORES: [&str; 6] = ["game_model", "sim_plant", "arena_estimator", "policies", "trajectory_planner", "flight_supervisor"];

#[test]
fn cores_import_no_dds_runtime_or_storage() {
    let g = graph();
    for core in CORES {
        let all = g.closure(core);
        for banned in ["ros2-client", "rustdds", "tokio", "mcap", "mavlink", "shepherd_msgs", "node_runtime", "node_kit", "pipeline"] {
            assert!(!all.contains(banned), "core {core} links {banned}");
        }
        for d in g.workspace_deps(core) {
            assert!(CORES.contains(&d.as_str()), "core {core} depends on {d}, which is not a core");
        }
    }
}

#[test]
fn node_runtime_is_generic_plumbing() {
    let g = graph();
    let all = g.closure("node_runtime");
    for banned in CORES.iter().copied().chain(["node_kit", "pipeline", "rosbag", "sim_harness", "shepherd"]) {
        assert!(!all.contains(banned), "node_runtime links {banned}");
    }
}

#[test]
fn node_kit_stands_on_the_game_model_and_the_runtime_only() {
    let g = graph();
    let expected: BTreeSet<String> = ["game_model", "input_file", "node_runtime", "shepherd_msgs"].iter().map(|s| s.to_string()).collect();
    assert_eq!(g.workspace_deps("node_kit"), expected);
}

/// Issue 23 item 5: a bridge built for a real vehicle links no simulator and no ML crate.
#[test]
fn the_bridges_link_neither_the_simulator_nor_an_ml_crate() {
    let g = graph();
    for bridge in ["flight_bridge", "px4_bridge", "mavlink_bridge"] {
        let all = g.closure(bridge);
        for banned in ["sim_plant", "arena_estimator", "policies", "trajectory_planner", "pipeline", "sim_harness", "shepherd", "rosbag", "safetensors", "rayon"] {
            assert!(!all.contains(banned), "{bridge} links {banned}");
        }
        let ml: Vec<&String> = all.iter().filter(|c| c.starts_with("candle")).collect();
        assert!(ml.is_empty(), "{bridge} links {ml:?}");
        let ws = g.workspace_deps(bridge);
        let allowed: BTreeSet<String> = ["game_model", "flight_supervisor", "node_kit", "node_runtime", "shepherd_msgs", "flight_bridge"].iter().map(|s| s.to_string()).collect();
        assert!(ws.is_subset(&allowed), "{bridge} depends on {:?}", ws.difference(&allowed).collect::<Vec<_>>());
    }
    // Each wire in its own crate: neither bridge links the other's.
    assert!(!g.closure("px4_bridge").contains("mavlink") && !g.closure("px4_bridge").contains("mavlink_bridge"));
    assert!(!g.closure("mavlink_bridge").contains("px4_bridge"));
}

#[test]
fn node_executables_link_no_tool_crates() {
    let g = graph();
    let expected: BTreeSet<String> = CORES.iter().map(|s| s.to_string()).chain(["input_file", "node_runtime", "shepherd_msgs", "node_kit", "px4_bridge", "mavlink_bridge"].map(String::from)).collect();
    let pipeline_ws = g.workspace_deps("pipeline");
    assert!(pipeline_ws.is_subset(&expected), "the pipeline depends on {:?} beyond the cores, node_kit, the wires, node_runtime and shepherd_msgs", pipeline_ws.difference(&expected).collect::<Vec<_>>());
    for package in ["pipeline", "bag_io", "px4_bridge", "mavlink_bridge"] {
        let all = g.closure(package);
        for banned in ["shepherd", "sim_harness", "plotters", "indicatif", "clap_derive", "env_logger"] {
            assert!(!all.contains(banned), "{package} (node executables) links {banned}");
        }
    }
    assert_eq!(g.workspace_deps("bag_io"), ["node_runtime", "rosbag", "shepherd_msgs"].iter().map(|s| s.to_string()).collect(), "recording and playback stand on the runtime and the bag crate only");
}

#[test]
fn the_cli_is_a_leaf_and_its_tool_libraries_serve_it_alone() {
    let g = graph();
    assert!(g.dependents("shepherd").is_empty(), "shepherd is depended on by {:?}", g.dependents("shepherd"));
    // Bag recording and playback are a library the CLI plays bags with.
    assert_eq!(g.dependents("bag_io"), vec!["shepherd".to_string()]);
    // The harness is a tool library: only the CLI uses it.
    assert_eq!(g.dependents("sim_harness"), vec!["shepherd".to_string()]);
}

#[test]
fn the_launcher_is_generic_and_links_no_dds() {
    let g = graph();
    let all = g.closure("launcher");
    for banned in CORES.iter().copied().chain(["pipeline", "node_kit", "node_runtime", "shepherd_msgs", "rosbag", "sim_harness", "shepherd", "ros2-client", "rustdds", "mcap"]) {
        assert!(!all.contains(banned), "the launcher links {banned}");
    }
}
