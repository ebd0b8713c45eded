//! The process supervisor: starts each node as a child process (with its launch-file
//! environment), forwards its output with a name prefix, notices a node that exits on its
//! own (and restarts it after `respawn_delay` when it is to respawn, as launch_ros does),
//! reads each node's peak memory, and stops nodes cleanly (SIGINT, then SIGKILL after a
//! grace period).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::Stdio;
use std::time::{Duration, Instant};

use tokio::io::{AsyncBufReadExt, AsyncRead, BufReader};

use crate::plan::NodeSpec;

#[derive(Debug, thiserror::Error)]
#[error("cannot start node '{name}' ({}): {source}", exec.display())]
pub struct StartError {
    pub name: String,
    pub exec: PathBuf,
    pub source: std::io::Error,
}

struct Running {
    /// The node's label: its name, under its namespace when it has one (`uav1/sim_plant`).
    name: String,
    spec: NodeSpec,
    child: tokio::process::Child,
    /// Told to stop (or seen to exit): no longer watched.
    stopping: bool,
    /// Exited, to be started again at this time (respawn).
    restart_at: Option<Instant>,
    /// How often it was started again.
    respawns: u32,
}

/// A node's label: `name` in the root namespace, else `ns/name` without the leading slash.
pub fn label(spec: &NodeSpec) -> String {
    let ns = spec.namespace.trim_matches('/');
    if ns.is_empty() {
        spec.name.clone()
    } else {
        format!("{ns}/{}", spec.name)
    }
}

/// A node that exited on its own: its label, the executable, and how it ended.
#[derive(Debug)]
pub struct Exited {
    pub name: String,
    pub exec: String,
    pub namespace: String,
    pub status: std::process::ExitStatus,
}

/// The node processes of a launch.
pub struct ProcessSupervisor {
    children: Vec<Running>,
    /// Forward only warnings and errors.
    quiet: bool,
}

/// Where node executables are: beside this binary, else on PATH.
fn resolve_exec(exec: &str) -> PathBuf {
    if exec.contains('/') {
        return PathBuf::from(exec);
    }
    if let Some(dir) = std::env::current_exe().ok().and_then(|me| me.parent().map(PathBuf::from)) {
        let cand = dir.join(exec);
        if cand.exists() {
            return cand;
        }
    }
    PathBuf::from(exec)
}

fn forward(name: String, stream: impl AsyncRead + Unpin + Send + 'static, to_stderr: bool, quiet: bool) {
    tokio::spawn(async move {
        let mut lines = BufReader::new(stream).lines();
        while let Ok(Some(l)) = lines.next_line().await {
            if quiet && !(l.contains("[ERROR]") || l.contains("[WARN]")) {
                continue;
            }
            if to_stderr {
                eprintln!("[{name}] {l}");
            } else {
                println!("[{name}] {l}");
            }
        }
    });
}

fn signal(child: &tokio::process::Child, sig: i32) {
    if let Some(pid) = child.id() {
        // SAFETY: kill(2) on a child's pid has no memory-safety preconditions.
        unsafe {
            libc::kill(pid as i32, sig);
        }
    }
}

/// VmHWM of a process, KiB (Linux).
fn peak_rss(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status.lines().find_map(|l| l.strip_prefix("VmHWM:")).and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
}

impl ProcessSupervisor {
    pub fn new(quiet: bool) -> ProcessSupervisor {
        ProcessSupervisor { children: Vec::new(), quiet }
    }

    pub fn start(&mut self, n: &NodeSpec) -> Result<(), StartError> {
        let child = self.spawn(n)?;
        self.children.push(Running { name: label(n), spec: n.clone(), child, stopping: false, restart_at: None, respawns: 0 });
        Ok(())
    }

    fn spawn(&self, n: &NodeSpec) -> Result<tokio::process::Child, StartError> {
        let name = label(n);
        let path = resolve_exec(&n.exec);
        let mut cmd = tokio::process::Command::new(&path);
        cmd.args(n.command_line()).envs(n.env.iter().cloned()).stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped()).kill_on_drop(true);
        // A node dies with the launcher, even when the launcher is killed outright: the
        // kernel sends it SIGTERM when the thread that started it (this one) ends.
        let launcher = std::process::id() as libc::pid_t;
        // SAFETY: prctl, getppid and raise are async-signal-safe, as pre_exec requires.
        unsafe {
            cmd.pre_exec(move || {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
                if libc::getppid() != launcher {
                    // The launcher was gone before the signal was armed.
                    libc::raise(libc::SIGTERM);
                }
                Ok(())
            });
        }
        let mut child = cmd.spawn().map_err(|source| StartError { name: name.clone(), exec: path, source })?;
        if let Some(s) = child.stdout.take() {
            forward(name.clone(), s, false, self.quiet);
        }
        if let Some(s) = child.stderr.take() {
            forward(name, s, true, self.quiet);
        }
        Ok(child)
    }

    /// Nodes that exited on their own since the last look and are not to respawn; a node
    /// that is to respawn is started again once its delay has passed.
    pub fn exited(&mut self) -> Vec<Exited> {
        let mut out = Vec::new();
        let now = Instant::now();
        for k in 0..self.children.len() {
            let r = &mut self.children[k];
            if r.stopping {
                continue;
            }
            if let Some(at) = r.restart_at {
                if now >= at {
                    r.restart_at = None;
                    let spec = r.spec.clone();
                    match self.spawn(&spec) {
                        Ok(child) => {
                            let r = &mut self.children[k];
                            r.child = child;
                            r.respawns += 1;
                            eprintln!("[shepherd launch] {} respawned ({} so far)", r.name, r.respawns);
                        }
                        Err(e) => {
                            eprintln!("[shepherd launch] {e}; trying again in 1 s");
                            self.children[k].restart_at = Some(now + Duration::from_secs(1));
                        }
                    }
                }
                continue;
            }
            if let Ok(Some(status)) = r.child.try_wait() {
                match r.spec.respawn_delay_s {
                    Some(d) => {
                        eprintln!("[shepherd launch] {} exited ({status}); respawning in {d} s", r.name);
                        r.restart_at = Some(now + Duration::from_secs_f64(d));
                    }
                    None => {
                        r.stopping = true;
                        out.push(Exited { name: r.name.clone(), exec: r.spec.exec.clone(), namespace: r.spec.namespace.clone(), status });
                    }
                }
            }
        }
        out
    }

    /// How often each node was respawned.
    pub fn respawns(&self) -> BTreeMap<String, u32> {
        self.children.iter().filter(|r| r.respawns > 0).map(|r| (r.name.clone(), r.respawns)).collect()
    }

    /// Peak resident memory of each running node, KiB.
    pub fn peak_rss_kib(&self) -> BTreeMap<String, u64> {
        self.children.iter().filter(|r| r.restart_at.is_none()).filter_map(|r| Some((r.name.clone(), r.child.id().and_then(peak_rss)?))).collect()
    }

    /// Stops the nodes `which` selects: SIGINT to all of them, then waits for each up to
    /// `grace` (and kills it after). Returns what went wrong.
    pub async fn stop(&mut self, which: impl Fn(&str) -> bool, grace: Duration) -> Vec<String> {
        let chosen: Vec<usize> = (0..self.children.len()).filter(|&k| which(&self.children[k].name)).collect();
        for &k in &chosen {
            self.children[k].stopping = true;
            self.children[k].restart_at = None;
            signal(&self.children[k].child, libc::SIGINT);
        }
        let mut failures = Vec::new();
        for k in chosen {
            let r = &mut self.children[k];
            match tokio::time::timeout(grace, r.child.wait()).await {
                Ok(Ok(s)) if s.success() || s.code().is_none() => {}
                Ok(Ok(s)) => failures.push(format!("{} stopped with {s}", r.name)),
                Ok(Err(e)) => failures.push(format!("{}: {e}", r.name)),
                Err(_) => {
                    let _ = r.child.start_kill();
                    failures.push(format!("{} did not stop within {:.0} s of SIGINT and was killed", r.name, grace.as_secs_f64()));
                }
            }
        }
        failures
    }
}
