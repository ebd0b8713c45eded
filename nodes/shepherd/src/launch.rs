//! `shepherd launch FILE`: starts each node of a launch file as its own process, with its
//! parameters and remappings as `--ros-args`, forwards their logs with a name prefix, stops
//! them all cleanly (SIGINT, then SIGKILL after a grace period) at the end of the game or on
//! Ctrl-C, and reports the game's score from `/sim/score` and `/sim/ground_truth`.
//!
//! The file follows the ROS 2 YAML launch format:
//!
//! ```yaml
//! launch:
//!   - arg: {name: seed, default: "1"}
//!   - set_env: {name: ROS_AUTOMATIC_DISCOVERY_RANGE, value: LOCALHOST}
//!   - node:
//!       exec: sim_plant
//!       name: sim_plant
//!       namespace: /
//!       param:
//!         - {name: seed, value: $(var seed)}
//!         - {from: params/sim.yaml}
//!       remap:
//!         - {from: /planner/setpoint, to: /fmu/setpoint}
//! ```

use anyhow::{anyhow, bail, Context, Result};
use futures::StreamExt;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};
use tokio::io::{AsyncBufReadExt, BufReader};

use node_runtime::{convert, topics, RosNode};

/// One node to start.
#[derive(Clone, Debug, PartialEq)]
pub struct NodeSpec {
    pub exec: String,
    pub name: String,
    pub namespace: String,
    /// `--ros-args` for the child: `-p`, `--params-file`, `-r`.
    pub ros_args: Vec<String>,
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct LaunchFile {
    pub env: Vec<(String, String)>,
    pub nodes: Vec<NodeSpec>,
}

fn substitute(s: &str, vars: &BTreeMap<String, String>, dir: &Path) -> Result<String> {
    let mut out = String::new();
    let mut rest = s;
    while let Some(i) = rest.find("$(") {
        out.push_str(&rest[..i]);
        let j = rest[i..].find(')').ok_or_else(|| anyhow!("unclosed substitution in '{s}'"))? + i;
        let inner = rest[i + 2..j].trim();
        let value = match inner.split_once(char::is_whitespace) {
            Some(("var", name)) => vars.get(name.trim()).cloned().ok_or_else(|| anyhow!("unknown launch argument '{}' in '{s}'", name.trim()))?,
            Some(("env", name)) => std::env::var(name.trim()).unwrap_or_default(),
            None if inner == "dirname" => dir.display().to_string(),
            _ => bail!("unsupported substitution '$({inner})' in '{s}' (use $(var NAME), $(env NAME) or $(dirname))"),
        };
        out.push_str(&value);
        rest = &rest[j + 1..];
    }
    out.push_str(rest);
    Ok(out)
}

fn scalar(v: &serde_yaml::Value, what: &str) -> Result<String> {
    Ok(match v {
        serde_yaml::Value::String(s) => s.clone(),
        serde_yaml::Value::Bool(b) => b.to_string(),
        serde_yaml::Value::Number(n) => n.to_string(),
        other => bail!("{what} must be a scalar, got {other:?}"),
    })
}

fn field<'a>(m: &'a serde_yaml::Value, key: &str) -> Option<&'a serde_yaml::Value> {
    m.get(key)
}

/// Flattens `{name: a, value: {b: 1}}` into `a.b := 1`.
fn param_values(prefix: &str, v: &serde_yaml::Value, out: &mut Vec<(String, String)>, sub: &dyn Fn(&str) -> Result<String>) -> Result<()> {
    match v {
        serde_yaml::Value::Mapping(m) => {
            for (k, v) in m {
                let k = k.as_str().ok_or_else(|| anyhow!("parameter names must be strings under '{prefix}'"))?;
                param_values(&format!("{prefix}.{k}"), v, out, sub)?;
            }
        }
        serde_yaml::Value::Sequence(items) => {
            let parts: Result<Vec<String>> = items.iter().map(|i| scalar(i, prefix).and_then(|s| sub(&s))).collect();
            out.push((prefix.to_string(), format!("[{}]", parts?.join(", "))));
        }
        other => out.push((prefix.to_string(), sub(&scalar(other, prefix)?)?)),
    }
    Ok(())
}

impl LaunchFile {
    /// Parses a launch file; `overrides` set launch arguments (`name:=value`).
    pub fn parse(text: &str, path: &Path, overrides: &[(String, String)]) -> Result<LaunchFile> {
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("."));
        let doc: serde_yaml::Value = serde_yaml::from_str(text).with_context(|| format!("{} is not YAML", path.display()))?;
        let items = doc.get("launch").and_then(|l| l.as_sequence()).ok_or_else(|| anyhow!("{}: expected a top-level 'launch:' list", path.display()))?;
        let mut vars = BTreeMap::new();
        let mut out = LaunchFile::default();
        for (name, value) in overrides {
            vars.insert(name.clone(), value.clone());
        }
        for (k, item) in items.iter().enumerate() {
            let at = format!("{}: launch[{k}]", path.display());
            if let Some(a) = item.get("arg") {
                let name = scalar(field(a, "name").ok_or_else(|| anyhow!("{at}: arg needs a name"))?, "arg name")?;
                if !vars.contains_key(&name) {
                    let d = field(a, "default").ok_or_else(|| anyhow!("{at}: launch argument '{name}' has no default and was not given (--arg {name}:=VALUE)"))?;
                    vars.insert(name, scalar(d, "default")?);
                }
            } else if let Some(e) = item.get("set_env") {
                let sub = |s: &str| substitute(s, &vars, &dir);
                let name = scalar(field(e, "name").ok_or_else(|| anyhow!("{at}: set_env needs a name"))?, "name")?;
                let value = sub(&scalar(field(e, "value").ok_or_else(|| anyhow!("{at}: set_env needs a value"))?, "value")?)?;
                out.env.push((name, value));
            } else if let Some(n) = item.get("node") {
                let sub = |s: &str| substitute(s, &vars, &dir);
                let exec = sub(&scalar(field(n, "exec").ok_or_else(|| anyhow!("{at}: node needs 'exec'"))?, "exec")?)?;
                let name = match field(n, "name") {
                    Some(v) => sub(&scalar(v, "name")?)?,
                    None => exec.clone(),
                };
                let namespace = match field(n, "namespace") {
                    Some(v) => sub(&scalar(v, "namespace")?)?,
                    None => "/".into(),
                };
                let mut ros_args = vec!["--ros-args".to_string(), "-r".into(), format!("__node:={name}")];
                if namespace != "/" && !namespace.is_empty() {
                    ros_args.extend(["-r".into(), format!("__ns:={namespace}")]);
                }
                for (j, p) in field(n, "param").and_then(|p| p.as_sequence()).into_iter().flatten().enumerate() {
                    if let Some(from) = field(p, "from") {
                        let f = sub(&scalar(from, "from")?)?;
                        let f = if Path::new(&f).is_absolute() { PathBuf::from(f) } else { dir.join(f) };
                        if !f.exists() {
                            bail!("{at}: node '{name}' param[{j}]: parameter file {} does not exist", f.display());
                        }
                        ros_args.extend(["--params-file".into(), f.display().to_string()]);
                    } else {
                        let pname = scalar(field(p, "name").ok_or_else(|| anyhow!("{at}: node '{name}' param[{j}] needs 'name' or 'from'"))?, "param name")?;
                        let value = field(p, "value").ok_or_else(|| anyhow!("{at}: node '{name}' param '{pname}' has no value"))?;
                        let mut flat = Vec::new();
                        param_values(&pname, value, &mut flat, &sub)?;
                        for (k, v) in flat {
                            ros_args.extend(["-p".into(), format!("{k}:={v}")]);
                        }
                    }
                }
                for r in field(n, "remap").and_then(|p| p.as_sequence()).into_iter().flatten() {
                    let from = sub(&scalar(field(r, "from").ok_or_else(|| anyhow!("{at}: remap needs 'from'"))?, "from")?)?;
                    let to = sub(&scalar(field(r, "to").ok_or_else(|| anyhow!("{at}: remap needs 'to'"))?, "to")?)?;
                    ros_args.extend(["-r".into(), format!("{from}:={to}")]);
                }
                out.nodes.push(NodeSpec { exec, name, namespace, ros_args });
            } else {
                bail!("{at}: unknown entry (expected arg, set_env or node)");
            }
        }
        if out.nodes.is_empty() {
            bail!("{}: no nodes to launch", path.display());
        }
        Ok(out)
    }
}

/// Where node executables are: beside this binary, else on PATH.
fn resolve_exec(exec: &str) -> PathBuf {
    if exec.contains('/') {
        return PathBuf::from(exec);
    }
    if let Ok(me) = std::env::current_exe() {
        if let Some(dir) = me.parent() {
            let cand = dir.join(exec);
            if cand.exists() {
                return cand;
            }
        }
    }
    PathBuf::from(exec)
}

/// The game as the launcher saw it end.
#[derive(Clone, Debug, Serialize)]
pub struct LaunchOutcome {
    pub herded: u8,
    pub driven_distance_m: f64,
    pub lost: u8,
    pub stalled: u8,
    pub collisions: u32,
    pub finished: bool,
    pub sim_time_s: f64,
    pub wall_s: f64,
    pub times_real_time: f64,
    /// Final true state of every robot: x, y, heading, status code (as `shepherd sim --json`).
    pub final_robots: Vec<[f64; 4]>,
    /// Nodes that exited on their own or failed to stop, with their exit status.
    pub failed_nodes: Vec<String>,
    /// Peak resident memory of each node (VmHWM), KiB, read just before stopping it.
    pub peak_rss_kib: BTreeMap<String, u64>,
    /// The bag the game was recorded into.
    pub bag: Option<String>,
    pub interrupted: bool,
}

fn send_signal(child: &tokio::process::Child, sig: i32) {
    if let Some(pid) = child.id() {
        // SAFETY: kill(2) on a child's pid has no memory-safety preconditions.
        unsafe {
            libc::kill(pid as i32, sig);
        }
    }
}

/// The bag recorder's node entry: it starts first and stops last.
pub fn recorder(bag: &Path) -> NodeSpec {
    NodeSpec {
        exec: "bag_recorder".into(),
        name: "bag_recorder".into(),
        namespace: "/".into(),
        ros_args: vec!["--ros-args".into(), "-r".into(), "__node:=bag_recorder".into(), "-p".into(), format!("output:={}", bag.display())],
    }
}

/// Runs the launch file until the game ends, Ctrl-C, or `timeout`; records the game into
/// `bag` when given.
pub async fn run(file: &LaunchFile, timeout: Option<Duration>, quiet_nodes: bool, bag: Option<&Path>) -> Result<LaunchOutcome> {
    let mut file = file.clone();
    if let Some(b) = bag {
        file.nodes.insert(0, recorder(b));
    }
    let file = &file;
    for (k, v) in &file.env {
        std::env::set_var(k, v);
    }
    let mut ros = RosNode::plain("shepherd_launch")?;
    let score_sub = ros.subscription(&topics::SCORE)?;
    let truth_sub = ros.subscription(&topics::GROUND_TRUTH)?;
    let start = Instant::now();
    let mut children = Vec::new();
    for (k, n) in file.nodes.iter().enumerate() {
        if k == 1 && bag.is_some() {
            // Let the recorder come up before the game starts.
            tokio::time::sleep(Duration::from_millis(300)).await;
        }
        let path = resolve_exec(&n.exec);
        let mut cmd = tokio::process::Command::new(&path);
        cmd.args(&n.ros_args).stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped()).kill_on_drop(true);
        let mut child = cmd.spawn().with_context(|| format!("cannot start node '{}' ({})", n.name, path.display()))?;
        for (stream, is_err) in [(child.stdout.take().map(|s| Box::new(s) as Box<dyn tokio::io::AsyncRead + Unpin + Send>), false), (child.stderr.take().map(|s| Box::new(s) as Box<dyn tokio::io::AsyncRead + Unpin + Send>), true)] {
            if let Some(s) = stream {
                let name = n.name.clone();
                tokio::spawn(async move {
                    let mut lines = BufReader::new(s).lines();
                    while let Ok(Some(l)) = lines.next_line().await {
                        if quiet_nodes && !(l.contains("[ERROR]") || l.contains("[WARN]")) {
                            continue;
                        }
                        if is_err {
                            eprintln!("[{name}] {l}");
                        } else {
                            println!("[{name}] {l}");
                        }
                    }
                });
            }
        }
        children.push((n.name.clone(), child));
    }
    let mut scores = std::pin::pin!(score_sub.async_stream());
    let mut truths = std::pin::pin!(truth_sub.async_stream());
    let mut last_score = None;
    let mut last_truth = None;
    let mut failed = Vec::new();
    let mut interrupted = false;
    let deadline = timeout.map(|t| start + t);
    let ctrl_c = tokio::signal::ctrl_c();
    tokio::pin!(ctrl_c);
    let mut poll = tokio::time::interval(Duration::from_millis(100));
    'run: loop {
        tokio::select! {
            _ = &mut ctrl_c => { interrupted = true; break 'run; }
            m = scores.next() => if let Some(Ok((m, _))) = m {
                let finished = m.finished;
                last_score = Some(m);
                if finished { break 'run; }
            },
            m = truths.next() => if let Some(Ok((m, _))) = m { last_truth = Some(m); },
            _ = poll.tick() => {
                for (name, child) in children.iter_mut() {
                    if let Ok(Some(status)) = child.try_wait() {
                        failed.push(format!("{name} exited early ({status})"));
                    }
                }
                if !failed.is_empty() { break 'run; }
                if deadline.is_some_and(|d| Instant::now() > d) {
                    failed.push("timeout: the game did not end in time".into());
                    break 'run;
                }
            }
        }
    }
    // Give the final ground truth a moment to arrive after the final score.
    let settle = Instant::now() + Duration::from_millis(300);
    while Instant::now() < settle {
        tokio::select! {
            m = truths.next() => if let Some(Ok((m, _))) = m { last_truth = Some(m); },
            _ = tokio::time::sleep_until(settle.into()) => break,
        }
    }
    let wall = start.elapsed().as_secs_f64();
    let mut peak_rss_kib = BTreeMap::new();
    for (name, child) in &children {
        if let Some(kib) = child.id().and_then(peak_rss) {
            peak_rss_kib.insert(name.clone(), kib);
        }
    }
    // The nodes first, then the recorder (first in the list) so it stores their last words.
    let first_node = usize::from(bag.is_some());
    for (_, child) in &children[first_node..] {
        send_signal(child, libc::SIGINT);
    }
    let mut stopped = Vec::new();
    for (name, child) in children.iter_mut().skip(first_node) {
        stopped.push(stop(name, child, Duration::from_secs(5)).await);
    }
    if bag.is_some() {
        tokio::time::sleep(Duration::from_millis(300)).await;
        let (name, child) = &mut children[0];
        send_signal(child, libc::SIGINT);
        stopped.push(stop(name, child, Duration::from_secs(20)).await);
        if let Some(b) = bag {
            if let Err(e) = save_launch(b, file) {
                stopped.push(Some(format!("bag {}: {e:#}", b.display())));
            }
        }
    }
    failed.extend(stopped.into_iter().flatten());
    failed.dedup();
    let score = last_score.ok_or_else(|| anyhow!("no score was received from the plant (is sim_plant in the launch file?); {}", failed.join("; ")))?;
    let sim_time = convert::seconds(&score.header.stamp);
    let final_robots = last_truth
        .map(|t| t.robots.iter().map(|r| [r.x, r.y, r.heading, f64::from(r.status)]).collect())
        .unwrap_or_default();
    Ok(LaunchOutcome {
        herded: score.herded,
        driven_distance_m: score.driven_distance,
        lost: score.lost,
        stalled: score.stalled,
        collisions: score.collisions,
        finished: score.finished,
        sim_time_s: sim_time,
        wall_s: wall,
        times_real_time: sim_time / wall,
        final_robots,
        failed_nodes: failed,
        peak_rss_kib,
        bag: bag.map(|b| b.display().to_string()),
        interrupted,
    })
}

/// Waits for a child told to stop; what went wrong, if anything.
async fn stop(name: &str, child: &mut tokio::process::Child, grace: Duration) -> Option<String> {
    match tokio::time::timeout(grace, child.wait()).await {
        Ok(Ok(s)) if s.success() || s.code().is_none() => None,
        Ok(Ok(s)) => Some(format!("{name} stopped with {s}")),
        Ok(Err(e)) => Some(format!("{name}: {e}")),
        Err(_) => {
            let _ = child.start_kill();
            Some(format!("{name} did not stop within {:.0} s of SIGINT and was killed", grace.as_secs_f64()))
        }
    }
}

/// VmHWM of a process, KiB (Linux).
fn peak_rss(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status.lines().find_map(|l| l.strip_prefix("VmHWM:")).and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_args_params_and_remaps() {
        let dir = std::env::temp_dir().join(format!("launch-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("p.yaml"), "/**:\n  ros__parameters:\n    preset: iarc\n").unwrap();
        let text = "launch:\n  - arg: {name: seed, default: '3'}\n  - set_env: {name: ROS_AUTOMATIC_DISCOVERY_RANGE, value: LOCALHOST}\n  - node:\n      exec: sim_plant\n      name: plant\n      namespace: /team\n      param:\n        - {name: seed, value: $(var seed)}\n        - {name: sensor, value: {rate_hz: 5, sigma_pos: 0.1}}\n        - {from: p.yaml}\n      remap:\n        - {from: /planner/setpoint, to: /px4/setpoint}\n";
        let f = LaunchFile::parse(text, &dir.join("x.yaml"), &[("seed".into(), "9".into())]).unwrap();
        assert_eq!(f.env, vec![("ROS_AUTOMATIC_DISCOVERY_RANGE".to_string(), "LOCALHOST".to_string())]);
        let a = &f.nodes[0].ros_args;
        let joined = a.join(" ");
        assert!(joined.contains("-r __node:=plant -r __ns:=/team"), "{joined}");
        assert!(joined.contains("-p seed:=9"), "{joined}");
        assert!(joined.contains("-p sensor.rate_hz:=5 -p sensor.sigma_pos:=0.1"), "{joined}");
        assert!(joined.contains(&format!("--params-file {}", dir.join("p.yaml").display())), "{joined}");
        assert!(joined.contains("-r /planner/setpoint:=/px4/setpoint"), "{joined}");
        let bad = LaunchFile::parse("launch:\n  - node: {exec: x, param: [{from: missing.yaml}]}\n", &dir.join("y.yaml"), &[]).unwrap_err().to_string();
        assert!(bad.contains("missing.yaml does not exist"), "{bad}");
        let bad = LaunchFile::parse("launch:\n  - node: {exec: x, param: [{name: a, value: $(var nope)}]}\n", &dir.join("y.yaml"), &[]).unwrap_err().to_string();
        assert!(bad.contains("unknown launch argument 'nope'"), "{bad}");
        std::fs::remove_dir_all(&dir).ok();
    }
}

/// What a bag keeps of the launch that recorded it (`launch.json` in the bag directory):
/// each node's executable, name, namespace and `--ros-args`, with its parameter files copied
/// into the bag (`params/`), so the nodes' parameters can be resolved again offline.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct SavedLaunch {
    pub nodes: Vec<SavedNode>,
}

#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct SavedNode {
    pub exec: String,
    pub name: String,
    pub namespace: String,
    pub ros_args: Vec<String>,
}

pub const SAVED_LAUNCH: &str = "launch.json";

/// Writes `launch.json` (and copies of the parameter files) into the bag directory.
pub fn save_launch(bag: &Path, file: &LaunchFile) -> Result<()> {
    let params_dir = bag.join("params");
    let mut nodes = Vec::new();
    let mut copied = 0;
    for n in &file.nodes {
        let mut args = Vec::new();
        let mut it = n.ros_args.iter();
        while let Some(a) = it.next() {
            args.push(a.clone());
            if a == "--params-file" {
                let Some(src) = it.next() else { break };
                std::fs::create_dir_all(&params_dir).with_context(|| format!("cannot create {}", params_dir.display()))?;
                let base = Path::new(src).file_name().and_then(|s| s.to_str()).unwrap_or("params.yaml");
                let rel = format!("params/{copied}_{base}");
                std::fs::copy(src, bag.join(&rel)).with_context(|| format!("cannot copy parameter file {src} into the bag"))?;
                copied += 1;
                args.push(rel);
            }
        }
        nodes.push(SavedNode { exec: n.exec.clone(), name: n.name.clone(), namespace: n.namespace.clone(), ros_args: args });
    }
    let path = bag.join(SAVED_LAUNCH);
    std::fs::write(&path, serde_json::to_string_pretty(&SavedLaunch { nodes })?).with_context(|| format!("cannot write {}", path.display()))
}

impl SavedLaunch {
    pub fn load(bag: &Path) -> Result<Option<SavedLaunch>> {
        let path = bag.join(SAVED_LAUNCH);
        if !path.exists() {
            return Ok(None);
        }
        let text = std::fs::read_to_string(&path).with_context(|| format!("cannot read {}", path.display()))?;
        Ok(Some(serde_json::from_str(&text).with_context(|| format!("{}: not a saved launch", path.display()))?))
    }

    /// The parameters of the node running `exec`, as that node resolved them at start
    /// (parameter files taken from the bag's copies).
    pub fn parameters<P: node_runtime::NodeParameters>(&self, bag: &Path, exec: &str) -> Result<Option<P>> {
        let Some(n) = self.nodes.iter().find(|n| n.exec == exec) else { return Ok(None) };
        let mut args = Vec::new();
        let mut it = n.ros_args.iter();
        while let Some(a) = it.next() {
            args.push(a.clone());
            if a == "--params-file" {
                if let Some(p) = it.next() {
                    args.push(bag.join(p).display().to_string());
                }
            }
        }
        let ros = node_runtime::RosArgs::parse(args, &n.name).map_err(|e| anyhow!("{exec} in {}: {e}", bag.join(SAVED_LAUNCH).display()))?;
        let name = ros.node_name.clone().unwrap_or_else(|| n.name.clone());
        let ns = ros.namespace.clone().unwrap_or_else(|| n.namespace.clone());
        let p = node_runtime::params::resolve::<P>(&name, &node_runtime::args::qualify(&name, &ns), &ros).map_err(|e| anyhow!("{exec} in {}: {e}", bag.join(SAVED_LAUNCH).display()))?;
        Ok(Some(p))
    }
}
