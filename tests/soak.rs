//! Soak (issue 21, item 5): games back to back in one launch, and one long game, measuring
//! what each process holds. The hour at 1x is an ignored test (`-- --ignored`); the suite
//! runs three lockstep games and one lockstep game sampled every second.

#[allow(dead_code)]
mod netns;

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("shepherd-soak-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn launch(dir: &Path, args: &str) -> serde_json::Value {
    netns::require_unshare();
    netns::require_nodes();
    let script = format!("{} launch {args} --json --bag-dir {}/bags > out.json 2> err.txt; echo $? > rc", netns::bin("shepherd"), dir.display());
    let out = netns::isolated(&script, "").current_dir(dir).env("SHEPHERD_CACHE_DIR", dir.join("cache")).output().unwrap();
    let err = std::fs::read_to_string(dir.join("err.txt")).unwrap_or_default();
    assert!(out.status.success(), "{}{err}", String::from_utf8_lossy(&out.stderr));
    let rc = std::fs::read_to_string(dir.join("rc")).unwrap();
    assert_eq!(rc.trim(), "0", "shepherd launch failed: {}", err.lines().filter(|l| !l.contains("[INFO]")).collect::<Vec<_>>().join("\n"));
    serde_json::from_str(&std::fs::read_to_string(dir.join("out.json")).unwrap()).unwrap_or_else(|e| panic!("{e}: {err}"))
}

/// For each node, its samples in time order: (t, rss KiB, fds, sockets, threads).
fn series(samples: &serde_json::Value) -> std::collections::BTreeMap<String, Vec<(f64, u64, u64, u64, u64)>> {
    let mut out: std::collections::BTreeMap<String, Vec<(f64, u64, u64, u64, u64)>> = Default::default();
    for s in samples.as_array().expect("samples") {
        let u = |k: &str| s[k].as_u64().unwrap_or_else(|| panic!("{k} in {s}"));
        out.entry(s["node"].as_str().unwrap().to_string()).or_default().push((s["t_s"].as_f64().unwrap(), u("rss_kib"), u("fds"), u("sockets"), u("threads")));
    }
    out
}

/// A long run holds steady: from the middle of the run to its end, no node gains a
/// descriptor, a socket or a thread, and (with `rss_slack_kib`) its memory grows by less.
fn assert_steady(samples: &serde_json::Value, rss_slack_kib: Option<u64>) {
    let s = series(samples);
    assert!(s.len() >= 5, "samples of every node: {:?}", s.keys());
    for (node, xs) in &s {
        assert!(xs.len() >= 6, "{node}: {} samples", xs.len());
        let mid = &xs[xs.len() / 2];
        let last = xs.last().unwrap();
        let peak_fds = xs[xs.len() / 2..].iter().map(|x| x.2).max().unwrap();
        let peak_threads = xs[xs.len() / 2..].iter().map(|x| x.4).max().unwrap();
        println!("{node}: rss {} -> {} KiB, fds {} -> {} (peak {peak_fds}), sockets {} -> {}, threads {} -> {} (peak {peak_threads}), t {:.0} -> {:.0} s", mid.1, last.1, mid.2, last.2, mid.3, last.3, mid.4, last.4, mid.0, last.0);
        if let Some(slack) = rss_slack_kib {
            assert!(last.1 <= mid.1 + slack, "{node}: memory grew from {} KiB to {} KiB in the second half", mid.1, last.1);
        }
        assert!(last.2 <= mid.2 && peak_fds <= mid.2 + 2, "{node}: descriptors grew from {} to {} (peak {peak_fds})", mid.2, last.2);
        assert!(last.3 <= mid.3, "{node}: sockets grew from {} to {}", mid.3, last.3);
        assert!(last.4 <= mid.4 && peak_threads <= mid.4 + 2, "{node}: threads grew from {} to {} (peak {peak_threads})", mid.4, last.4);
    }
}

/// `--games 3`: three lockstep games back to back, seeds 5, 6, 7, each a whole game with a
/// complete bag of its own; the launcher's descriptors and threads are the same after the
/// second and the third game (nothing leaks from game to game), and each game's nodes peak
/// at about the same memory.
#[test]
fn games_back_to_back_leak_nothing_and_every_bag_is_complete() {
    let _serial = netns::serial();
    let dir = scratch("games");
    let v = launch(&dir, &format!("{} --arg seed:=5 --games 3 --timeout 600", root().join("launch_configs/sim.yaml").display()));
    let games = v["games"].as_array().unwrap();
    assert_eq!(games.len(), 3, "{v}");
    assert_eq!(v["failed_games"], 0, "{v}");
    for g in games {
        // A game is over at 600 s or when no robot is left in play.
        assert_eq!(g["finished"], true, "{g}");
        let bag = rosbag::read_bag(Path::new(g["bag"].as_str().unwrap())).unwrap();
        assert!(bag.complete && bag.damage.is_empty() && bag.warnings.is_empty(), "{}: {:?} {:?}", g["bag"], bag.damage, bag.warnings);
        assert!(bag.messages.iter().any(|m| m.topic == "/sim/score"), "the bag holds the game");
    }
    let seeds: Vec<&str> = v["launcher"].as_array().unwrap().iter().map(|l| l["seed"].as_str().unwrap()).collect();
    assert_eq!(seeds, ["5", "6", "7"]);
    let l = v["launcher"].as_array().unwrap();
    println!("launcher after each game: {l:?}");
    for k in ["fds", "sockets", "threads"] {
        assert_eq!(l[1][k], l[2][k], "the launcher's {k} after games 2 and 3: {l:?}");
    }
    let rss = |g: &serde_json::Value| -> u64 { g["peak_rss_kib"].as_object().unwrap().values().map(|x| x.as_u64().unwrap()).sum() };
    let (a, c) = (rss(&games[0]) as f64, rss(&games[2]) as f64);
    assert!(c < 1.25 * a, "the nodes' peak memory: {a} KiB in the first game, {c} KiB in the third");
    std::fs::remove_dir_all(&dir).ok();
}

/// One lockstep game, every node sampled each second: no descriptor, socket or thread
/// gained in the second half. Memory is printed, not bounded, here: at lockstep speed a
/// node's RSS swings by tens of MiB with RustDDS's 6-s writer cache cleaning (the hour at
/// 1x bounds it).
#[test]
fn a_game_holds_steady_memory_descriptors_and_threads() {
    let _serial = netns::serial();
    let dir = scratch("steady");
    let v = launch(&dir, &format!("{} --arg seed:=8 --sample-every 1 --timeout 600", root().join("launch_configs/sim.yaml").display()));
    assert_eq!(v["finished"], true, "{v}");
    assert_steady(&v["samples"], None);
    std::fs::remove_dir_all(&dir).ok();
}

/// An hour of one game at real time (run with `--ignored`): sampled every minute, steady in
/// the second half; the bag complete.
#[test]
#[ignore = "an hour at 1x: cargo test --release -p shepherd --test soak -- --ignored"]
fn an_hour_at_real_time_holds_steady() {
    let _serial = netns::serial();
    let dir = scratch("hour");
    // Robots at 2 mm/s stay in play for the whole hour (at their own speed the game is over
    // in about 9 minutes, every robot out); the drone keeps deciding and flying.
    let v = launch(&dir, &format!("{} --arg seed:=9 --set arena.duration=3600 --set robots.speed=0.002 --sample-every 60 --timeout 4000", root().join("launch_configs/sim_realtime.yaml").display()));
    assert_eq!(v["finished"], true, "{v}");
    assert_eq!(v["sim_time_s"].as_f64(), Some(3600.0), "an hour of game");
    assert_steady(&v["samples"], Some(16 * 1024));
    let bag = rosbag::read_bag(Path::new(v["bag"].as_str().unwrap())).unwrap();
    assert!(bag.complete && bag.damage.is_empty(), "{:?}", bag.damage);
    std::fs::remove_dir_all(&dir).ok();
}
