//! The process supervisor: starts each node as a child process (with its launch-file
//! environment), routes its output as its `output:` says (screen, launch log, own log files),
//! notices a node that exits on its own and reports it as launch does ("process has finished
//! cleanly" / "process has died"), restarts it after `respawn_delay` when it is to respawn
//! (at most `respawn_max_retries` times), says whether its exit ends the launch
//! (`on_exit: shutdown`), reads each node's peak memory, and stops nodes as launch's
//! ExecuteLocal does: SIGINT, SIGTERM after `sigterm_timeout`, SIGKILL after `sigkill_timeout`
//! more (launch/actions/execute_local.py, `_shutdown_process`, `__get_shutdown_timer_actions`).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::Stdio;
use std::time::{Duration, Instant};

use tokio::io::{AsyncBufReadExt, AsyncRead, BufReader};

use crate::output::{self, LaunchLog, Output, Stream};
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
    /// launch's name for the process, `<executable>-<N>` (its log files are named after it).
    process: String,
    spec: NodeSpec,
    child: tokio::process::Child,
    /// Told to stop (or seen to exit): no longer watched.
    stopping: bool,
    /// Exited, to be started again at this time (respawn).
    restart_at: Option<Instant>,
    /// How often it was started again.
    respawns: u32,
    /// When it was last started, and how many of its runs in a row were short (under
    /// `STEADY_RUN`): the respawn back-off.
    started_at: Instant,
    quick_exits: u32,
}

/// A run at least this long counts as steady: the respawn back-off starts over.
pub const STEADY_RUN: Duration = Duration::from_secs(10);
/// The longest wait between restarts of a node that keeps failing at once.
pub const MAX_BACKOFF_S: f64 = 30.0;

/// How long to wait before starting again a node that exited after `quick_exits` short
/// runs in a row: its own `respawn_delay`, but at least 0.25 s doubled per short run
/// before this one (0.25, 0.5, 1, ...), at most `MAX_BACKOFF_S` more than asked for. A
/// node that fails at once is so restarted a few times, then every 30 s, never in a
/// tight loop; one that ran steadily is restarted after its own delay.
pub fn respawn_wait_s(respawn_delay_s: f64, quick_exits: u32) -> f64 {
    if quick_exits == 0 {
        return respawn_delay_s;
    }
    let backoff = (0.25 * 2f64.powi(quick_exits.min(16) as i32 - 1)).min(MAX_BACKOFF_S);
    respawn_delay_s.max(backoff)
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

/// A node that exited on its own and will not be started again: its label, the
/// executable, and how it ended.
#[derive(Debug)]
pub struct Exited {
    pub name: String,
    pub exec: String,
    pub namespace: String,
    pub status: std::process::ExitStatus,
    /// Its exit ends the launch (`on_exit: shutdown`).
    pub shutdown: bool,
}

/// The node processes of a launch.
pub struct ProcessSupervisor {
    children: Vec<Running>,
    /// Forward only warnings and errors to the screen.
    quiet: bool,
    log: LaunchLog,
    /// Processes started so far (launch numbers its processes `<executable>-<N>`).
    started: usize,
}

/// Where node executables are: `pkg`'s lib directory, else beside this binary, else on PATH.
fn resolve_exec(spec: &NodeSpec) -> PathBuf {
    if let Some(p) = &spec.path {
        return p.clone();
    }
    let exec = &spec.exec;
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

/// Copies one output stream of a node line by line where its `output` sends it.
fn forward(name: String, process: String, stream: impl AsyncRead + Unpin + Send + 'static, which: Stream, output: Output, quiet: bool, log: LaunchLog) {
    let files = output::log_files(output, &process, which);
    let screen = output.to_screen(which);
    tokio::spawn(async move {
        let mut lines = BufReader::new(stream).lines();
        while let Ok(Some(l)) = lines.next_line().await {
            let line = format!("[{name}] {l}");
            for f in &files {
                log.write(f, &line);
            }
            if !screen || (quiet && !(l.contains("[ERROR]") || l.contains("[WARN]"))) {
                continue;
            }
            match which {
                Stream::Stdout => println!("{line}"),
                Stream::Stderr => eprintln!("{line}"),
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

/// What a process holds at one moment (Linux `/proc`): for a soak's flat-memory and
/// no-leak checks.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Resources {
    /// Resident memory (VmRSS), KiB.
    pub rss_kib: u64,
    /// Open file descriptors, of which sockets.
    pub fds: u64,
    pub sockets: u64,
    pub threads: u64,
}

/// The resources of process `pid` now; none once it is gone.
pub fn resources_of(pid: u32) -> Option<Resources> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let field = |k: &str| status.lines().find_map(|l| l.strip_prefix(k)).and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok());
    let (mut fds, mut sockets) = (0, 0);
    for e in std::fs::read_dir(format!("/proc/{pid}/fd")).ok()?.flatten() {
        fds += 1;
        if std::fs::read_link(e.path()).is_ok_and(|t| t.to_string_lossy().starts_with("socket:")) {
            sockets += 1;
        }
    }
    Some(Resources { rss_kib: field("VmRSS:")?, fds, sockets, threads: field("Threads:")? })
}

/// VmHWM of a process, KiB (Linux).
fn peak_rss(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status.lines().find_map(|l| l.strip_prefix("VmHWM:")).and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
}

/// How an exit reads in launch's log (ExecuteLocal.__execute_process).
fn exit_report(r: &Running, pid: Option<u32>, status: std::process::ExitStatus) -> String {
    let pid = pid.map_or_else(|| "?".to_string(), |p| p.to_string());
    if status.success() {
        return format!("[{}] process has finished cleanly [pid {pid}]", r.name);
    }
    // As asyncio reports it: a process killed by signal N exits with -N.
    let code = status.code().map_or_else(|| std::os::unix::process::ExitStatusExt::signal(&status).map_or_else(|| "?".to_string(), |s| format!("-{s}")), |c| c.to_string());
    let cmd: Vec<String> = std::iter::once(resolve_exec(&r.spec).display().to_string()).chain(r.spec.command_line()).collect();
    format!("[{}] process has died [pid {pid}, exit code {code}, cmd '{}'].", r.name, cmd.join(" "))
}

impl ProcessSupervisor {
    /// Node output that goes to a log goes under launch's log directory (`output::log_base`).
    pub fn new(quiet: bool) -> ProcessSupervisor {
        ProcessSupervisor::with_log(quiet, LaunchLog::new(output::log_base()))
    }

    pub fn with_log(quiet: bool, log: LaunchLog) -> ProcessSupervisor {
        ProcessSupervisor { children: Vec::new(), quiet, log, started: 0 }
    }

    /// The launch's log directory, once a node's output was written there.
    pub fn log_dir(&self) -> Option<PathBuf> {
        self.log.dir()
    }

    pub fn start(&mut self, n: &NodeSpec) -> Result<(), StartError> {
        self.started += 1;
        let base = resolve_exec(n).file_name().map_or_else(|| n.exec.clone(), |f| f.to_string_lossy().into_owned());
        let process = format!("{base}-{}", self.started);
        let child = self.spawn(n, &process)?;
        self.children.push(Running { name: label(n), process, spec: n.clone(), child, stopping: false, restart_at: None, respawns: 0, started_at: Instant::now(), quick_exits: 0 });
        Ok(())
    }

    fn spawn(&self, n: &NodeSpec, process: &str) -> Result<tokio::process::Child, StartError> {
        let name = label(n);
        let path = resolve_exec(n);
        let mut cmd = tokio::process::Command::new(&path);
        cmd.args(n.command_line()).envs(n.env.iter().cloned()).stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped()).kill_on_drop(true);
        // A node dies with the launcher, even when the launcher is killed outright: the
        // kernel sends it SIGTERM when the thread that started it (this one) ends.
        let launcher = std::process::id() as libc::pid_t;
        // SAFETY: prctl, getppid, signal and raise are async-signal-safe, as pre_exec requires.
        unsafe {
            cmd.pre_exec(move || {
                // The shutdown sequence starts with SIGINT: a node must be able to hear it even
                // when the launcher itself was started with SIGINT ignored (in the background
                // of a non-interactive shell, or under nohup), which a child would inherit and
                // a shell child could then not even trap.
                libc::signal(libc::SIGINT, libc::SIG_DFL);
                libc::signal(libc::SIGTERM, libc::SIG_DFL);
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
            forward(name.clone(), process.to_string(), s, Stream::Stdout, n.output, self.quiet, self.log.clone());
        }
        if let Some(s) = child.stderr.take() {
            forward(name, process.to_string(), s, Stream::Stderr, n.output, self.quiet, self.log.clone());
        }
        Ok(child)
    }

    /// Nodes that exited on their own since the last look and will not be started again;
    /// each exit is reported as launch reports it. A node that is to respawn (and has
    /// retries left, and whose exit does not end the launch) is started again once its
    /// delay has passed.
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
                    let (spec, process) = (r.spec.clone(), r.process.clone());
                    match self.spawn(&spec, &process) {
                        Ok(child) => {
                            let r = &mut self.children[k];
                            r.child = child;
                            r.started_at = Instant::now();
                            r.respawns += 1;
                            eprintln!("[launch] {} respawned ({} so far)", r.name, r.respawns);
                        }
                        Err(e) => {
                            eprintln!("[launch] {e}; trying again in 1 s");
                            self.children[k].restart_at = Some(now + Duration::from_secs(1));
                        }
                    }
                }
                continue;
            }
            let pid = r.child.id();
            if let Ok(Some(status)) = r.child.try_wait() {
                eprintln!("[launch] {}", exit_report(r, pid, status));
                let retries_left = r.spec.respawn_max_retries.is_none_or(|m| r.respawns < m);
                match r.spec.respawn_delay_s.filter(|_| retries_left && !r.spec.shutdown_on_exit) {
                    Some(d) => {
                        r.quick_exits = if now.duration_since(r.started_at) < STEADY_RUN { r.quick_exits + 1 } else { 0 };
                        let wait = respawn_wait_s(d, r.quick_exits);
                        if wait > d {
                            eprintln!("[launch] {}: respawning in {wait} s ({} short runs in a row: backing off)", r.name, r.quick_exits);
                        } else {
                            eprintln!("[launch] {}: respawning in {wait} s", r.name);
                        }
                        // `respawn_delay` is bounded when the plan is read (plan::MAX_SECONDS).
                        r.restart_at = Some(now + Duration::from_secs_f64(wait.min(crate::plan::MAX_SECONDS)));
                    }
                    None => {
                        r.stopping = true;
                        out.push(Exited { name: r.name.clone(), exec: r.spec.exec.clone(), namespace: r.spec.namespace.clone(), status, shutdown: r.spec.shutdown_on_exit });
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
    /// What each running node holds now (`resources_of`).
    pub fn resources(&self) -> BTreeMap<String, Resources> {
        self.children.iter().filter(|r| r.restart_at.is_none() && !r.stopping).filter_map(|r| Some((r.name.clone(), resources_of(r.child.id()?)?))).collect()
    }

    pub fn peak_rss_kib(&self) -> BTreeMap<String, u64> {
        self.children.iter().filter(|r| r.restart_at.is_none()).filter_map(|r| Some((r.name.clone(), r.child.id().and_then(peak_rss)?))).collect()
    }

    /// Stops the nodes `which` selects, together: SIGINT to each, SIGTERM to one still
    /// running `sigterm_timeout` later, SIGKILL `sigkill_timeout` after that, each escalation
    /// reported as launch words it. Returns what went wrong (an escalation, or a node that
    /// stopped with a failing exit code).
    pub async fn stop(&mut self, which: impl Fn(&str) -> bool) -> Vec<String> {
        let start = Instant::now();
        let mut left: Vec<(usize, u8)> = Vec::new();
        let chosen: Vec<usize> = (0..self.children.len()).filter(|&k| which(&self.children[k].name)).collect();
        for k in chosen {
            let r = &mut self.children[k];
            r.stopping = true;
            r.restart_at = None;
            signal(&r.child, libc::SIGINT);
            left.push((k, 0));
        }
        let mut failures = Vec::new();
        while !left.is_empty() {
            let elapsed = start.elapsed().as_secs_f64();
            left.retain_mut(|(k, escalations)| {
                let r = &mut self.children[*k];
                match r.child.try_wait() {
                    Ok(Some(s)) => {
                        if !(s.success() || s.code().is_none()) {
                            failures.push(format!("{} stopped with {s}", r.name));
                        }
                        return false;
                    }
                    Ok(None) => {}
                    Err(e) => {
                        failures.push(format!("{}: {e}", r.name));
                        return false;
                    }
                }
                let t = r.spec.stop;
                let (sent, next, sig, due) = match escalations {
                    0 => ("SIGINT", "SIGTERM", libc::SIGTERM, t.sigterm_timeout_s),
                    1 => ("SIGTERM", "SIGKILL", libc::SIGKILL, t.sigterm_timeout_s + t.sigkill_timeout_s),
                    _ => return true,
                };
                if elapsed >= due {
                    let msg = format!("process[{}] failed to terminate '{due}' seconds after receiving '{sent}', escalating to '{next}'", r.process);
                    eprintln!("[launch] {msg}");
                    failures.push(if sig == libc::SIGKILL { format!("{} did not stop within {due} s of SIGINT and was killed", r.name) } else { format!("{}: {msg}", r.name) });
                    signal(&r.child, sig);
                    *escalations += 1;
                }
                true
            });
            if !left.is_empty() {
                tokio::time::sleep(Duration::from_millis(20)).await;
            }
        }
        failures
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::StopTimeouts;

    fn sh(name: &str, script: &str) -> NodeSpec {
        // `args` come before `--ros-args`: sh runs the script, and the rest are its $0 and $@.
        NodeSpec { exec: "/bin/sh".into(), name: name.into(), namespace: "/".into(), args: vec!["-c".into(), script.into(), name.into()], output: Output::Screen, ..NodeSpec::default() }
    }

    fn runtime() -> tokio::runtime::Runtime {
        tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap()
    }

    async fn wait_exited(s: &mut ProcessSupervisor) -> Vec<Exited> {
        for _ in 0..500 {
            let e = s.exited();
            if !e.is_empty() {
                return e;
            }
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        panic!("no node exited");
    }

    /// launch's `on_exit: shutdown` marks the exits that end the launch; other exits are
    /// only reported (ExecuteProcess.parse turns on_exit into a Shutdown action; without it
    /// ExecuteLocal logs "process has died" and nothing else happens).
    #[test]
    fn an_exit_ends_the_launch_only_with_on_exit_shutdown() {
        runtime().block_on(async {
            let mut s = ProcessSupervisor::with_log(false, LaunchLog::new(std::env::temp_dir().join("unused-launch-log")));
            s.start(&sh("dies", "exit 3")).unwrap();
            let e = wait_exited(&mut s).await;
            assert_eq!((e[0].name.as_str(), e[0].status.code(), e[0].shutdown), ("dies", Some(3), false));
            s.start(&NodeSpec { shutdown_on_exit: true, ..sh("ends", "exit 0") }).unwrap();
            let e = wait_exited(&mut s).await;
            assert_eq!((e[0].name.as_str(), e[0].status.success(), e[0].shutdown), ("ends", true, true));
        });
    }

    #[test]
    fn a_node_that_keeps_failing_is_restarted_with_a_growing_wait() {
        // Its own delay for a node that ran steadily; 0.25 s doubled per short run in a
        // row, up to 30 s, for one that fails at once (it was restarted 5 times a second).
        assert_eq!(respawn_wait_s(2.0, 0), 2.0);
        assert_eq!(respawn_wait_s(0.0, 1), 0.25);
        assert_eq!(respawn_wait_s(0.0, 3), 1.0);
        assert_eq!(respawn_wait_s(5.0, 3), 5.0);
        assert_eq!(respawn_wait_s(0.0, 9), MAX_BACKOFF_S);
        assert_eq!(respawn_wait_s(0.0, u32::MAX), MAX_BACKOFF_S);
        assert_eq!(respawn_wait_s(100.0, 20), 100.0);
        runtime().block_on(async {
            let mut s = ProcessSupervisor::with_log(false, LaunchLog::new(std::env::temp_dir().join("unused-launch-log")));
            s.start(&NodeSpec { respawn_delay_s: Some(0.0), ..sh("failing", "exit 1") }).unwrap();
            let until = Instant::now() + Duration::from_secs(3);
            while Instant::now() < until {
                assert!(s.exited().is_empty(), "respawned without end");
                tokio::time::sleep(Duration::from_millis(20)).await;
            }
            // Waits 0.25 + 0.5 + 1 (+ 2): at most 4 restarts in 3 s, not ~15.
            let n = s.respawns().get("failing").copied().unwrap_or(0);
            assert!((2..=4).contains(&n), "{n} restarts in 3 s");
            s.stop(|_| true).await;
        });
    }

    #[test]
    fn respawns_stop_after_respawn_max_retries() {
        runtime().block_on(async {
            let mut s = ProcessSupervisor::with_log(false, LaunchLog::new(std::env::temp_dir().join("unused-launch-log")));
            s.start(&NodeSpec { respawn_delay_s: Some(0.0), respawn_max_retries: Some(2), ..sh("flaky", "exit 1") }).unwrap();
            let e = wait_exited(&mut s).await;
            assert_eq!(e[0].name, "flaky");
            assert_eq!(s.respawns().get("flaky"), Some(&2), "started twice more, then given up");
        });
    }

    /// launch's shutdown sequence: SIGINT; SIGTERM `sigterm_timeout` later; SIGKILL
    /// `sigkill_timeout` after that (ExecuteLocal.__get_shutdown_timer_actions).
    #[test]
    fn stop_escalates_sigint_sigterm_sigkill_on_the_timeouts() {
        runtime().block_on(async {
            let dir = std::env::temp_dir().join(format!("launch-stop-test-{}", std::process::id()));
            std::fs::create_dir_all(&dir).unwrap();
            let f = |n: &str| dir.join(n).display().to_string();
            let quick = StopTimeouts { sigterm_timeout_s: 0.3, sigkill_timeout_s: 0.3 };
            let mut s = ProcessSupervisor::with_log(false, LaunchLog::new(dir.join("log")));
            // Stops on SIGINT; stops on SIGTERM only; stops on nothing but SIGKILL.
            s.start(&NodeSpec { stop: quick, ..sh("polite", &format!("trap 'echo INT >> {}; exit 0' INT; touch {}; while :; do sleep 0.05; done", f("polite"), f("polite.up"))) }).unwrap();
            s.start(&NodeSpec { stop: quick, ..sh("stubborn", &format!("trap 'echo INT >> {0}' INT; trap 'echo TERM >> {0}; exit 0' TERM; touch {1}; while :; do sleep 0.05; done", f("stubborn"), f("stubborn.up"))) }).unwrap();
            s.start(&NodeSpec { stop: quick, ..sh("deaf", &format!("trap 'echo INT >> {0}' INT; trap 'echo TERM >> {0}' TERM; touch {1}; while :; do sleep 0.05; done", f("deaf"), f("deaf.up"))) }).unwrap();
            for n in ["polite", "stubborn", "deaf"] {
                for _ in 0..500 {
                    if dir.join(format!("{n}.up")).exists() {
                        break;
                    }
                    tokio::time::sleep(Duration::from_millis(10)).await;
                }
            }
            let t = Instant::now();
            let failures = s.stop(|_| true).await;
            let took = t.elapsed().as_secs_f64();
            let read = |n: &str| std::fs::read_to_string(dir.join(n)).unwrap_or_default();
            assert_eq!(read("polite"), "INT\n");
            assert_eq!(read("stubborn"), "INT\nTERM\n");
            assert_eq!(read("deaf"), "INT\nTERM\n", "SIGKILL cannot be trapped: it leaves no line");
            assert_eq!(failures.len(), 3, "{failures:?}");
            assert!(failures[0].contains("stubborn") && failures[0].contains("failed to terminate '0.3' seconds after receiving 'SIGINT', escalating to 'SIGTERM'"), "{failures:?}");
            assert!(failures.iter().any(|f| f.contains("deaf did not stop within 0.6 s of SIGINT and was killed")), "{failures:?}");
            assert!(took >= 0.6, "SIGKILL came before sigterm_timeout + sigkill_timeout: {took} s");
            std::fs::remove_dir_all(&dir).ok();
        });
    }

    #[test]
    fn output_goes_where_output_says() {
        runtime().block_on(async {
            let dir = std::env::temp_dir().join(format!("launch-output-test-{}", std::process::id()));
            let mut s = ProcessSupervisor::with_log(false, LaunchLog::new(dir.clone()));
            s.start(&NodeSpec { output: Output::OwnLog, ..sh("talker", "echo out; echo err >&2") }).unwrap();
            s.start(&NodeSpec { output: Output::Log, ..sh("listener", "echo heard") }).unwrap();
            let mut exited = wait_exited(&mut s).await.len();
            while exited < 2 {
                exited += wait_exited(&mut s).await.len();
            }
            // The forwarding tasks finish once the pipes close.
            tokio::time::sleep(Duration::from_millis(200)).await;
            let log = s.log_dir().unwrap();
            let read = |n: &str| std::fs::read_to_string(log.join(n)).unwrap_or_default();
            assert_eq!(read("sh-1-stdout.log"), "[talker] out\n");
            assert_eq!(read("sh-1-stderr.log"), "[talker] err\n");
            assert_eq!(read("sh-1.log").lines().count(), 2);
            let launch_log = read("launch.log");
            assert!(launch_log.ends_with(" [listener] heard\n") && !launch_log.contains("talker"), "{launch_log}");
            std::fs::remove_dir_all(&dir).ok();
        });
    }
}
