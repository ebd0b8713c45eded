//! The process supervisor: starts each node as a child process, forwards its output with a
//! name prefix, notices a node that exits on its own, reads each node's peak memory, and
//! stops nodes cleanly (SIGINT, then SIGKILL after a grace period).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::Stdio;
use std::time::Duration;

use tokio::io::{AsyncBufReadExt, AsyncRead, BufReader};

use super::plan::NodeSpec;

#[derive(Debug, thiserror::Error)]
#[error("cannot start node '{name}' ({}): {source}", exec.display())]
pub struct StartError {
    pub name: String,
    pub exec: PathBuf,
    pub source: std::io::Error,
}

struct Running {
    name: String,
    child: tokio::process::Child,
    /// Told to stop (or seen to exit): no longer watched.
    stopping: bool,
}

/// The node processes of a launch.
pub struct Supervisor {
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

impl Supervisor {
    pub fn new(quiet: bool) -> Supervisor {
        Supervisor { children: Vec::new(), quiet }
    }

    pub fn start(&mut self, n: &NodeSpec) -> Result<(), StartError> {
        let path = resolve_exec(&n.exec);
        let mut cmd = tokio::process::Command::new(&path);
        cmd.args(&n.ros_args).stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped()).kill_on_drop(true);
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
        let mut child = cmd.spawn().map_err(|source| StartError { name: n.name.clone(), exec: path, source })?;
        if let Some(s) = child.stdout.take() {
            forward(n.name.clone(), s, false, self.quiet);
        }
        if let Some(s) = child.stderr.take() {
            forward(n.name.clone(), s, true, self.quiet);
        }
        self.children.push(Running { name: n.name.clone(), child, stopping: false });
        Ok(())
    }

    /// Nodes that exited on their own since the last look: "NAME exited early (STATUS)".
    pub fn exited(&mut self) -> Vec<String> {
        let mut out = Vec::new();
        for r in self.children.iter_mut().filter(|r| !r.stopping) {
            if let Ok(Some(status)) = r.child.try_wait() {
                r.stopping = true;
                out.push(format!("{} exited early ({status})", r.name));
            }
        }
        out
    }

    /// Peak resident memory of each running node, KiB.
    pub fn peak_rss_kib(&self) -> BTreeMap<String, u64> {
        self.children.iter().filter_map(|r| Some((r.name.clone(), r.child.id().and_then(peak_rss)?))).collect()
    }

    /// Stops the nodes `which` selects: SIGINT to all of them, then waits for each up to
    /// `grace` (and kills it after). Returns what went wrong.
    pub async fn stop(&mut self, which: impl Fn(&str) -> bool, grace: Duration) -> Vec<String> {
        let chosen: Vec<usize> = (0..self.children.len()).filter(|&k| which(&self.children[k].name)).collect();
        for &k in &chosen {
            self.children[k].stopping = true;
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
