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
fn lockstep_matches_in_process(preset: &str, config: &str, seed: u64, policy: &str) {
    netns::require_unshare();
    let cache = cache(&format!("{preset}-{seed}"));
    let sim = std::process::Command::new(env!("CARGO_BIN_EXE_shepherd"))
        .args(["sim", "--preset", preset, "--policy", policy, "--seed", &seed.to_string(), "--samples", "200", "--json"])
        .env("SHEPHERD_CACHE_DIR", &cache)
        .output()
        .unwrap();
    let sim = json(&sim, "shepherd sim");
    let script = format!(
        "exec {} launch {} --arg seed:={seed} --arg policy:={policy} --json --timeout 300",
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
}

#[test]
fn lockstep_dds_game_equals_in_process_game_paper() {
    lockstep_matches_in_process("paper", "sim.yaml", 3, "rollout");
}

#[test]
fn lockstep_dds_game_equals_in_process_game_iarc_paper_lut() {
    // The decider builds its LUT from the launch default M = 1200; the in-process run above
    // uses --samples 200 only for rollout. Use the same table size here.
    netns::require_unshare();
    let cache = cache("iarc-lut");
    let sim = std::process::Command::new(env!("CARGO_BIN_EXE_shepherd"))
        .args(["sim", "--preset", "iarc", "--policy", "paper-lut", "--seed", "2", "--json"])
        .env("SHEPHERD_CACHE_DIR", &cache)
        .output()
        .unwrap();
    let sim = json(&sim, "shepherd sim");
    let script = format!("exec {} launch {} --arg seed:=2 --arg policy:=paper-lut --json --timeout 300", netns::bin("shepherd"), root().join("launch_configs/sim_iarc.yaml").display());
    let launched = json(&netns::isolated(&script, "").env("SHEPHERD_CACHE_DIR", &cache).output().unwrap(), "shepherd launch");
    let e = &sim["episodes"][0];
    assert_eq!(launched["herded"], e["herded"]);
    assert_eq!(bits(&launched["final_robots"]), bits(&e["final_robots"]), "final robot states bit for bit");
    std::fs::remove_dir_all(&cache).ok();
}
