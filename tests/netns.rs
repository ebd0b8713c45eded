//! Running DDS participants hermetically: every command that starts one goes into a fresh
//! network namespace holding only loopback (multicast on), created here with
//! `unshare --net --map-root-user`. Nothing can leave the machine, and concurrent tests
//! cannot meet each other's participants. The namespace has its own process-ID space too
//! (`--pid --fork --mount-proc`): when the script ends, the kernel ends every process it
//! started, so no node outlives its test.

use std::process::Command;

/// Shell prologue run inside the new namespace before the command.
const PROLOGUE: &str = r#"set -e
# Whatever happens, ask every other process of this PID namespace (the nodes the script
# started) to stop; when this shell, its init, exits, the kernel kills what is left.
trap 'rc=$?; set +e; kill -INT -1 2>/dev/null && sleep 0.3; exit $rc' EXIT
ip link set lo up
ip link set lo multicast on
ip route add 224.0.0.0/4 dev lo
# (sysfs still shows the host's interfaces in a new namespace; ask the kernel via ip.)
[ "$(ip -o link show | wc -l)" = 1 ] || { echo "netns: expected only lo, found: $(ip -o link show)" >&2; exit 97; }
"#;

/// A command that runs `script` (sh) inside a private loopback-only network namespace.
/// `extra_setup` runs after the prologue (e.g. adding a dummy interface).
pub fn isolated(script: &str, extra_setup: &str) -> Command {
    let mut c = Command::new("unshare");
    c.args(["--net", "--pid", "--mount-proc", "--map-root-user", "--fork", "sh", "-c"]);
    c.arg(format!("{PROLOGUE}{extra_setup}\n{script}"));
    c
}

/// Fails the test with a clear message when namespaces cannot be created here.
pub fn require_unshare() {
    let ok = Command::new("unshare").args(["--net", "--pid", "--mount-proc", "--map-root-user", "--fork", "true"]).status().map(|s| s.success()).unwrap_or(false);
    assert!(ok, "DDS tests need `unshare --net --pid --mount-proc --map-root-user` (util-linux, root or unprivileged user namespaces) to run hermetically; they will not run on the host network");
}

/// Holds the DDS tests of one test binary to one at a time: two node sets at once on a
/// 2-core machine slow each other's discovery (once a LOCALHOST game stalled at t = 0 while
/// another ran beside it, before lockstep learned to heal a lost sample), and one at a time
/// the suite is faster.
#[allow(dead_code)]
pub fn serial() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

/// Path of a workspace binary built beside the test binary's target dir.
pub fn bin(name: &str) -> String {
    let exe = std::path::PathBuf::from(env!("CARGO_BIN_EXE_shepherd"));
    exe.parent().unwrap().join(name).display().to_string()
}

/// The Python with the interop peers (`tests/run.sh` prepares it).
pub fn python() -> String {
    if let Ok(p) = std::env::var("SHEPHERD_PYTHON") {
        return p;
    }
    let venv = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../.venv/bin/python");
    assert!(venv.exists(), "the interop tests need Python with cyclonedds and rosbags: run ./tests/run.sh (it creates .venv) or set SHEPHERD_PYTHON");
    venv.display().to_string()
}

/// Fails clearly when the node executables were not built (`cargo test` alone builds only
/// the binaries of the package under test; `tests/run.sh` builds them all).
pub fn require_nodes() {
    for n in ["sim_plant", "sim_sensor", "arena_estimator", "decider", "trajectory_planner", "bag_recorder"] {
        assert!(std::path::Path::new(&bin(n)).exists(), "node executable {} is missing: run ./tests/run.sh or `cargo build --release --workspace` first", bin(n));
    }
}

/// The Fast DDS interop peer (tests/interop/fastdds), built once per test binary with
/// Debian's Fast DDS and fastddsgen (`tests/run.sh` installs them).
#[allow(dead_code)]
pub fn fastdds_peer() -> String {
    static PEER: std::sync::OnceLock<Result<String, String>> = std::sync::OnceLock::new();
    let built = PEER.get_or_init(|| {
        let exe = std::path::PathBuf::from(env!("CARGO_BIN_EXE_shepherd"));
        let out = exe.parent().unwrap().parent().unwrap().join("fastdds");
        let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/interop/fastdds/build.sh");
        let o = Command::new(&script).arg(&out).output().map_err(|e| format!("cannot run {}: {e}", script.display()))?;
        if !o.status.success() {
            return Err(format!("{} failed: {}", script.display(), String::from_utf8_lossy(&o.stderr)));
        }
        Ok(String::from_utf8_lossy(&o.stdout).trim().to_string())
    });
    match built {
        Ok(p) => p.clone(),
        Err(e) => panic!("the Fast DDS peer is needed and could not be built (run ./tests/run.sh, which installs libfastrtps-dev and fastddsgen): {e}"),
    }
}
