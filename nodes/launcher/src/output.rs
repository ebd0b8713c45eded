//! Where a node's output goes (`output:`), as launch's `logging.get_output_loggers` and
//! `_normalize_output_configuration` (launch/logging/__init__.py) define the aliases:
//! `screen` (both streams to the screen), `log` (both to the launch log file, stderr also to
//! the screen; launch's default for a process), `both` (both to the screen and the launch log),
//! `own_log` (stdout to `<process>-stdout.log`, stderr to `<process>-stderr.log`, both to
//! `<process>.log`) and `full` (all of these). The log directory is launch's: `$ROS_LOG_DIR`,
//! else `$ROS_HOME/log`, else `~/.ros/log`, with one directory per launch named
//! `<date-time>-<host>-<pid>` and a `latest` link to it (`_get_logging_directory`,
//! `_make_unique_log_dir`, `_renew_latest_log_dir`); lines in `launch.log` start with the
//! time in seconds (`{created:.7f}`).

use std::collections::BTreeMap;
use std::io::Write;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Output {
    Screen,
    #[default]
    Log,
    Both,
    OwnLog,
    Full,
}

/// Which stream of a process.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stream {
    Stdout,
    Stderr,
}

impl Output {
    pub const NAMES: &'static str = "screen, log, both, own_log or full";

    pub fn parse(text: &str) -> Option<Output> {
        Some(match text {
            "screen" => Output::Screen,
            "log" => Output::Log,
            "both" => Output::Both,
            "own_log" => Output::OwnLog,
            "full" => Output::Full,
            _ => return None,
        })
    }

    pub fn to_screen(self, s: Stream) -> bool {
        matches!(self, Output::Screen | Output::Both | Output::Full) || (self == Output::Log && s == Stream::Stderr)
    }

    pub fn to_launch_log(self) -> bool {
        matches!(self, Output::Log | Output::Both | Output::Full)
    }

    pub fn to_own_log(self) -> bool {
        matches!(self, Output::OwnLog | Output::Full)
    }
}

/// Launch's log directory base: `$ROS_LOG_DIR`, else `$ROS_HOME/log`, else `~/.ros/log`.
pub fn log_base() -> PathBuf {
    let var = |k: &str| std::env::var(k).ok().filter(|v| !v.is_empty());
    let expand = |p: String| match (p.strip_prefix('~'), var("HOME")) {
        (Some(rest), Some(home)) => PathBuf::from(format!("{home}{rest}")),
        _ => PathBuf::from(p),
    };
    match var("ROS_LOG_DIR") {
        Some(d) => expand(d),
        None => expand(var("ROS_HOME").unwrap_or_else(|| "~/.ros".into())).join("log"),
    }
}

/// `YYYY-mm-dd-HH-MM-SS-ffffff` in local time, as launch names its log directories.
fn local_stamp() -> String {
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
    let secs = now.as_secs() as libc::time_t;
    // SAFETY: localtime_r writes only into the tm we pass.
    let tm = unsafe {
        let mut tm: libc::tm = std::mem::zeroed();
        libc::localtime_r(&secs, &mut tm);
        tm
    };
    format!("{:04}-{:02}-{:02}-{:02}-{:02}-{:02}-{:06}", tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec, now.subsec_micros())
}

fn hostname() -> String {
    let mut buf = [0u8; 256];
    // SAFETY: gethostname writes at most buf.len() bytes into buf.
    let ok = unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len()) } == 0;
    let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
    if ok {
        String::from_utf8_lossy(&buf[..end]).into_owned()
    } else {
        "localhost".into()
    }
}

/// The launch's log directory and its open files, made on first use (a launch whose nodes all
/// print to the screen leaves no directory behind).
#[derive(Clone)]
pub struct LaunchLog {
    inner: Arc<Mutex<LogFiles>>,
}

struct LogFiles {
    base: PathBuf,
    dir: Option<PathBuf>,
    files: BTreeMap<String, std::fs::File>,
    /// Reported once: a log that cannot be written does not stop the launch.
    failed: bool,
}

impl LaunchLog {
    pub fn new(base: PathBuf) -> LaunchLog {
        LaunchLog { inner: Arc::new(Mutex::new(LogFiles { base, dir: None, files: BTreeMap::new(), failed: false })) }
    }

    /// The directory, if a node's output has been written to it.
    pub fn dir(&self) -> Option<PathBuf> {
        self.inner.lock().ok()?.dir.clone()
    }

    /// Appends `line` to `file` (`launch.log` gets the time in front).
    pub fn write(&self, file: &str, line: &str) {
        let Ok(mut g) = self.inner.lock() else { return };
        if let Err(e) = g.write(file, line) {
            if !g.failed {
                g.failed = true;
                eprintln!("[launch] cannot write the launch log under {}: {e}", g.base.display());
            }
        }
    }
}

impl LogFiles {
    fn open_dir(&mut self) -> std::io::Result<PathBuf> {
        if let Some(d) = &self.dir {
            return Ok(d.clone());
        }
        let dir = self.base.join(format!("{}-{}-{}", local_stamp(), hostname(), std::process::id()));
        std::fs::create_dir_all(&dir)?;
        let latest = self.base.join("latest");
        if std::fs::symlink_metadata(&latest).is_ok_and(|m| m.file_type().is_symlink()) {
            std::fs::remove_file(&latest)?;
        }
        if std::fs::symlink_metadata(&latest).is_err() {
            std::os::unix::fs::symlink(&dir, &latest)?;
        }
        self.dir = Some(dir.clone());
        Ok(dir)
    }

    fn write(&mut self, file: &str, line: &str) -> std::io::Result<()> {
        let dir = self.open_dir()?;
        let f = match self.files.entry(file.to_string()) {
            std::collections::btree_map::Entry::Occupied(o) => o.into_mut(),
            std::collections::btree_map::Entry::Vacant(v) => v.insert(std::fs::OpenOptions::new().create(true).append(true).open(dir.join(file))?),
        };
        if file == "launch.log" {
            let t = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default().as_secs_f64();
            writeln!(f, "{t:.7} {line}")
        } else {
            writeln!(f, "{line}")
        }
    }
}

/// Where one line of `process`'s `stream` goes, for `output`: the log files it is written to.
pub fn log_files(output: Output, process: &str, stream: Stream) -> Vec<String> {
    let mut out = Vec::new();
    if output.to_launch_log() {
        out.push("launch.log".to_string());
    }
    if output.to_own_log() {
        out.push(format!("{process}-{}.log", if stream == Stream::Stdout { "stdout" } else { "stderr" }));
        out.push(format!("{process}.log"));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The aliases of launch's `_normalize_output_configuration`.
    #[test]
    fn aliases_route_streams_as_launch_does() {
        use Stream::*;
        let route = |o: &str, s: Stream| {
            let o = Output::parse(o).unwrap();
            (o.to_screen(s), log_files(o, "talker-1", s))
        };
        assert_eq!(route("screen", Stdout), (true, vec![]));
        assert_eq!(route("log", Stdout), (false, vec!["launch.log".to_string()]));
        assert_eq!(route("log", Stderr), (true, vec!["launch.log".to_string()]));
        assert_eq!(route("both", Stdout), (true, vec!["launch.log".to_string()]));
        assert_eq!(route("own_log", Stderr), (false, vec!["talker-1-stderr.log".to_string(), "talker-1.log".to_string()]));
        assert_eq!(route("full", Stdout), (true, vec!["launch.log".to_string(), "talker-1-stdout.log".to_string(), "talker-1.log".to_string()]));
        assert_eq!(Output::default(), Output::Log, "launch's ExecuteLocal defaults to output='log'");
        assert_eq!(Output::parse("file"), None);
    }

    #[test]
    fn the_log_directory_is_made_on_first_use_with_a_latest_link() {
        let base = std::env::temp_dir().join(format!("launch-log-test-{}", std::process::id()));
        let log = LaunchLog::new(base.clone());
        assert_eq!(log.dir(), None);
        log.write("launch.log", "[talker-1] hello");
        log.write("talker-1.log", "[talker-1] hello");
        let dir = log.dir().unwrap();
        assert!(dir.file_name().unwrap().to_string_lossy().ends_with(&format!("-{}", std::process::id())));
        assert_eq!(std::fs::read_link(base.join("latest")).unwrap(), dir);
        let text = std::fs::read_to_string(dir.join("launch.log")).unwrap();
        let (stamp, line) = text.trim_end().split_once(' ').unwrap();
        assert!(stamp.parse::<f64>().is_ok() && stamp.split('.').nth(1).unwrap().len() == 7, "{text}");
        assert_eq!(line, "[talker-1] hello");
        assert_eq!(std::fs::read_to_string(dir.join("talker-1.log")).unwrap(), "[talker-1] hello\n");
        std::fs::remove_dir_all(&base).ok();
    }
}
