//! The `shepherd` command as a user runs it.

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
    let o = shepherd(&d, &["sim", "--policy", "dqn"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).contains("unknown policy 'dqn'"));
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
    let png = std::fs::read(d.join("pics/paper-rollout-seed1.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let svg = std::fs::read_to_string(d.join("pics/paper-rollout-seed1.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.contains("polyline"));
}
