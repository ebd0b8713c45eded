//! The `shepherd` command as a user runs it.

#[allow(dead_code)]
mod netns;

use std::path::PathBuf;
use std::process::{Command, Output};

fn shepherd(cache: &std::path::Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_shepherd")).args(args).env("SHEPHERD_CACHE_DIR", cache).output().expect("runs")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("shepherd-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

#[test]
fn help_and_usage_errors() {
    let d = tmp("help");
    let o = shepherd(&d, &["--help"]);
    assert!(o.status.success());
    let t = text(&o);
    for sub in ["sim", "lut", "delay"] {
        assert!(t.contains(sub), "{t}");
    }
    let o = shepherd(&d, &["sim", "--preset", "mars"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).contains("unknown preset 'mars'"));
    let o = shepherd(&d, &["sim", "--policy", "mcts"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).contains("unknown policy 'mcts'"));
}

#[test]
fn sim_json_is_deterministic_and_complete() {
    let d = tmp("json");
    let args = ["sim", "--preset", "iarc", "--policy", "paper-lut", "--samples", "40", "--episodes", "2", "--seed", "5", "--json"];
    let a = shepherd(&d, &args);
    assert!(a.status.success(), "{}", text(&a));
    let b = shepherd(&d, &args);
    assert_eq!(a.stdout, b.stdout, "same seed, identical JSON");
    let v: serde_json::Value = serde_json::from_slice(&a.stdout).unwrap();
    let eps = v["episodes"].as_array().unwrap();
    assert_eq!(eps.len(), 2);
    assert_eq!(eps[0]["seed"], 5);
    assert_eq!(eps[1]["seed"], 6);
    for e in eps {
        for k in ["herded", "driven_distance_m", "lost", "collisions"] {
            assert!(e.get(k).is_some(), "missing {k}");
        }
    }
    let mean = (eps[0]["herded"].as_f64().unwrap() + eps[1]["herded"].as_f64().unwrap()) / 2.0;
    assert_eq!(v["summary"]["herded_mean"].as_f64().unwrap(), mean);
}

#[test]
fn lut_file_round_trip_and_clear_errors() {
    let d = tmp("lut");
    let lut = d.join("paper.json");
    let o = shepherd(&d, &["lut", "build", "--preset", "paper", "--samples", "20", "--out", lut.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("samples/s"));
    let o = shepherd(&d, &["sim", "--policy", "paper-lut", "--lut", lut.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", text(&o));
    // A table built for other rules is refused, naming both.
    let o = shepherd(&d, &["sim", "--preset", "iarc", "--policy", "paper-lut", "--lut", lut.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let t = text(&o);
    assert!(t.contains("built for the 'paper' rules") && t.contains("'iarc'"), "{t}");
    // A truncated file is named.
    let bytes = std::fs::read(&lut).unwrap();
    let cut = d.join("cut.json");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let o = shepherd(&d, &["sim", "--policy", "paper-lut", "--lut", cut.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o).contains("cut.json is not a LUT file"), "{}", text(&o));
}

#[test]
fn delay_fit_writes_a_predictor_that_sim_accepts() {
    let d = tmp("delay");
    let f = d.join("delay.json");
    let o = shepherd(&d, &["delay", "fit", "--preset", "paper", "--flights", "60", "--out", f.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("fresh flights"));
    let o = shepherd(&d, &["sim", "--delay", f.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", text(&o));
    let o = shepherd(&d, &["sim", "--preset", "iarc", "--delay", f.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o).contains("fitted for the 'paper' rules"), "{}", text(&o));
}

#[test]
fn plot_writes_png_and_svg() {
    let d = tmp("plot");
    let o = shepherd(&d, &["sim", "--preset", "paper", "--plot", d.join("pics").to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    // The picture shows the game: the green edge, a path in each robot's colour, the drone's.
    let decoder = png::Decoder::new(std::fs::File::open(d.join("pics/paper-rollout-seed1.png")).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), (1200, 620));
    assert_eq!(info.color_type, png::ColorType::Rgb);
    let count = |c: [u8; 3]| buf[..info.buffer_size()].chunks(3).filter(|p| *p == c).count();
    assert!(count([0, 255, 0]) > 500, "the green edge is missing: {} green pixels", count([0, 255, 0]));
    let palette = [[31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189], [140, 86, 75], [227, 119, 194], [127, 127, 127], [188, 189, 34], [23, 190, 207]];
    let drawn = palette.iter().filter(|c| count(**c) > 50).count();
    assert!(drawn >= 8, "only {drawn} of the 10 robots' paths are drawn");
    assert!(count([60, 60, 60]) > 200, "the drone's path is missing");
    let svg = std::fs::read_to_string(d.join("pics/paper-rollout-seed1.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.matches("<polyline").count() >= 12, "{} polylines", svg.matches("<polyline").count());
}

fn wait_with_timeout(child: &mut std::process::Child, secs: u64) -> std::process::ExitStatus {
    let end = std::time::Instant::now() + std::time::Duration::from_secs(secs);
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        if std::time::Instant::now() > end {
            let _ = child.kill();
            panic!("the command did not end within {secs} s");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// Every seconds, rate and count option is checked once, where it is parsed: not finite,
/// out of range or too large to allocate is a usage error (exit 2) naming the option.
#[test]
fn numeric_options_out_of_range_are_usage_errors_naming_the_option() {
    let d = tmp("numbers");
    let cases: &[(&[&str], &str)] = &[
        (&["launch", "x.yaml", "--timeout", "nan"], "--timeout"),
        (&["launch", "x.yaml", "--timeout", "inf"], "--timeout"),
        (&["launch", "x.yaml", "--timeout", "1e300"], "--timeout"),
        (&["launch", "x.yaml", "--timeout=-5"], "--timeout"),
        (&["play", "x", "--rate", "1e-300"], "--rate"),
        (&["play", "x", "--rate", "0"], "--rate"),
        (&["play", "x", "--start-offset", "nan"], "--start-offset"),
        (&["play", "x", "--duration=-1"], "--duration"),
        (&["play", "x", "--clock", "0"], "--clock"),
        (&["play", "x", "--wait-for-subscribers", "1e12"], "--wait-for-subscribers"),
        (&["param", "get", "/n", "p", "--timeout", "inf"], "--timeout"),
        (&["sim", "--episodes", "99999999999999"], "--episodes"),
        (&["sim", "--episodes", "0"], "--episodes"),
        (&["delay", "fit", "--flights", "18446744073709551615", "--out", "x.json"], "--flights"),
        (&["lut", "build", "--samples", "1000000000", "--out", "x.json"], "--samples"),
        (&["lut", "sweep", "--step", "0"], "--step"),
        (&["bag", "bench", "--messages", "0"], "--messages"),
        (&["bag", "bench", "--rates", "0"], "--rates"),
        (&["bag", "bench", "--size", "2"], "--size"),
    ];
    for (args, option) in cases {
        let o = shepherd(&d, args);
        let t = text(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {t}");
        assert!(t.contains(option) && !t.contains("panicked"), "{args:?} does not name {option}: {t}");
    }
}

/// Options that shape a policy the command does not run are refused, not ignored.
#[test]
fn options_a_policy_does_not_use_are_refused() {
    let d = tmp("ignored");
    for (args, needle) in [
        (&["sim", "--policy", "rollout", "--lut", "t.json"][..], "--lut"),
        (&["sim", "--policy", "rollout", "--samples", "30"][..], "--samples"),
        (&["sim", "--policy", "idle", "--lut-seed", "3"][..], "--lut-seed"),
        (&["sim", "--policy", "idle", "--delay", "d.json"][..], "--delay"),
        (&["sim", "--policy", "paper-lut", "--lut", "t.json", "--samples", "30"][..], "--samples"),
        (&["eval", "bag", "--lut", "t.json"][..], "--lut"),
    ] {
        let o = shepherd(&d, args);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {}", text(&o));
        assert!(text(&o).contains(needle), "{args:?}: {}", text(&o));
    }
}

/// A predictor file that would make a game or a table run for ever (a delay beyond the
/// game) is refused at once, naming the field and the file; every cause is told once.
#[test]
fn implausible_asset_files_are_refused_at_once_naming_field_and_file() {
    let d = tmp("implausible");
    let f = d.join("delay.json");
    let o = shepherd(&d, &["delay", "fit", "--preset", "paper", "--flights", "20", "--out", f.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let mut v: serde_json::Value = serde_json::from_slice(&std::fs::read(&f).unwrap()).unwrap();
    v["predictor"]["track_s"] = serde_json::json!(1e30);
    let huge = d.join("huge.json");
    std::fs::write(&huge, v.to_string()).unwrap();
    for args in [&["sim", "--delay", huge.to_str().unwrap()][..], &["lut", "build", "--samples", "2", "--delay", huge.to_str().unwrap(), "--out", d.join("t.json").to_str().unwrap()][..]] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_shepherd")).args(args).env("SHEPHERD_CACHE_DIR", &d).stdout(std::process::Stdio::null()).stderr(std::process::Stdio::piped()).spawn().unwrap();
        let status = wait_with_timeout(&mut child, 30);
        let mut err = String::new();
        std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
        assert_eq!(status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains("huge.json") && err.contains("predictor.track_s") && err.contains("more than the game's 600 s"), "{args:?}: {err}");
        assert_eq!(err.matches("predicts more").count(), 1, "the cause is told twice: {err}");
    }
    // A file that is not a LUT, and a directory, each get one clear sentence.
    let bad = d.join("bad.json");
    std::fs::write(&bad, "{\"values\": []}").unwrap();
    let o = shepherd(&d, &["sim", "--policy", "paper-lut", "--lut", bad.to_str().unwrap()]);
    assert!(text(&o).contains("bad.json is not a LUT file: it has no meta.format") && text(&o).matches("not a LUT file").count() == 1, "{}", text(&o));
    let o = shepherd(&d, &["lut", "build", "--samples", "2", "--out", d.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "a usage error, before the table is built: {}", text(&o));
    assert!(text(&o).matches("it is a directory, not a regular file").count() == 1, "{}", text(&o));
}

/// Like other Unix tools, output into a closed pipe ends the command quietly.
#[test]
fn a_closed_pipe_ends_the_command_quietly() {
    let d = tmp("pipe");
    let mut child = Command::new(env!("CARGO_BIN_EXE_shepherd")).args(["sim", "--policy", "idle", "--episodes", "40"]).env("SHEPHERD_CACHE_DIR", &d).stdout(std::process::Stdio::piped()).stderr(std::process::Stdio::piped()).spawn().unwrap();
    let mut first = [0u8; 16];
    std::io::Read::read_exact(child.stdout.as_mut().unwrap(), &mut first).unwrap();
    drop(child.stdout.take());
    let status = wait_with_timeout(&mut child, 60);
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert!(!err.contains("panicked") && !err.to_lowercase().contains("broken pipe"), "{err}");
    use std::os::unix::process::ExitStatusExt;
    assert!(status.success() || status.signal() == Some(libc_sigpipe()), "{status:?}: {err}");
}

fn libc_sigpipe() -> i32 {
    13
}

/// A picture directory that cannot be made fails before any episode runs: when the command
/// line is read (a usage error, exit 2).
#[test]
fn a_bad_picture_directory_fails_before_the_episodes() {
    let d = tmp("plotdir");
    let blocker = d.join("file");
    std::fs::write(&blocker, "").unwrap();
    let start = std::time::Instant::now();
    let o = shepherd(&d, &["sim", "--policy", "idle", "--episodes", "2000", "--plot", blocker.join("pics").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("--plot") && text(&o).contains("Not a directory"), "{}", text(&o));
    assert!(o.stdout.is_empty(), "no episode table: {}", String::from_utf8_lossy(&o.stdout));
    assert!(start.elapsed() < std::time::Duration::from_secs(20), "it ran the episodes first");
}

/// SIGINT during a long `sim`: the episodes that finished are reported (JSON too), exit 130.
#[test]
fn sigint_reports_the_finished_episodes_and_exits_130() {
    let d = tmp("sigint");
    let mut child = Command::new(env!("CARGO_BIN_EXE_shepherd")).args(["sim", "--policy", "idle", "--episodes", "100000", "--json"]).env("SHEPHERD_CACHE_DIR", &d).stdout(std::process::Stdio::piped()).stderr(std::process::Stdio::piped()).spawn().unwrap();
    // The report can be larger than a pipe holds: read it while the command runs.
    let mut stdout = child.stdout.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut out = String::new();
        std::io::Read::read_to_string(&mut stdout, &mut out).unwrap();
        out
    });
    std::thread::sleep(std::time::Duration::from_secs(3));
    // SAFETY: kill(2) on our own child.
    assert_eq!(unsafe { libc_kill(child.id() as i32, 2) }, 0);
    let status = wait_with_timeout(&mut child, 60);
    let out = reader.join().unwrap();
    assert_eq!(status.code(), Some(130), "{out}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("the JSON of the finished episodes");
    let n = v["episodes"].as_array().unwrap().len();
    assert!(n >= 1 && n < 100_000, "{n} episodes");
    assert_eq!(v["interrupted"], true);
    assert_eq!(v["summary"]["episodes"].as_u64().unwrap() as usize, n);
}

extern "C" {
    #[link_name = "kill"]
    fn libc_kill(pid: i32, sig: i32) -> i32;
}

/// Files are written through a temporary file of their own: a user's file beside the
/// target is never touched, and nothing is left behind.
#[test]
fn writes_touch_no_other_file() {
    let d = tmp("atomic");
    let out = d.join("delay.json");
    let mine = d.join("delay.tmp");
    std::fs::write(&mine, "my notes").unwrap();
    let o = shepherd(&d, &["delay", "fit", "--flights", "20", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(std::fs::read_to_string(&mine).unwrap(), "my notes");
    let names: Vec<String> = std::fs::read_dir(&d).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).filter(|n| n.starts_with('.')).collect();
    assert!(names.is_empty(), "temporary files left: {names:?}");
}

#[test]
fn rules_files_and_single_rules_change_the_game_and_bad_ones_are_named() {
    let dir = tmp("rules");
    // `rules show` prints a complete rules file; read back, it gives the same rules.
    let show = shepherd(&dir, &["rules", "show", "--preset", "iarc", "--set", "robots.reversal_duration=2.3"]);
    assert!(show.status.success(), "{}", text(&show));
    let file = dir.join("iarc-create2.yaml");
    std::fs::write(&file, &show.stdout).unwrap();
    let f = file.to_str().unwrap();
    let back = shepherd(&dir, &["rules", "show", "--json", "--rules", f]);
    let back: serde_json::Value = serde_json::from_slice(&back.stdout).unwrap_or_else(|e| panic!("{e}: {}", text(&back)));
    assert_eq!(back["preset"], "iarc", "the file's preset key chooses the preset");
    assert_eq!(back["robots"]["reversal_duration"], 2.3);
    assert_eq!(back["obstacles"]["count"], 4);
    // The game follows them: the robot count, and the report names what changed.
    let sim = shepherd(&dir, &["sim", "--policy", "idle", "--rules", f, "--set", "robots.count=4", "--json"]);
    let sim: serde_json::Value = serde_json::from_slice(&sim.stdout).unwrap_or_else(|e| panic!("{e}: {}", text(&sim)));
    assert_eq!(sim["episodes"][0]["final_robots"].as_array().unwrap().len(), 4);
    let mut changed: Vec<&str> = sim["rules_changed"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
    changed.sort();
    assert_eq!(changed, ["robots.count", "robots.reversal_duration"]);
    // Unknown keys and bad values are errors naming the key.
    let bad = shepherd(&dir, &["sim", "--policy", "idle", "--set", "robots.sped=0.3"]);
    assert!(!bad.status.success() && text(&bad).contains("robots.sped") && text(&bad).contains("speed"), "{}", text(&bad));
    let bad = shepherd(&dir, &["sim", "--policy", "idle", "--set", "robots.exit_rule=vanish"]);
    assert!(!bad.status.success() && text(&bad).contains("robots.exit_rule") && text(&bad).contains("hold_at_edge"), "{}", text(&bad));
    std::fs::write(dir.join("list.yaml"), "- 1\n").unwrap();
    let bad = shepherd(&dir, &["sim", "--policy", "idle", "--rules", dir.join("list.yaml").to_str().unwrap()]);
    assert!(!bad.status.success() && text(&bad).contains("list.yaml"), "{}", text(&bad));
    let bad = shepherd(&dir, &["sim", "--policy", "idle", "--rules", dir.join("none.yaml").to_str().unwrap()]);
    assert!(!bad.status.success() && text(&bad).contains("none.yaml"), "{}", text(&bad));
    // A table built for other rules is refused.
    let lut = dir.join("four.json");
    let built = shepherd(&dir, &["lut", "build", "--samples", "1", "--set", "robots.count=4", "--out", lut.to_str().unwrap()]);
    assert!(built.status.success(), "{}", text(&built));
    let refused = shepherd(&dir, &["sim", "--policy", "paper-lut", "--lut", lut.to_str().unwrap()]);
    assert!(!refused.status.success() && text(&refused).contains("built for"), "{}", text(&refused));
    let taken = shepherd(&dir, &["sim", "--policy", "paper-lut", "--set", "robots.count=4", "--lut", lut.to_str().unwrap(), "--json"]);
    assert!(taken.status.success(), "{}", text(&taken));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn dqn_train_writes_weights_and_a_learning_curve_that_sim_runs() {
    let dir = tmp("dqn");
    let w = dir.join("w.safetensors");
    let ws = w.to_str().unwrap();
    let out = shepherd(&dir, &["dqn", "train", "--steps", "300", "--layers", "32", "--eval-every", "150", "--out", ws]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(text(&out).contains("steps/s"), "{}", text(&out));
    let csv = std::fs::read_to_string(dir.join("w-curve.csv")).unwrap();
    let steps: Vec<&str> = csv.lines().skip(1).map(|l| l.split(',').next().unwrap()).collect();
    assert_eq!(steps, ["0", "150", "300"], "{csv}");
    assert_eq!(&std::fs::read(dir.join("w-curve.png")).unwrap()[..4], b"\x89PNG");
    let sim = shepherd(&dir, &["sim", "--policy", "dqn", "--dqn", ws, "--json"]);
    let sim: serde_json::Value = serde_json::from_slice(&sim.stdout).unwrap_or_else(|e| panic!("{e}: {}", text(&sim)));
    let e = &sim["episodes"][0];
    assert!(e["decisions"].as_u64().unwrap() > 10, "{e}");
    assert_eq!(sim["policy"], "dqn");
    // Refused: no weights, weights for other rules, weights given to another policy.
    let none = shepherd(&dir, &["sim", "--policy", "dqn"]);
    assert!(!none.status.success() && text(&none).contains("dqn train"), "{}", text(&none));
    let other = shepherd(&dir, &["sim", "--policy", "dqn", "--dqn", ws, "--preset", "iarc"]);
    assert!(!other.status.success() && text(&other).contains("trained for the 'paper' rules"), "{}", text(&other));
    let wrong = shepherd(&dir, &["sim", "--policy", "rollout", "--dqn", ws]);
    assert!(!wrong.status.success() && text(&wrong).contains("--dqn"), "{}", text(&wrong));
    let bad = shepherd(&dir, &["dqn", "train", "--steps", "10", "--layers", "0", "--out", ws]);
    assert!(!bad.status.success() && text(&bad).contains("--layers"), "{}", text(&bad));
    std::fs::remove_dir_all(&dir).ok();
}

/// Issue 19, item 2: the rigid-body quadrotor against rotorpy (an independent simulator,
/// PyPI rotorpy) with the same airframe (tests/interop/rotorpy_check.py says what is set
/// alike): the same rotor speed sequence open loop and the same setpoint sequence closed
/// loop (our controller flying rotorpy's body) give trajectories that agree within 1 mm,
/// 1 mm/s and 0.01 deg at every 2 ms step over 5 s. The flights are not trivial: the open-loop
/// one goes over 10 m and tilts past 30 deg, the closed-loop one over 3 m (so the two bodies'
/// forces and moments are exercised, not just a hover).
#[test]
fn the_quadrotor_agrees_with_rotorpy_open_and_closed_loop() {
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/interop/rotorpy_check.py");
    let o = Command::new(netns::python()).arg(&script).arg(env!("CARGO_BIN_EXE_shepherd")).output().expect("runs python");
    assert!(o.status.success(), "rotorpy_check.py failed:\n{}", text(&o));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("not JSON ({e}):\n{}", text(&o)));
    for (check, min_travel, min_tilt) in [("open_loop", 10.0, 30.0), ("closed_loop", 3.0, 5.0)] {
        let c = &r[check];
        let f = |k: &str| c[k].as_f64().unwrap_or_else(|| panic!("{check}: no {k} in {c}"));
        assert_eq!(f("seconds"), 5.0, "{check}: {c}");
        assert!(f("displacement_m") > min_travel && f("max_tilt_deg") > min_tilt, "{check}: the flight hardly moved: {c}");
        assert!(f("max_position_m") < 1e-3, "{check}: positions differ: {c}");
        assert!(f("max_velocity_m_s") < 1e-3, "{check}: velocities differ: {c}");
        assert!(f("max_attitude_deg") < 0.01, "{check}: attitudes differ: {c}");
    }
}

/// `shepherd vehicle serve` answers a malformed line, an out-of-range number and a bad step with
/// an error naming the line and the problem, and goes on: the next good line gets rotor
/// commands (at hover, near the hover speed of the X500: sqrt(m g / 4 k) = 769.6 rad/s).
#[test]
fn vehicle_serve_names_bad_lines_and_goes_on() {
    use std::io::Write;
    let mut child = Command::new(env!("CARGO_BIN_EXE_shepherd")).args(["vehicle", "serve"]).stdin(std::process::Stdio::piped()).stdout(std::process::Stdio::piped()).spawn().unwrap();
    let hover = r#"{"pos": [0, 0, 2], "vel": [0, 0, 0], "att_xyzw": [0, 0, 0, 1], "rates": [0, 0, 0], "rotors": [769.6, 769.6, 769.6, 769.6]}"#;
    let lines = [
        "not json".to_string(),
        format!(r#"{{"h": 0.002, "state": {}, "setpoint": {{"position": [0, 0, 2]}}}}"#, hover.replace("[0, 0, 2]", "[0, 0, 1e999]")),
        format!(r#"{{"h": -1, "state": {hover}, "setpoint": {{"position": [0, 0, 2]}}}}"#),
        format!(r#"{{"h": 0.002, "state": {hover}, "setpoint": {{"position": [0, 0, 2]}}}}"#),
    ];
    let mut stdin = child.stdin.take().unwrap();
    for l in &lines {
        writeln!(stdin, "{l}").unwrap();
    }
    drop(stdin);
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success());
    let replies: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(replies.len(), 4, "{replies:?}");
    assert!(replies[0]["error"].as_str().unwrap().contains("line 1"), "{}", replies[0]);
    assert!(replies[1]["rotors"].is_null() && replies[1]["error"].as_str().unwrap().contains("line 2"), "{}", replies[1]);
    assert!(replies[2]["error"].as_str().unwrap().contains("line 3") && replies[2]["error"].as_str().unwrap().contains("h must be"), "{}", replies[2]);
    let r = replies[3]["rotors"].as_array().unwrap();
    assert!(r.iter().all(|w| (w.as_f64().unwrap() - 769.6).abs() < 5.0), "{}", replies[3]);
}

#[test]
fn outputs_go_only_to_regular_files_and_are_checked_before_the_work() {
    // A device, FIFO or directory given as an output file is refused before anything is
    // computed, and is left as it was; a picture directory that is a device is refused
    // before the weights are written (hostile probe: `delay fit --out /dev/null` replaced it).
    let d = tmp("outputs");
    let fifo = d.join("fifo");
    let _ = std::fs::remove_file(&fifo);
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let fifo_s = fifo.display().to_string();
    let dir_s = d.display().to_string();
    let weights = d.join("w.safetensors");
    let weights_s = weights.display().to_string();
    let cases: Vec<Vec<&str>> = vec![
        vec!["delay", "fit", "--preset", "iarc", "--flights", "10", "--out", "/dev/null"],
        vec!["delay", "fit", "--preset", "iarc", "--flights", "10", "--out", &fifo_s],
        vec!["delay", "fit", "--preset", "iarc", "--flights", "10", "--out", &dir_s],
        vec!["lut", "build", "--preset", "iarc", "--samples", "1", "--out", "/dev/null"],
        vec!["lut", "build", "--preset", "iarc", "--samples", "1", "--out", &fifo_s],
        vec!["dqn", "train", "--preset", "iarc", "--steps", "10", "--out", "/dev/null"],
        vec!["dqn", "train", "--preset", "iarc", "--steps", "10", "--out", &weights_s, "--plot", "/dev/null"],
        vec!["sim", "--preset", "iarc", "--episodes", "1", "--plot", &fifo_s],
    ];
    for args in cases {
        let o = shepherd(&d, &args);
        let t = text(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {t}");
        assert!(t.contains("not a regular file") || t.contains("not a directory"), "{args:?}: {t}");
    }
    use std::os::unix::fs::FileTypeExt;
    assert!(std::fs::metadata("/dev/null").unwrap().file_type().is_char_device(), "/dev/null is still a device");
    assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo(), "the FIFO is still a FIFO");
    assert!(!weights.exists(), "no weights written when the plot directory is refused");
    // A symlink to a regular file is followed: the file it names is written, the link stays.
    let target = d.join("real.json");
    let link = d.join("link.json");
    let _ = std::fs::remove_file(&link);
    std::fs::write(&target, "old").unwrap();
    std::os::unix::fs::symlink(&target, &link).unwrap();
    let o = shepherd(&d, &["delay", "fit", "--preset", "iarc", "--flights", "10", "--out", &link.display().to_string()]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(std::fs::symlink_metadata(&link).unwrap().file_type().is_symlink());
    assert!(std::fs::read_to_string(&target).unwrap().contains("predictor"));
}

#[test]
fn a_second_sigint_ends_a_long_episode_at_once() {
    // The longest game the rules allow (a day) in progress: the first SIGINT lets it
    // finish, a second ends the command with 130 without waiting for it.
    let d = tmp("sigint2");
    let mut child = Command::new(env!("CARGO_BIN_EXE_shepherd")).args(["sim", "--policy", "idle", "--episodes", "1", "--set", "arena.duration=86400", "--set", "robots.count=255", "--set", "robots.start_radius=9"]).env("SHEPHERD_CACHE_DIR", &d).stdout(std::process::Stdio::null()).stderr(std::process::Stdio::null()).spawn().unwrap();
    std::thread::sleep(std::time::Duration::from_secs(2));
    for _ in 0..2 {
        // SAFETY: kill(2) on our own child.
        assert_eq!(unsafe { libc_kill(child.id() as i32, 2) }, 0);
        std::thread::sleep(std::time::Duration::from_millis(200));
    }
    // (The game itself takes minutes: 255 robots for 86 400 s.)
    let status = wait_with_timeout(&mut child, 20);
    assert_eq!(status.code(), Some(130));
}

#[test]
fn eval_refuses_a_game_whose_messages_do_not_decode() {
    // Ground truth and decisions recorded with other message definitions: an error naming
    // the topic, not "0 decisions" and exit 0 (hostile probe).
    let d = tmp("undecodable");
    let bag = d.join("bag");
    let _ = std::fs::remove_dir_all(&bag);
    let mut w = rosbag::BagWriter::create(&bag).unwrap();
    let qos = rosbag::OfferedQos { reliable: true, transient_local: false, depth: 10 };
    w.add_topic(rosbag::TopicInfo { name: "/sim/ground_truth".into(), type_name: "shepherd_msgs/msg/ArenaState".into(), qos }, "uint8 x\n").unwrap();
    for k in 0..5u64 {
        w.write("/sim/ground_truth", 1_000 + k * 100_000_000, 0, &[0, 1, 0, 0, 7]).unwrap();
    }
    w.finish().unwrap();
    let o = shepherd(&d, &["eval", &bag.display().to_string()]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(1), "{t}");
    assert!(t.contains("none of the 5 messages on /sim/ground_truth decodes"), "{t}");
}
