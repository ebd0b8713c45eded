//! From a launch file to what to start, with launch_ros's semantics for the YAML front end
//! (each behaviour's upstream source is named where it is implemented, and in docs/launch.md):
//!
//! - `arg` (a `--arg NAME:=VALUE` or an including file's value wins over the default),
//!   `let`, `set_env`, `set_remap`, `push_ros_namespace` (also spelled
//!   `push-ros-namespace`; an absolute namespace, written or substituted, replaces the
//!   pushed ones), `group` (a list of entries, or `{scoped, forwarding, children}`; a scoped
//!   group, the default, restores the launch configurations, environment, remaps and
//!   namespace when it ends), `include` (`{file, arg: [{name, value}]}`; not scoped, as in
//!   launch: its arguments and whatever the included file sets stay set after it), and `node`
//!   (`exec`, `pkg`, `name`, `namespace`, `param` values and `from:` files applied in the order
//!   written, `remap`, `env`, `args`, `ros_args`, `respawn`, `respawn_delay`,
//!   `respawn_max_retries`, `on_exit: shutdown`, `sigterm_timeout`, `sigkill_timeout`,
//!   `output`);
//! - `if:` / `unless:` on every entry ("true"/"1" or "false"/"0", any case);
//! - substitutions in launch's grammar (`substitution`: nested, quoted, `\$` escapes):
//!   `$(var NAME [DEFAULT])`, `$(env NAME [DEFAULT])` (seeing every earlier `set_env`),
//!   `$(dirname)`, `$(filename)`, `$(find-pkg-share PKG)`, `$(find-pkg-prefix PKG)`,
//!   `$(exec-in-pkg EXEC PKG)` (through `AMENT_PREFIX_PATH`, as ament_index does) and
//!   `$(eval EXPR)` (a safe evaluator of Python's expression subset: `eval`);
//! - relative paths (`from:`, `include: file:`) are taken from the working directory, as
//!   launch_ros passes them on; write `$(dirname)/...` for a path beside the launch file.
//!
//! Anything else is refused with an error naming the file, the line and the entry.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde_yaml::{Mapping, Value};

use crate::ament;
use crate::output::Output;
use crate::substitution::{self, Part};

/// One node to start.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NodeSpec {
    /// The executable's name (`exec`), by which tools know the node.
    pub exec: String,
    /// Where the executable is, when `pkg` names its package (`<prefix>/lib/<pkg>/<exec>`);
    /// else it is found beside the launcher or on PATH.
    pub path: Option<PathBuf>,
    pub name: String,
    pub namespace: String,
    /// Command-line arguments before `--ros-args` (the launch file's `args`).
    pub args: Vec<String>,
    /// `--ros-args` for the child: `-r __node:=`, `-r __ns:=`, `-p` and `--params-file` in
    /// the order written, `-r`, then the launch file's `ros_args`.
    pub ros_args: Vec<String>,
    /// Environment of the child beyond the launcher's (`set_env` in its scope, its own `env`).
    pub env: Vec<(String, String)>,
    /// Restart it this many seconds after it exits (`respawn: true`, `respawn_delay`).
    pub respawn_delay_s: Option<f64>,
    /// How often to restart it at most (`respawn_max_retries`; None: without end, launch's -1).
    pub respawn_max_retries: Option<u32>,
    /// `on_exit: shutdown`: its exit ends the launch.
    pub shutdown_on_exit: bool,
    pub stop: StopTimeouts,
    pub output: Output,
}

/// How a node is stopped at shutdown: SIGINT, then SIGTERM after `sigterm_timeout_s`, then
/// SIGKILL `sigkill_timeout_s` later (launch's ExecuteLocal `__get_shutdown_timer_actions`;
/// both 5 s by default, the `sigterm_timeout` / `sigkill_timeout` launch configurations).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StopTimeouts {
    pub sigterm_timeout_s: f64,
    pub sigkill_timeout_s: f64,
}

/// launch's default for both timeouts (`LaunchConfiguration('sigterm_timeout', default=5)`).
pub const DEFAULT_STOP_TIMEOUT_S: f64 = 5.0;

impl Default for StopTimeouts {
    fn default() -> StopTimeouts {
        StopTimeouts { sigterm_timeout_s: DEFAULT_STOP_TIMEOUT_S, sigkill_timeout_s: DEFAULT_STOP_TIMEOUT_S }
    }
}

/// Launch configurations launch reads without a declaration: `ros2 launch FILE
/// sigterm_timeout:=10` sets every process's default.
const GLOBAL_CONFIGURATIONS: [&str; 2] = ["sigterm_timeout", "sigkill_timeout"];

impl NodeSpec {
    /// Everything after the executable: `args`, then `ros_args`.
    pub fn command_line(&self) -> Vec<String> {
        self.args.iter().chain(&self.ros_args).cloned().collect()
    }
}

/// What a launch file starts.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LaunchPlan {
    /// Every `set_env`, in order: the launcher's own participant takes them (discovery range).
    pub env: Vec<(String, String)>,
    pub nodes: Vec<NodeSpec>,
    /// The value each declared launch argument took (its default, or the command line's).
    pub args: BTreeMap<String, String>,
}

#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    #[error("cannot read launch file {path}: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("launch file {path}: not YAML: {source}")]
    Parse { path: PathBuf, source: serde_yaml::Error },
    #[error("--arg expects NAME:=VALUE, got '{0}'")]
    BadOverride(String),
    #[error("launch file {path} declares no argument '{name}' (it declares: {declared})")]
    UnknownArg { path: PathBuf, name: String, declared: String },
    #[error("{}: launch argument '{name}' has no default and was not given (--arg {name}:=VALUE)", place(path, *line))]
    NoDefault { path: PathBuf, line: Option<usize>, name: String },
    #[error("{}: {at}: {why}", place(path, *line))]
    Entry { path: PathBuf, line: Option<usize>, at: String, why: String },
    #[error("{}: {at}: parameter file {file} does not exist (relative paths are taken from the working directory, as in launch_ros; write $(dirname)/... for a file beside the launch file)", place(path, *line))]
    ParamFile { path: PathBuf, line: Option<usize>, at: String, file: PathBuf },
    #[error("launch file {path}: no nodes to launch")]
    NoNodes { path: PathBuf },
    #[error(transparent)]
    Input(#[from] input_file::InputError),
    #[error("launch file {path}: expands to more than {max} includes in all (do includes fan out?); a launch is refused before it grows without bound")]
    TooManyIncludes { path: PathBuf, max: usize },
}

fn place(path: &Path, line: Option<usize>) -> String {
    match line {
        Some(l) => format!("launch file {}, line {l}", path.display()),
        None => format!("launch file {}", path.display()),
    }
}

/// `NAME:=VALUE` pairs of `--arg`.
pub fn parse_overrides(args: &[String]) -> Result<Vec<(String, String)>, LaunchError> {
    args.iter().map(|s| s.split_once(":=").filter(|(k, _)| !k.is_empty()).map(|(k, v)| (k.to_string(), v.to_string())).ok_or_else(|| LaunchError::BadOverride(s.clone()))).collect()
}

/// How deep includes may nest (a file that includes itself is refused at this depth).
const MAX_INCLUDE_DEPTH: usize = 16;
/// How many includes one launch may expand in all (7 files of 10 includes each would be
/// 10^7 expansions).
pub const MAX_INCLUDES: usize = 1000;

/// The file being read: its path, directory and text (to name lines in errors).
struct Source {
    path: PathBuf,
    dir: PathBuf,
    text: String,
}

impl Source {
    /// The first line (1-based) holding `needle`, to point an error at.
    fn line_of(&self, needle: &str) -> Option<usize> {
        let needle = needle.trim();
        if needle.is_empty() {
            return None;
        }
        self.text.lines().position(|l| l.contains(needle)).map(|i| i + 1)
    }

    fn err(&self, at: &str, needle: &str, why: impl Into<String>) -> LaunchError {
        LaunchError::Entry { path: self.path.clone(), line: self.line_of(needle), at: at.to_string(), why: why.into() }
    }
}

/// The launch context: what a scoped group saves and restores.
#[derive(Clone, Default)]
struct Scope {
    vars: BTreeMap<String, String>,
    namespace: String,
    remaps: Vec<(String, String)>,
    env: Vec<(String, String)>,
}

struct Walker {
    scope: Scope,
    declared: Vec<String>,
    plan: LaunchPlan,
    depth: usize,
    /// Includes expanded so far, in all.
    includes: usize,
}

/// Text of a YAML scalar, as launch reads attribute values (`default: 1` is "1").
fn scalar_text(v: &Value) -> Option<String> {
    match v {
        Value::String(s) => Some(s.clone()),
        Value::Bool(b) => Some(b.to_string()),
        Value::Number(n) => Some(n.to_string()),
        _ => None,
    }
}

pub(crate) fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "nothing",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "text",
        Value::Sequence(_) => "a list",
        Value::Mapping(_) => "a mapping",
        Value::Tagged(_) => "a tagged value",
    }
}

/// Whether a condition's text is true, as launch's IfCondition reads it.
fn truth(text: &str) -> Option<bool> {
    match text.trim().to_ascii_lowercase().as_str() {
        "true" | "1" => Some(true),
        "false" | "0" => Some(false),
        _ => None,
    }
}

/// An environment variable a launched process can be given: a name that is not empty and
/// holds no `=` or NUL, a value without NUL (what execve takes; a bad one panicked the
/// supervisor's spawn).
fn check_env(src: &Source, at: &str, what: &str, (name, value): &(String, String)) -> Result<(), LaunchError> {
    if name.is_empty() || name.contains(['=', '\0']) || value.contains('\0') {
        return Err(src.err(at, "name:", format!("{what} needs a variable name that is not empty and holds no '=' or NUL, and a value without NUL; got name '{}'", name.escape_debug())));
    }
    Ok(())
}

/// The longest time a launch file may give in seconds (a day): `respawn_delay` and the stop
/// timeouts become timers, and a larger value is a mistake, not a wait.
pub const MAX_SECONDS: f64 = 86_400.0;

const ENTRIES: &str = "arg, let, set_env, set_remap, push_ros_namespace, group, include, node";

const SUBSTITUTIONS: &str = "var, env, dirname, filename, find-pkg-share, find-pkg-prefix, exec-in-pkg, eval";

impl Walker {
    fn expand(&self, src: &Source, s: &str, at: &str) -> Result<String, LaunchError> {
        let parts = substitution::parse(s).map_err(|e| src.err(at, s, e.to_string()))?;
        self.resolve(src, &parts).map_err(|why| src.err(at, s, format!("{why}, in '{s}'")))
    }

    fn resolve(&self, src: &Source, parts: &[Part]) -> Result<String, String> {
        let mut out = String::new();
        for p in parts {
            match p {
                Part::Text(t) => out.push_str(t),
                Part::Sub { name, args } => out.push_str(&self.substitute(src, name, args)?),
            }
        }
        Ok(out)
    }

    /// An environment variable as a launched process would see it: the last `set_env` of it
    /// in scope, else the launcher's environment (launch's `EnvironmentVariable.perform`
    /// reads `context.environment`, which `SetEnvironmentVariable.execute` writes).
    fn env_var(&self, name: &str) -> Option<String> {
        self.scope.env.iter().rev().find(|(k, _)| k == name).map(|(_, v)| v.clone()).or_else(|| std::env::var(name).ok())
    }

    /// The value of `$(name args..)`; arities and messages follow each substitution's
    /// `parse` / `perform` in launch and launch_ros.
    fn substitute(&self, src: &Source, name: &str, args: &[Vec<Part>]) -> Result<String, String> {
        let arity = |lo: usize, hi: usize| match args.len() {
            n if n < lo || n > hi => Err(format!("$({name}) takes {} argument{}, got {n}", if lo == hi { lo.to_string() } else { format!("{lo} or {hi}") }, if hi == 1 { "" } else { "s" })),
            _ => Ok(()),
        };
        let arg = |k: usize| self.resolve(src, &args[k]);
        let path = |p: PathBuf| p.display().to_string();
        match name {
            "var" => {
                arity(1, 2)?;
                let var = arg(0)?;
                match self.scope.vars.get(&var) {
                    Some(v) => Ok(v.clone()),
                    None if args.len() == 2 => arg(1),
                    None => Err(format!("unknown launch argument '{var}' (an argument is known after its `arg` or `let` entry, or give a default: $(var {var} DEFAULT))")),
                }
            }
            "env" => {
                arity(1, 2)?;
                let default = if args.len() == 2 { Some(arg(1)?) } else { None };
                let var = arg(0)?;
                self.env_var(&var).or(default).ok_or_else(|| format!("environment variable {var} is not set (give a default: $(env {var} DEFAULT))"))
            }
            "dirname" => arity(0, 0).map(|_| path(src.dir.clone())),
            "filename" => arity(0, 0).map(|_| path(src.dir.join(src.path.file_name().unwrap_or_default()))),
            "find-pkg-share" => arity(1, 1).and_then(|_| ament::package_share(&arg(0)?)).map(path),
            "find-pkg-prefix" => arity(1, 1).and_then(|_| ament::package_prefix(&arg(0)?)).map(path),
            "exec-in-pkg" => arity(2, 2).and_then(|_| ament::executable_in_package(&arg(0)?, &arg(1)?)).map(path),
            "eval" => {
                arity(1, 2)?;
                // launch's second argument names Python modules; math is its default and the
                // only one a safe evaluator can stand in for (with none of its functions).
                if args.len() == 2 {
                    let modules = arg(1)?;
                    if modules.split(',').any(|m| !m.trim().is_empty() && m.trim() != "math") {
                        return Err(format!("$(eval) cannot import '{modules}': the launcher evaluates expressions without Python modules"));
                    }
                }
                let expr = arg(0)?;
                crate::eval::evaluate(&expr).map_err(|e| format!("$(eval) cannot evaluate '{expr}': {e}"))
            }
            other => Err(format!("unsupported substitution '$({other})' (supported: {SUBSTITUTIONS})")),
        }
    }

    /// The expanded text of attribute `key` of `body`, if present.
    fn attr(&self, src: &Source, body: &Mapping, key: &str, at: &str) -> Result<Option<String>, LaunchError> {
        match body.get(key) {
            None => Ok(None),
            Some(v) => match scalar_text(v) {
                Some(t) => self.expand(src, &t, at).map(Some),
                None => Err(src.err(at, &format!("{key}:"), format!("'{key}' must be text, a number or a boolean, got {}", kind(v)))),
            },
        }
    }

    fn required(&self, src: &Source, body: &Mapping, key: &str, at: &str) -> Result<String, LaunchError> {
        self.attr(src, body, key, at)?.ok_or_else(|| src.err(at, at.rsplit('.').next().unwrap_or(""), format!("'{key}' is required")))
    }

    fn flag(&self, src: &Source, body: &Mapping, key: &str, at: &str) -> Result<Option<bool>, LaunchError> {
        match self.attr(src, body, key, at)? {
            None => Ok(None),
            Some(t) => truth(&t).map(Some).ok_or_else(|| src.err(at, &format!("{key}:"), format!("'{key}' must be true or false (or 1 / 0), got '{t}'"))),
        }
    }

    /// Refuses keys of `body` outside `allowed`, naming the first.
    fn only(src: &Source, body: &Mapping, allowed: &[&str], at: &str, what: &str) -> Result<(), LaunchError> {
        for k in body.keys() {
            let k = k.as_str().unwrap_or("?");
            if !allowed.contains(&k) && k != "if" && k != "unless" {
                return Err(src.err(at, &format!("{k}:"), format!("{what} has no attribute '{k}' (it takes: {}, if, unless)", allowed.join(", "))));
            }
        }
        Ok(())
    }

    /// Whether the entry's `if` / `unless` let it run.
    fn enabled(&self, src: &Source, body: &Mapping, at: &str) -> Result<bool, LaunchError> {
        let yes = self.flag(src, body, "if", at)?.unwrap_or(true);
        let no = self.flag(src, body, "unless", at)?.unwrap_or(false);
        Ok(yes && !no)
    }

    fn entries(&mut self, src: &Source, list: &Value, at: &str) -> Result<(), LaunchError> {
        let items = list.as_sequence().ok_or_else(|| src.err(at, "", format!("expected a list of entries, got {}", kind(list))))?;
        for (k, item) in items.iter().enumerate() {
            let at = format!("{at}[{k}]");
            let (entry, body) = match item.as_mapping().filter(|m| m.len() == 1).and_then(|m| m.iter().next()) {
                Some((name, body)) => (name.as_str().unwrap_or("?").to_string(), body),
                None => return Err(src.err(&at, "", format!("each entry is a mapping with one key ({ENTRIES}), got {}", kind(item)))),
            };
            let at = format!("{at}.{entry}");
            self.entry(src, &entry, body, &at)?;
        }
        Ok(())
    }

    fn entry(&mut self, src: &Source, entry: &str, body: &Value, at: &str) -> Result<(), LaunchError> {
        // `group: [..]` is a group of those entries.
        if entry == "group" {
            if let Value::Sequence(_) = body {
                return self.group(src, body, true, at);
            }
        }
        let empty = Mapping::new();
        let m = match body {
            Value::Mapping(m) => m,
            Value::Null => &empty,
            other => return Err(src.err(at, &format!("{entry}:"), format!("'{entry}' takes a mapping of attributes, got {}", kind(other)))),
        };
        if !self.enabled(src, m, at)? {
            return Ok(());
        }
        match entry {
            "arg" => {
                Self::only(src, m, &["name", "default", "description"], at, "arg")?;
                let name = self.required(src, m, "name", at)?;
                self.declared.push(name.clone());
                // A value from the command line or an including file wins over the default.
                if !self.scope.vars.contains_key(&name) {
                    let d = self.attr(src, m, "default", &format!("{at} ({name})"))?;
                    let d = d.ok_or_else(|| LaunchError::NoDefault { path: src.path.clone(), line: src.line_of(&name), name: name.clone() })?;
                    self.scope.vars.insert(name, d);
                }
            }
            "let" => {
                Self::only(src, m, &["name", "value"], at, "let")?;
                let name = self.required(src, m, "name", at)?;
                let value = self.required(src, m, "value", at)?;
                self.scope.vars.insert(name, value);
            }
            "set_env" => {
                Self::only(src, m, &["name", "value"], at, "set_env")?;
                let kv = (self.required(src, m, "name", at)?, self.required(src, m, "value", at)?);
                check_env(src, at, "set_env", &kv)?;
                self.plan.env.push(kv.clone());
                self.scope.env.push(kv);
            }
            "set_remap" => {
                Self::only(src, m, &["from", "to"], at, "set_remap")?;
                let r = (self.required(src, m, "from", at)?, self.required(src, m, "to", at)?);
                self.scope.remaps.push(r);
            }
            "push_ros_namespace" | "push-ros-namespace" => {
                Self::only(src, m, &["namespace"], at, entry)?;
                let ns = self.required(src, m, "namespace", at)?;
                self.scope.namespace = push_namespace(&self.scope.namespace, &ns);
            }
            "group" => {
                Self::only(src, m, &["scoped", "forwarding", "children"], at, "group")?;
                let scoped = self.flag(src, m, "scoped", at)?.unwrap_or(true);
                // launch's GroupAction forwards every launch configuration by default;
                // `forwarding: false` (keep only a listed few) is not implemented.
                if self.flag(src, m, "forwarding", at)? == Some(false) {
                    return Err(src.err(at, "forwarding:", "forwarding: false is not supported (a group sees every launch configuration, launch's default)"));
                }
                let children = m.get("children").cloned().unwrap_or(Value::Sequence(Vec::new()));
                self.group(src, &children, scoped, at)?;
            }
            "include" => {
                Self::only(src, m, &["file", "arg"], at, "include")?;
                // Not scoped: launch's IncludeLaunchDescription.execute returns the
                // SetLaunchConfiguration actions of its arguments and then the included
                // description, with no push and pop around them
                // (launch/actions/include_launch_description.py; ros2/launch#620, #801), so
                // its arguments, lets, environment, remaps and namespace stay set after it.
                // Wrap it in a group to scope it.
                let file = PathBuf::from(self.required(src, m, "file", at)?);
                if let Some(args) = m.get("arg") {
                    for (k, a) in args.as_sequence().into_iter().flatten().enumerate() {
                        let a = a.as_mapping().ok_or_else(|| src.err(at, "arg:", "each include arg is {name: .., value: ..}"))?;
                        let at = format!("{at}.arg[{k}]");
                        Self::only(src, a, &["name", "value"], &at, "an include arg")?;
                        // Each one is set before the next is read, as launch's
                        // SetLaunchConfiguration actions run one after the other.
                        let kv = (self.required(src, a, "name", &at)?, self.required(src, a, "value", &at)?);
                        self.scope.vars.insert(kv.0, kv.1);
                    }
                }
                self.includes += 1;
                if self.includes > MAX_INCLUDES {
                    return Err(LaunchError::TooManyIncludes { path: src.path.clone(), max: MAX_INCLUDES });
                }
                if self.depth >= MAX_INCLUDE_DEPTH {
                    return Err(src.err(at, "include:", format!("includes nest deeper than {MAX_INCLUDE_DEPTH} (does {} include itself?)", file.display())));
                }
                let inner = load_source(&file).map_err(|e| match e {
                    LaunchError::Read { source, .. } => src.err(at, "file:", format!("cannot read included launch file {}: {source}", file.display())),
                    LaunchError::Input(e) => src.err(at, "file:", format!("included: {e}")),
                    other => other,
                })?;
                self.depth += 1;
                let r = self.document(&inner);
                self.depth -= 1;
                r?;
            }
            "node" => self.node(src, m, at)?,
            other => return Err(src.err(at, &format!("{other}:"), format!("unsupported launch entry '{other}' (supported: {ENTRIES})"))),
        }
        Ok(())
    }

    fn group(&mut self, src: &Source, children: &Value, scoped: bool, at: &str) -> Result<(), LaunchError> {
        let saved = self.scope.clone();
        self.entries(src, children, at)?;
        if scoped {
            self.scope = saved;
        }
        Ok(())
    }

    fn document(&mut self, src: &Source) -> Result<(), LaunchError> {
        let doc: Value = serde_yaml::from_str(&src.text).map_err(|source| LaunchError::Parse { path: src.path.clone(), source })?;
        let m = doc.as_mapping().ok_or_else(|| src.err("document", "", "a launch file is a mapping with one key, `launch:`"))?;
        if let Some(k) = m.keys().find(|k| k.as_str() != Some("launch")) {
            let k = k.as_str().unwrap_or("?");
            return Err(src.err("document", &format!("{k}:"), format!("unknown top-level key '{k}' (a launch file has only `launch:`)")));
        }
        let list = m.get("launch").ok_or_else(|| src.err("document", "", "no `launch:` list"))?;
        self.entries(src, list, "launch")
    }

    fn node(&mut self, src: &Source, m: &Mapping, at: &str) -> Result<(), LaunchError> {
        if m.contains_key("required") {
            return Err(src.err(at, "required:", "'required' is ROS 1's; in ROS 2 write `on_exit: shutdown` (the node's exit ends the launch)"));
        }
        Self::only(src, m, &["exec", "pkg", "name", "namespace", "param", "remap", "env", "args", "ros_args", "respawn", "respawn_delay", "respawn_max_retries", "on_exit", "sigterm_timeout", "sigkill_timeout", "output", "launch-prefix"], at, "node")?;
        if m.contains_key("launch-prefix") {
            return Err(src.err(at, "launch-prefix:", "launch-prefix is not supported (start the node under the tool yourself)"));
        }
        let exec = self.required(src, m, "exec", at)?;
        let name = self.attr(src, m, "name", at)?.unwrap_or_else(|| exec.clone());
        let at = &format!("{at} ({name})");
        let path = match self.attr(src, m, "pkg", at)? {
            Some(pkg) => Some(ament::executable_in_package(&exec, &pkg).map_err(|e| src.err(at, "pkg:", e))?),
            None => None,
        };
        // A relative node namespace goes under the pushed one; an absolute one replaces it.
        let namespace = match self.attr(src, m, "namespace", at)? {
            Some(ns) => push_namespace(&self.scope.namespace, &ns),
            None => push_namespace(&self.scope.namespace, ""),
        };
        let mut ros_args = vec!["--ros-args".to_string(), "-r".into(), format!("__node:={name}")];
        if namespace != "/" {
            ros_args.extend(["-r".into(), format!("__ns:={namespace}")]);
        }
        ros_args.extend(self.parameters(src, m, at)?);
        for (from, to) in self.scope.remaps.clone() {
            ros_args.extend(["-r".into(), format!("{from}:={to}")]);
        }
        for (k, r) in m.get("remap").and_then(Value::as_sequence).into_iter().flatten().enumerate() {
            let at = format!("{at}.remap[{k}]");
            let r = r.as_mapping().ok_or_else(|| src.err(&at, "remap:", "each remap is {from: .., to: ..}"))?;
            Self::only(src, r, &["from", "to"], &at, "a remap")?;
            ros_args.extend(["-r".into(), format!("{}:={}", self.required(src, r, "from", &at)?, self.required(src, r, "to", &at)?)]);
        }
        let mut env = self.scope.env.clone();
        for (k, e) in m.get("env").and_then(Value::as_sequence).into_iter().flatten().enumerate() {
            let at = format!("{at}.env[{k}]");
            let e = e.as_mapping().ok_or_else(|| src.err(&at, "env:", "each env entry is {name: .., value: ..}"))?;
            Self::only(src, e, &["name", "value"], &at, "an env entry")?;
            let kv = (self.required(src, e, "name", &at)?, self.required(src, e, "value", &at)?);
            check_env(src, &at, "env", &kv)?;
            env.push(kv);
        }
        // launch splits `args` (and launch_ros `ros_args`) as a POSIX shell would, quotes
        // and backslashes included (ExecuteProcess._parse_cmdline, shlex.split).
        let split = |key: &str| -> Result<Vec<String>, LaunchError> {
            match self.attr(src, m, key, at)? {
                None => Ok(Vec::new()),
                Some(text) => shlex::split(&text).ok_or_else(|| src.err(at, &format!("{key}:"), format!("{key} has an unclosed quote or a trailing backslash: {text}"))),
            }
        };
        let args = split("args")?;
        ros_args.extend(split("ros_args")?);
        // launch's ExecuteLocal takes OVERRIDE_LAUNCH_PROCESS_OUTPUT over the attribute.
        let output = match std::env::var("OVERRIDE_LAUNCH_PROCESS_OUTPUT").ok().or(self.attr(src, m, "output", at)?) {
            None => Output::default(),
            Some(o) => Output::parse(&o).ok_or_else(|| src.err(at, "output:", format!("output must be {}, got '{o}'", Output::NAMES)))?,
        };
        // The frontend takes `on_exit: shutdown` and no other action, unsubstituted
        // (launch/actions/execute_process.py, ExecuteProcess.parse).
        let shutdown_on_exit = match m.get("on_exit") {
            None => false,
            Some(Value::String(s)) if s == "shutdown" => true,
            Some(v) => return Err(src.err(at, "on_exit:", format!("on_exit must be shutdown (the only on_exit action of launch's frontend), got {}", scalar_text(v).map_or_else(|| kind(v).to_string(), |t| format!("'{t}'"))))),
        };
        let respawn = self.flag(src, m, "respawn", at)?.unwrap_or(false);
        let delay = self.seconds(src, m, "respawn_delay", at)?.unwrap_or(0.0);
        let respawn_max_retries = match self.attr(src, m, "respawn_max_retries", at)? {
            None => None,
            Some(t) => match t.trim().parse::<i64>() {
                Ok(n) if n < 0 => None,
                Ok(n) => Some(u32::try_from(n).unwrap_or(u32::MAX)),
                Err(_) => return Err(src.err(at, "respawn_max_retries:", format!("respawn_max_retries must be an integer (negative: without end), got '{t}'"))),
            },
        };
        let global = |k: &str| self.scope.vars.get(k).and_then(|v| v.trim().parse::<f64>().ok()).filter(|t| t.is_finite() && (0.0..=MAX_SECONDS).contains(t));
        let stop = StopTimeouts {
            sigterm_timeout_s: self.seconds(src, m, "sigterm_timeout", at)?.or(global("sigterm_timeout")).unwrap_or(DEFAULT_STOP_TIMEOUT_S),
            sigkill_timeout_s: self.seconds(src, m, "sigkill_timeout", at)?.or(global("sigkill_timeout")).unwrap_or(DEFAULT_STOP_TIMEOUT_S),
        };
        self.plan.nodes.push(NodeSpec { exec, path, name, namespace, args, ros_args, env, respawn_delay_s: respawn.then_some(delay), respawn_max_retries, shutdown_on_exit, stop, output });
        Ok(())
    }

    /// A number of seconds from 0 to `MAX_SECONDS` (`respawn_delay`, `sigterm_timeout`,
    /// `sigkill_timeout`).
    fn seconds(&self, src: &Source, m: &Mapping, key: &str, at: &str) -> Result<Option<f64>, LaunchError> {
        match self.attr(src, m, key, at)? {
            None => Ok(None),
            Some(t) => t.trim().parse::<f64>().ok().filter(|d| d.is_finite() && (0.0..=MAX_SECONDS).contains(d)).map(Some).ok_or_else(|| src.err(at, &format!("{key}:"), format!("{key} must be a number of seconds from 0 to {MAX_SECONDS} (a day), got '{t}'"))),
        }
    }

    /// The node's `param` entries as `--ros-args`, applied in the order written, later ones
    /// winning, as launch_ros applies them: it turns each `{name, value}` into a parameter
    /// file of its own and passes every file in order (Node._perform_substitutions,
    /// `_create_params_file_from_dict`), and rcl applies `--params-file`s in order and every
    /// `-p` after them. So a value written after the node's last `from:` file is a `-p` (the
    /// same outcome, and it shows on the command line), and values written before a `from:`
    /// file go into a generated parameter file at their place.
    fn parameters(&self, src: &Source, m: &Mapping, at: &str) -> Result<Vec<String>, LaunchError> {
        enum Entry {
            File(PathBuf),
            Values(Vec<(String, String)>),
        }
        let mut entries = Vec::new();
        for (k, p) in m.get("param").and_then(Value::as_sequence).into_iter().flatten().enumerate() {
            let at = format!("{at}.param[{k}]");
            let p = p.as_mapping().ok_or_else(|| src.err(&at, "param:", "each param is {name: .., value: ..} or {from: FILE}"))?;
            if let Some(from) = self.attr(src, p, "from", &at)? {
                Self::only(src, p, &["from"], &at, "a parameter file entry")?;
                let f = PathBuf::from(&from);
                if !f.exists() {
                    return Err(LaunchError::ParamFile { path: src.path.clone(), line: src.line_of(&from_raw(p)), at, file: f });
                }
                entries.push(Entry::File(f));
            } else {
                Self::only(src, p, &["name", "value"], &at, "a parameter")?;
                let pname = self.required(src, p, "name", &at)?;
                let value = p.get("value").ok_or_else(|| src.err(&at, &pname, format!("parameter '{pname}' has no value")))?;
                let mut flat = Vec::new();
                self.param_values(src, &pname, value, &at, &mut flat)?;
                match entries.last_mut() {
                    Some(Entry::Values(v)) => v.extend(flat),
                    _ => entries.push(Entry::Values(flat)),
                }
            }
        }
        let last_file = entries.iter().rposition(|e| matches!(e, Entry::File(_)));
        let mut out = Vec::new();
        for (k, e) in entries.into_iter().enumerate() {
            match e {
                Entry::File(f) => out.extend(["--params-file".to_string(), f.display().to_string()]),
                Entry::Values(v) if last_file.is_some_and(|l| k < l) => {
                    let f = values_file(&v).map_err(|e| src.err(at, "param:", format!("cannot write the parameter file for the values before a later `from:` file: {e}")))?;
                    out.extend(["--params-file".to_string(), f.display().to_string()]);
                }
                Entry::Values(v) => out.extend(v.into_iter().flat_map(|(k, v)| ["-p".to_string(), format!("{k}:={v}")])),
            }
        }
        Ok(out)
    }

    /// Flattens `{name: a, value: {b: 1}}` into `a.b := 1`, substituting every scalar.
    fn param_values(&self, src: &Source, prefix: &str, v: &Value, at: &str, out: &mut Vec<(String, String)>) -> Result<(), LaunchError> {
        let leaf = |v: &Value| -> Result<String, LaunchError> {
            match v {
                Value::String(s) => self.expand(src, s, at),
                Value::Bool(b) => Ok(b.to_string()),
                Value::Number(n) => Ok(n.to_string()),
                other => Err(src.err(at, prefix, format!("parameter '{prefix}' must be a scalar, a list of scalars or a group, got {}", kind(other)))),
            }
        };
        match v {
            Value::Mapping(m) => {
                for (k, v) in m {
                    let k = k.as_str().ok_or_else(|| src.err(at, prefix, format!("parameter names under '{prefix}' must be text")))?;
                    self.param_values(src, &format!("{prefix}.{k}"), v, at, out)?;
                }
            }
            Value::Sequence(items) => {
                let parts: Result<Vec<String>, LaunchError> = items.iter().map(leaf).collect();
                out.push((prefix.to_string(), format!("[{}]", parts?.join(", "))));
            }
            other => out.push((prefix.to_string(), leaf(other)?)),
        }
        Ok(())
    }
}

fn from_raw(p: &Mapping) -> String {
    p.get("from").and_then(scalar_text).unwrap_or_default()
}

/// `ns` under `base` (absolute or empty): an absolute `ns` replaces `base`, trailing slashes
/// go, and the result is absolute (launch_ros `utilities/namespace_utils.py`:
/// `make_namespace_absolute(prefix_namespace(base, ns))`, as PushRosNamespace.execute and
/// Node._perform_substitutions apply them, after substitution).
fn push_namespace(base: &str, ns: &str) -> String {
    let combined = if base.is_empty() || ns.starts_with('/') {
        ns.to_string()
    } else if ns.is_empty() {
        base.to_string()
    } else {
        format!("{}/{ns}", base.trim_end_matches('/'))
    };
    let combined = combined.trim_end_matches('/');
    if combined.starts_with('/') {
        combined.to_string()
    } else {
        format!("/{combined}")
    }
}

/// A parameter file holding `values` (`a.b := v` nested as `a: {b: v}`) for every node
/// (`/**`), each value read as YAML as `-p` reads it, an empty one as an empty text. Named by
/// its content in the temporary directory (launch_ros writes `launch_params_*` there too).
fn values_file(values: &[(String, String)]) -> std::io::Result<PathBuf> {
    use std::hash::{Hash, Hasher};
    let mut params = Mapping::new();
    for (name, text) in values {
        let v = if text.is_empty() { Value::String(String::new()) } else { serde_yaml::from_str(text).unwrap_or_else(|_| Value::String(text.clone())) };
        let mut keys: Vec<&str> = name.split('.').collect();
        let leaf = keys.pop().unwrap_or_default();
        let mut at = &mut params;
        for k in keys {
            let slot = at.entry(Value::String(k.to_string())).or_insert_with(|| Value::Mapping(Mapping::new()));
            if !slot.is_mapping() {
                *slot = Value::Mapping(Mapping::new());
            }
            at = slot.as_mapping_mut().expect("made a mapping above");
        }
        at.insert(Value::String(leaf.to_string()), v);
    }
    let mut node = Mapping::new();
    node.insert("ros__parameters".into(), Value::Mapping(params));
    let mut doc = Mapping::new();
    doc.insert("/**".into(), Value::Mapping(node));
    let text = serde_yaml::to_string(&doc).map_err(std::io::Error::other)?;
    let mut h = std::collections::hash_map::DefaultHasher::new();
    text.hash(&mut h);
    let path = std::env::temp_dir().join(format!("launch_params_{:016x}.yaml", h.finish()));
    if std::fs::read_to_string(&path).ok().as_deref() != Some(text.as_str()) {
        // Written whole, then moved into place: a reader never sees half a file.
        static WRITES: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let part = path.with_extension(format!("{}-{}.part", std::process::id(), WRITES.fetch_add(1, std::sync::atomic::Ordering::Relaxed)));
        std::fs::write(&part, &text)?;
        std::fs::rename(&part, &path)?;
    }
    Ok(path)
}

fn load_source(path: &Path) -> Result<Source, LaunchError> {
    let text = input_file::read_yaml(path, "launch file", input_file::limits::CONFIG)?;
    Ok(source_of(&text, path))
}

fn source_of(text: &str, path: &Path) -> Source {
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let dir = std::fs::canonicalize(dir).unwrap_or_else(|_| dir.to_path_buf());
    Source { path: path.to_path_buf(), dir, text: text.to_string() }
}

impl LaunchPlan {
    /// Reads and expands the launch file at `path`; `overrides` set launch arguments.
    pub fn load(path: &Path, overrides: &[(String, String)]) -> Result<LaunchPlan, LaunchError> {
        let text = input_file::read_yaml(path, "launch file", input_file::limits::CONFIG)?;
        LaunchPlan::parse(&text, path, overrides)
    }

    /// Expands launch-file text read from `path` (whose directory `$(dirname)` names).
    pub fn parse(text: &str, path: &Path, overrides: &[(String, String)]) -> Result<LaunchPlan, LaunchError> {
        if let Err(line) = input_file::yaml_depth_ok(text) {
            return Err(LaunchError::Entry { path: path.to_path_buf(), line: Some(line), at: "launch".into(), why: format!("the YAML nests deeper than {} levels", input_file::MAX_YAML_DEPTH) });
        }
        let src = source_of(text, path);
        let mut w = Walker { scope: Scope::default(), declared: Vec::new(), plan: LaunchPlan::default(), depth: 0, includes: 0 };
        // Command-line values are launch configurations before anything runs, as in ros2 launch.
        for (k, v) in overrides {
            w.scope.vars.insert(k.clone(), v.clone());
        }
        w.document(&src)?;
        if let Some((name, _)) = overrides.iter().find(|(k, _)| !w.declared.contains(k) && !GLOBAL_CONFIGURATIONS.contains(&k.as_str())) {
            let mut declared = w.declared.clone();
            declared.sort();
            declared.dedup();
            return Err(LaunchError::UnknownArg { path: path.to_path_buf(), name: name.clone(), declared: declared.join(", ") });
        }
        if w.plan.nodes.is_empty() {
            return Err(LaunchError::NoNodes { path: path.to_path_buf() });
        }
        for name in &w.declared {
            if let Some(v) = w.scope.vars.get(name) {
                w.plan.args.insert(name.clone(), v.clone());
            }
        }
        Ok(w.plan)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("launch-test-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::canonicalize(dir).unwrap()
    }

    fn joined(n: &NodeSpec) -> String {
        n.command_line().join(" ")
    }

    /// The parameter files the launcher wrote for `n` (values written before a `from:` file).
    fn generated_files(n: &NodeSpec) -> Vec<String> {
        n.ros_args.iter().filter(|a| a.contains("/launch_params_")).cloned().collect()
    }

    #[test]
    fn parses_args_params_and_remaps() {
        let dir = scratch("parse");
        std::fs::write(dir.join("p.yaml"), "/**:\n  ros__parameters:\n    preset: iarc\n").unwrap();
        let text = "launch:\n  - arg: {name: seed, default: '3'}\n  - arg: {name: label, default: 'run-$(var seed)'}\n  - set_env: {name: ROS_AUTOMATIC_DISCOVERY_RANGE, value: LOCALHOST}\n  - node:\n      exec: sim_plant\n      name: plant\n      namespace: /team\n      param:\n        - {name: seed, value: $(var seed)}\n        - {name: tag, value: $(var label)}\n        - {name: sensor, value: {sigma_heading: 0.5, sigma_pos: 0.1}}\n        - {from: $(dirname)/p.yaml}\n      remap:\n        - {from: /planner/setpoint, to: /px4/setpoint}\n";
        let f = LaunchPlan::parse(text, &dir.join("x.yaml"), &[("seed".into(), "9".into())]).unwrap();
        assert_eq!(f.env, vec![("ROS_AUTOMATIC_DISCOVERY_RANGE".to_string(), "LOCALHOST".to_string())]);
        let joined = joined(&f.nodes[0]);
        assert!(joined.contains("-r __node:=plant -r __ns:=/team"), "{joined}");
        // The values come before the file: they are a parameter file of their own, in front of it.
        let generated = generated_files(&f.nodes[0]);
        assert_eq!(generated.len(), 1, "{joined}");
        let text = std::fs::read_to_string(&generated[0]).unwrap();
        assert_eq!(text, "/**:\n  ros__parameters:\n    seed: 9\n    tag: run-9\n    sensor:\n      sigma_heading: 0.5\n      sigma_pos: 0.1\n", "a default sees the arguments before it; dotted names nest");
        assert!(joined.contains(&format!("--params-file {} --params-file {}", generated[0], dir.join("p.yaml").display())), "{joined}");
        assert!(joined.contains("-r /planner/setpoint:=/px4/setpoint"), "{joined}");
        std::fs::remove_dir_all(&dir).ok();
    }

    /// launch_ros passes a relative `from:` path on as it is, so it is found from the
    /// working directory, not beside the launch file.
    #[test]
    fn parameter_file_paths_resolve_like_launch_ros() {
        let dir = scratch("paths");
        std::fs::create_dir_all(dir.join("params")).unwrap();
        std::fs::write(dir.join("params/p.yaml"), "/**:\n  ros__parameters: {}\n").unwrap();
        let text = "launch:\n  - node: {exec: x, param: [{from: params/p.yaml}]}\n";
        let e = LaunchPlan::parse(text, &dir.join("l.yaml"), &[]).unwrap_err().to_string();
        assert!(e.contains("params/p.yaml does not exist") && e.contains("$(dirname)") && e.contains("line 2"), "beside the launch file is not where launch_ros looks: {e}");
        let ok = LaunchPlan::parse("launch:\n  - node: {exec: x, param: [{from: $(dirname)/params/p.yaml}]}\n", &dir.join("l.yaml"), &[]).unwrap();
        assert!(joined(&ok.nodes[0]).contains(&format!("--params-file {}/params/p.yaml", dir.display())));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn if_and_unless_choose_entries() {
        let dir = scratch("cond");
        let text = "launch:\n  - arg: {name: with_b, default: 'false'}\n  - node: {exec: a}\n  - node: {exec: b, if: $(var with_b)}\n  - node: {exec: c, unless: $(var with_b)}\n  - group: {if: '1', children: [{node: {exec: d}}]}\n  - let: {name: x, value: 'TRUE', if: 'false'}\n";
        let execs = |o: &[(String, String)]| LaunchPlan::parse(text, &dir.join("c.yaml"), o).unwrap().nodes.iter().map(|n| n.exec.clone()).collect::<Vec<_>>();
        assert_eq!(execs(&[]), ["a", "c", "d"]);
        assert_eq!(execs(&[("with_b".into(), "True".into())]), ["a", "b", "d"]);
        let e = LaunchPlan::parse("launch:\n  - node: {exec: a, if: maybe}\n", &dir.join("c.yaml"), &[]).unwrap_err().to_string();
        assert!(e.contains("'if' must be true or false") && e.contains("maybe") && e.contains("line 2"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn groups_push_namespaces_and_scope_lets_remaps_and_env() {
        let dir = scratch("group");
        let text = "launch:\n  - let: {name: v, value: outer}\n  - group:\n      - push_ros_namespace: {namespace: uav1}\n      - let: {name: v, value: inner}\n      - set_remap: {from: /clock, to: /uav1/clock}\n      - set_env: {name: K, value: '1'}\n      - node: {exec: a, param: [{name: v, value: $(var v)}]}\n      - node: {exec: b, namespace: cam}\n      - node: {exec: c, namespace: /abs}\n  - node: {exec: d, param: [{name: v, value: $(var v)}]}\n  - group: {scoped: false, children: [{push-ros-namespace: {namespace: leak}}]}\n  - node: {exec: e}\n";
        let p = LaunchPlan::parse(text, &dir.join("g.yaml"), &[]).unwrap();
        let ns: Vec<&str> = p.nodes.iter().map(|n| n.namespace.as_str()).collect();
        assert_eq!(ns, ["/uav1", "/uav1/cam", "/abs", "/", "/leak"]);
        assert!(joined(&p.nodes[0]).contains("-p v:=inner") && joined(&p.nodes[0]).contains("-r /clock:=/uav1/clock"), "{}", joined(&p.nodes[0]));
        assert_eq!(p.nodes[0].env, vec![("K".to_string(), "1".to_string())]);
        assert!(joined(&p.nodes[3]).contains("-p v:=outer") && !joined(&p.nodes[3]).contains("/uav1/clock"), "a scoped group's let and remap end with it: {}", joined(&p.nodes[3]));
        assert!(p.nodes[3].env.is_empty());
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn includes_take_their_arguments_and_find_files_by_dirname() {
        let dir = scratch("include");
        std::fs::create_dir_all(dir.join("sub")).unwrap();
        std::fs::write(dir.join("sub/inner.yaml"), "launch:\n  - arg: {name: seed, default: '1'}\n  - arg: {name: mode, default: plain}\n  - node: {exec: n, name: n$(var seed), param: [{name: mode, value: $(var mode)}, {name: here, value: $(dirname)}]}\n").unwrap();
        let text = "launch:\n  - group:\n      - push_ros_namespace: {namespace: a}\n      - include: {file: $(dirname)/sub/inner.yaml, arg: [{name: seed, value: '7'}]}\n  - group:\n      - push_ros_namespace: {namespace: b}\n      - include: {file: $(dirname)/sub/inner.yaml}\n";
        let p = LaunchPlan::parse(text, &dir.join("top.yaml"), &[("mode".into(), "fast".into())]).unwrap();
        assert_eq!(p.nodes.iter().map(|n| (n.name.as_str(), n.namespace.as_str())).collect::<Vec<_>>(), [("n7", "/a"), ("n1", "/b")], "the first include's seed does not reach the second");
        let j = joined(&p.nodes[0]);
        assert!(j.contains("-p mode:=fast"), "a command-line argument reaches an included file's arg: {j}");
        assert!(j.contains(&format!("-p here:={}", dir.join("sub").display())), "$(dirname) is the included file's directory: {j}");
        std::fs::write(dir.join("self.yaml"), "launch:\n  - include: {file: $(dirname)/self.yaml}\n").unwrap();
        let e2 = LaunchPlan::load(&dir.join("self.yaml"), &[]).unwrap_err().to_string();
        assert!(e2.contains("nest deeper"), "{e2}");
        let e = LaunchPlan::parse("launch:\n  - include: {file: /surely/missing.yaml}\n", &dir.join("t.yaml"), &[]).unwrap_err().to_string();
        assert!(e.contains("included: cannot read launch file /surely/missing.yaml") && e.contains("line 2"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn node_args_ros_args_env_and_respawn() {
        let dir = scratch("node");
        let text = "launch:\n  - node:\n      exec: a\n      args: '--verbose  extra'\n      ros_args: '--log-level debug'\n      env: [{name: X, value: '2'}]\n      respawn: 'true'\n      respawn_delay: 1.5\n      output: screen\n  - node: {exec: b}\n";
        let p = LaunchPlan::parse(text, &dir.join("n.yaml"), &[]).unwrap();
        let a = &p.nodes[0];
        assert_eq!(a.args, ["--verbose", "extra"]);
        assert!(a.command_line().join(" ").starts_with("--verbose extra --ros-args -r __node:=a"), "{:?}", a.command_line());
        assert!(a.ros_args.ends_with(&["--log-level".to_string(), "debug".to_string()]), "{:?}", a.ros_args);
        assert_eq!(a.env, vec![("X".to_string(), "2".to_string())]);
        assert_eq!(a.respawn_delay_s, Some(1.5));
        assert_eq!(p.nodes[1].respawn_delay_s, None);
        let e = LaunchPlan::parse("launch:\n  - node: {exec: a, respawn_delay: soon}\n", &dir.join("n.yaml"), &[]).unwrap_err().to_string();
        assert!(e.contains("respawn_delay must be a number of seconds from 0 to 86400"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn find_pkg_share_looks_in_the_ament_index() {
        let dir = scratch("ament");
        std::fs::create_dir_all(dir.join("share/ament_index/resource_index/packages")).unwrap();
        std::fs::write(dir.join("share/ament_index/resource_index/packages/shepherd_msgs"), "").unwrap();
        // Only this test touches AMENT_PREFIX_PATH.
        std::env::set_var("AMENT_PREFIX_PATH", format!("/surely/not/here:{}", dir.display()));
        let p = LaunchPlan::parse("launch:\n  - node: {exec: a, param: [{name: share, value: $(find-pkg-share shepherd_msgs)}]}\n", &dir.join("f.yaml"), &[]).unwrap();
        assert!(joined(&p.nodes[0]).contains(&format!("-p share:={}/share/shepherd_msgs", dir.display())));
        let e = LaunchPlan::parse("launch:\n  - node: {exec: a, param: [{name: s, value: $(find-pkg-share nope_pkg)}]}\n", &dir.join("f.yaml"), &[]).unwrap_err().to_string();
        assert!(e.contains("package 'nope_pkg' not found") && e.contains("line 2"), "{e}");
        // A substitution inside a substitution: the issue's `$(find-pkg-share $(var p))`,
        // the shape of launch's test_nested_substitutions.
        let p = LaunchPlan::parse("launch:\n  - arg: {name: p, default: shepherd_msgs}\n  - node: {exec: a, param: [{name: share, value: '$(find-pkg-share $(var p))/launch'}, {name: prefix, value: $(find-pkg-prefix $(var p))}]}\n", &dir.join("f.yaml"), &[]).unwrap();
        assert!(joined(&p.nodes[0]).contains(&format!("-p share:={}/share/shepherd_msgs/launch -p prefix:={}", dir.display(), dir.display())), "{}", joined(&p.nodes[0]));
        // `pkg` + `exec`: the executable under <prefix>/lib/<pkg>/ (launch_ros's
        // ExecutableInPackage, as `<node pkg="demo_nodes_cpp" exec="talker"/>` in its docs).
        let libexec = dir.join("lib/shepherd_msgs");
        std::fs::create_dir_all(&libexec).unwrap();
        std::fs::write(libexec.join("talker"), "#!/bin/sh\n").unwrap();
        std::fs::set_permissions(libexec.join("talker"), std::os::unix::fs::PermissionsExt::from_mode(0o755)).unwrap();
        std::fs::write(libexec.join("notes.txt"), "").unwrap();
        let p = LaunchPlan::parse("launch:\n  - node: {pkg: shepherd_msgs, exec: talker}\n  - node: {exec: sim_plant}\n  - node: {exec: x, args: $(exec-in-pkg talker shepherd_msgs)}\n", &dir.join("f.yaml"), &[]).unwrap();
        assert_eq!(p.nodes[0].path.as_deref(), Some(libexec.join("talker").as_path()));
        assert_eq!(p.nodes[0].exec, "talker", "tools still know the node by its executable's name");
        assert_eq!(p.nodes[1].path, None, "without pkg, found beside the launcher or on PATH");
        assert_eq!(p.nodes[2].args, [libexec.join("talker").display().to_string()]);
        let err = |text: &str| LaunchPlan::parse(text, &dir.join("f.yaml"), &[]).unwrap_err().to_string();
        let e = err("launch:\n  - node: {exec: a}\n  - node: {pkg: shepherd_msgs, exec: notes.txt}\n");
        assert!(e.contains("executable 'notes.txt' not found on the libexec directory") && e.contains("line 3"), "not executable: {e}");
        let e = err("launch:\n  - node: {pkg: nope_pkg, exec: talker}\n");
        assert!(e.contains("package 'nope_pkg' not found") && e.contains("line 2"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }

    /// ros2/launch#620, #801: IncludeLaunchDescription pushes no scope, so an included
    /// file's arguments, lets, set_env, set_remap and push_ros_namespace stay set after the
    /// include (launch/actions/include_launch_description.py, `execute`); a group around the
    /// include scopes it (the pattern launch_ros's docs give for a namespaced include).
    #[test]
    fn includes_are_not_scoped_as_in_launch() {
        let dir = scratch("unscoped");
        std::fs::write(dir.join("inner.yaml"), "launch:\n  - arg: {name: robot, default: r1}\n  - let: {name: inner_let, value: from_inner}\n  - set_env: {name: INNER_ENV, value: '1'}\n  - set_remap: {from: /clock, to: /sim/clock}\n  - push_ros_namespace: {namespace: pushed}\n  - node: {exec: inner}\n").unwrap();
        let text = "launch:\n  - include: {file: $(dirname)/inner.yaml, arg: [{name: robot, value: r7}, {name: other, value: '$(var robot)-b'}]}\n  - node: {exec: after, param: [{name: l, value: $(var inner_let)}, {name: r, value: $(var robot)}, {name: o, value: $(var other)}]}\n  - group:\n      - include: {file: $(dirname)/inner.yaml}\n  - node: {exec: last}\n";
        let p = LaunchPlan::parse(text, &dir.join("top.yaml"), &[]).unwrap();
        let after = &p.nodes[1];
        assert_eq!(after.namespace, "/pushed", "the included push_ros_namespace goes on");
        let j = joined(after);
        assert!(j.contains("-p l:=from_inner -p r:=r7 -p o:=r7-b"), "the include's arguments and lets go on, each argument set before the next is read: {j}");
        assert!(j.contains("-r /clock:=/sim/clock"), "{j}");
        assert_eq!(after.env, vec![("INNER_ENV".to_string(), "1".to_string())]);
        let last = &p.nodes[3];
        assert_eq!((p.nodes[2].namespace.as_str(), last.namespace.as_str()), ("/pushed/pushed", "/pushed"), "the grouped include's namespace ends with its group");
        std::fs::remove_dir_all(&dir).ok();
    }

    /// launch_ros turns each `{name, value}` into a parameter file and passes every entry in
    /// the order written (Node._perform_substitutions), so a later entry wins whether it is a
    /// file or a value; the entry list is the shape of launch_ros's frontend test
    /// (test/test_launch_ros/frontend/test_node_frontend.py: `param` with `from` and values).
    #[test]
    fn parameters_apply_in_the_order_written() {
        let dir = scratch("order");
        std::fs::write(dir.join("p.yaml"), "/**:\n  ros__parameters:\n    a: from_file\n    b: from_file\n    c: from_file\n").unwrap();
        let text = format!("launch:\n  - node:\n      exec: x\n      param:\n        - {{name: a, value: before}}\n        - {{name: empty, value: ''}}\n        - {{from: {f}}}\n        - {{name: b, value: after}}\n        - {{name: n, value: {{k: 3}}}}\n", f = dir.join("p.yaml").display());
        let p = LaunchPlan::parse(&text, &dir.join("o.yaml"), &[]).unwrap();
        // What the node resolves, the way rcl does: files in order, then every -p.
        let mut resolved = BTreeMap::new();
        let mut args = p.nodes[0].ros_args.iter();
        let mut overrides = Vec::new();
        while let Some(a) = args.next() {
            match a.as_str() {
                "--params-file" => {
                    let doc: Value = serde_yaml::from_str(&std::fs::read_to_string(args.next().unwrap()).unwrap()).unwrap();
                    for (k, v) in doc["/**"]["ros__parameters"].as_mapping().unwrap() {
                        resolved.insert(k.as_str().unwrap().to_string(), serde_yaml::to_string(v).unwrap().trim().to_string());
                    }
                }
                "-p" => overrides.push(args.next().unwrap().split_once(":=").map(|(k, v)| (k.to_string(), v.to_string())).unwrap()),
                _ => {}
            }
        }
        resolved.extend(overrides);
        assert_eq!(resolved["a"], "from_file", "a file written after a value wins over it");
        assert_eq!(resolved["b"], "after", "a value written after a file wins over it");
        assert_eq!(resolved["c"], "from_file");
        assert_eq!(resolved["empty"], "''", "an empty value stays an empty text");
        assert_eq!(resolved["n.k"], "3");
        std::fs::remove_dir_all(&dir).ok();
    }

    /// launch's SetEnvironmentVariable writes the launch context's environment, which a later
    /// EnvironmentVariable substitution reads (launch/actions/set_environment_variable.py,
    /// launch/substitutions/environment_variable.py); a scoped group restores it.
    #[test]
    fn set_env_is_seen_by_later_env_substitutions() {
        let dir = scratch("setenv");
        let text = "launch:\n  - set_env: {name: SHEPHERD_TEST_DOMAIN, value: '7'}\n  - group:\n      - set_env: {name: SHEPHERD_TEST_DOMAIN, value: '8'}\n      - node: {exec: a, args: 'd$(env SHEPHERD_TEST_DOMAIN)'}\n  - node: {exec: b, args: 'd$(env SHEPHERD_TEST_DOMAIN) $(env SHEPHERD_TEST_UNSET none) $(env HOME)'}\n";
        let p = LaunchPlan::parse(text, &dir.join("e.yaml"), &[]).unwrap();
        assert_eq!(p.nodes[0].args, ["d8"]);
        assert_eq!(p.nodes[1].args, ["d7", "none", &std::env::var("HOME").unwrap()], "the group's set_env ends with it; unset ones fall back to the launcher's environment");
        std::fs::remove_dir_all(&dir).ok();
    }

    /// Nested substitutions, quotes and `\$` escapes in launch files (launch's grammar.lark
    /// and test_substitutions.py: test_nested_substitutions, test_escaped_characters).
    #[test]
    fn substitutions_nest_quote_and_escape() {
        let dir = scratch("nest");
        let text = "launch:\n  - arg: {name: which, default: seed}\n  - arg: {name: seed, default: '4'}\n  - node:\n      exec: a\n      param:\n        - {name: nested, value: '$(var $(var which))'}\n        - {name: escaped, value: 'cost \\$(var seed)'}\n        - {name: quoted, value: \"$(var missing 'no value')\"}\n        - {name: with_default, value: $(var missing $(var seed))}\n        - {name: file, value: $(filename)}\n";
        let p = LaunchPlan::parse(text, &dir.join("s.yaml"), &[]).unwrap();
        let j = joined(&p.nodes[0]);
        assert!(j.contains("-p nested:=4 -p escaped:=cost $(var seed) -p quoted:=no value -p with_default:=4"), "{j}");
        assert!(j.contains(&format!("-p file:={}", dir.join("s.yaml").display())), "{j}");
        let e = LaunchPlan::parse("launch:\n  - node: {exec: a}\n  - node: {exec: '$(var x'}\n", &dir.join("s.yaml"), &[]).unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("not closed"), "{e}");
        let e = LaunchPlan::parse("launch:\n  - node: {exec: '$(env A B C)'}\n", &dir.join("s.yaml"), &[]).unwrap_err().to_string();
        assert!(e.contains("$(env) takes 1 or 2 arguments, got 3"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }

    /// An absolute namespace replaces the pushed ones whether it is written or substituted
    /// (launch_ros utilities/namespace_utils.py, `prefix_namespace('my_ns', '/original_ns')`
    /// is '/original_ns'; PushRosNamespace.execute substitutes first).
    #[test]
    fn absolute_namespaces_from_substitutions_replace_the_pushed_ones() {
        let dir = scratch("absns");
        let text = "launch:\n  - arg: {name: ns, default: /x}\n  - arg: {name: rel, default: b}\n  - group:\n      - push_ros_namespace: {namespace: uav1}\n      - push_ros_namespace: {namespace: $(var ns)}\n      - node: {exec: a}\n      - node: {exec: b, namespace: $(var rel)}\n  - group:\n      - push_ros_namespace: {namespace: uav2}\n      - push_ros_namespace: {namespace: $(var rel)/}\n      - node: {exec: c, namespace: '/$(var rel)'}\n      - node: {exec: d}\n";
        let p = LaunchPlan::parse(text, &dir.join("n.yaml"), &[]).unwrap();
        let ns: Vec<&str> = p.nodes.iter().map(|n| n.namespace.as_str()).collect();
        assert_eq!(ns, ["/x", "/x/b", "/b", "/uav2/b"]);
        std::fs::remove_dir_all(&dir).ok();
    }

    /// `$(eval)` in a condition, as the "Using Substitutions" tutorial writes it
    /// (docs.ros.org, Tutorials/Intermediate/Launch/Using-Substitutions:
    /// `$(eval '$(var new_background_r) == 200 and $(var use_provided_red)')`).
    #[test]
    fn eval_decides_conditions_and_values() {
        let dir = scratch("eval");
        let text = "launch:\n  - arg: {name: new_background_r, default: '200'}\n  - arg: {name: use_provided_red, default: 'False'}\n  - node:\n      exec: turtlesim_node\n      if: \"$(eval '$(var new_background_r) == 200 and $(var use_provided_red)')\"\n  - node: {exec: other, args: \"$(eval '$(var new_background_r) / 2')\"}\n";
        let execs = |o: &[(String, String)]| LaunchPlan::parse(text, &dir.join("t.yaml"), o).unwrap().nodes.iter().map(|n| (n.exec.clone(), n.args.join(" "))).collect::<Vec<_>>();
        assert_eq!(execs(&[]), [("other".to_string(), "100.0".to_string())]);
        assert_eq!(execs(&[("use_provided_red".into(), "True".into())])[0].0, "turtlesim_node");
        let e = LaunchPlan::parse("launch:\n  - node: {exec: a}\n  - node: {exec: b, if: \"$(eval '__import__(1)')\"}\n", &dir.join("t.yaml"), &[]).unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("cannot evaluate '__import__(1)'") && e.contains("function calls are not supported"), "{e}");
        let e = LaunchPlan::parse("launch:\n  - node: {exec: \"$(eval '1' 'os')\"}\n", &dir.join("t.yaml"), &[]).unwrap_err().to_string();
        assert!(e.contains("cannot import 'os'"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }

    /// The process attributes of launch's ExecuteProcess.parse (launch/actions/execute_process.py):
    /// `on_exit: shutdown` only, `sigterm_timeout` / `sigkill_timeout` (default: the launch
    /// configurations of those names, else 5 s), `output` (default `log`), `respawn_max_retries`.
    #[test]
    fn process_attributes_are_read_as_launch_reads_them() {
        let dir = scratch("process");
        let text = "launch:\n  - node: {exec: a, on_exit: shutdown, output: screen, sigterm_timeout: 1.5, sigkill_timeout: '0.5', respawn: 'true', respawn_max_retries: 2}\n  - node: {exec: b}\n";
        let p = LaunchPlan::parse(text, &dir.join("p.yaml"), &[]).unwrap();
        let (a, b) = (&p.nodes[0], &p.nodes[1]);
        assert!(a.shutdown_on_exit && !b.shutdown_on_exit);
        assert_eq!((a.output, b.output), (Output::Screen, Output::Log));
        assert_eq!(a.stop, StopTimeouts { sigterm_timeout_s: 1.5, sigkill_timeout_s: 0.5 });
        assert_eq!(b.stop, StopTimeouts { sigterm_timeout_s: 5.0, sigkill_timeout_s: 5.0 });
        assert_eq!((a.respawn_max_retries, b.respawn_max_retries), (Some(2), None));
        // `ros2 launch FILE sigterm_timeout:=2` sets every process's default, declared or not.
        let p = LaunchPlan::parse(text, &dir.join("p.yaml"), &[("sigterm_timeout".into(), "2".into())]).unwrap();
        assert_eq!(p.nodes[1].stop.sigterm_timeout_s, 2.0);
        let err = |t: &str| LaunchPlan::parse(t, &dir.join("p.yaml"), &[]).unwrap_err().to_string();
        let e = err("launch:\n  - node: {exec: a}\n  - node: {exec: b, on_exit: restart}\n");
        assert!(e.contains("on_exit must be shutdown") && e.contains("'restart'") && e.contains("line 3"), "{e}");
        let e = err("launch:\n  - node: {exec: a, required: true}\n");
        assert!(e.contains("on_exit: shutdown"), "{e}");
        let e = err("launch:\n  - node: {exec: a, output: file}\n");
        assert!(e.contains("output must be screen, log, both, own_log or full, got 'file'"), "{e}");
        let e = err("launch:\n  - node: {exec: a, sigkill_timeout: -1}\n");
        assert!(e.contains("sigkill_timeout must be a number of seconds from 0 to 86400"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn hostile_launch_files_are_refused_naming_the_problem() {
        // Hostile probe findings: each a class (bounded values, sane environment names,
        // bounded expansion and nesting, only regular files), not only its instance.
        let dir = scratch("hostile");
        let y = dir.join("y.yaml");
        let err = |text: &str| LaunchPlan::parse(text, &y, &[]).unwrap_err().to_string();
        for key in ["respawn_delay", "sigterm_timeout", "sigkill_timeout"] {
            for v in ["1e20", "-1", ".nan", "inf", "86400.5"] {
                let e = err(&format!("launch:\n  - node: {{exec: x, respawn: true, {key}: {v}}}\n"));
                assert!(e.contains(&format!("{key} must be a number of seconds from 0 to 86400")), "{key}={v}: {e}");
            }
        }
        assert!(LaunchPlan::parse("launch:\n  - node: {exec: x, respawn: true, respawn_delay: 86400}\n", &y, &[]).is_ok());
        for (name, value) in [("''", "v"), ("'A=B'", "v"), ("'A\\0'", "v"), ("OK", "'a\\0b'")] {
            for entry in [format!("  - set_env: {{name: {name}, value: {value}}}\n  - node: {{exec: x}}\n"), format!("  - node: {{exec: x, env: [{{name: {name}, value: {value}}}]}}\n")] {
                let text = format!("launch:\n{}", entry.replace("\\\\0", "\\0"));
                let text = text.replace("'A\\0'", "\"A\\0\"").replace("'a\\0b'", "\"a\\0b\"");
                let e = err(&text);
                assert!(e.contains("not empty and holds no '='"), "{text}: {e}");
            }
        }
        // args and ros_args split as a shell would (launch's shlex.split).
        let p = LaunchPlan::parse("launch:\n  - node: {exec: x, args: \"--name 'two words' \\\"q x\\\" plain\", ros_args: \"-p 'greeting:=hello there'\"}\n", &y, &[]).unwrap();
        assert_eq!(p.nodes[0].args, ["--name", "two words", "q x", "plain"]);
        assert!(p.nodes[0].ros_args.ends_with(&["-p".to_string(), "greeting:=hello there".to_string()]), "{:?}", p.nodes[0].ros_args);
        let e = err("launch:\n  - node: {exec: x, args: \"'unclosed\"}\n");
        assert!(e.contains("args has an unclosed quote"), "{e}");
        // Deep YAML is refused before it is parsed, in the file and in an include.
        let deep = format!("launch: {}{}\n", "[".repeat(100_000), "]".repeat(100_000));
        let t = std::time::Instant::now();
        let e = err(&deep);
        assert!(e.contains("nests deeper than 64"), "{e}");
        assert!(t.elapsed().as_secs() < 5, "refused before a quadratic parse");
        // Includes that fan out are stopped at MAX_INCLUDES in all (7 files of 10 includes each).
        for k in 0..7 {
            let body: String = (0..10).map(|_| format!("  - include: {{file: $(dirname)/f{}.yaml}}\n", k + 1)).collect();
            std::fs::write(dir.join(format!("f{k}.yaml")), format!("launch:\n{body}  - node: {{exec: x}}\n")).unwrap();
        }
        std::fs::write(dir.join("f7.yaml"), "launch:\n  - node: {exec: x}\n").unwrap();
        let e = LaunchPlan::load(&dir.join("f0.yaml"), &[]).unwrap_err().to_string();
        assert!(e.contains("more than 1000 includes"), "{e}");
        // A launch file that is a FIFO or a device is refused at once, not read forever.
        let fifo = dir.join("fifo.yaml");
        let _ = std::fs::remove_file(&fifo);
        assert!(std::process::Command::new("mkfifo").arg(&fifo).status().unwrap().success());
        let e = LaunchPlan::load(&fifo, &[]).unwrap_err().to_string();
        assert!(e.contains("a FIFO, not a regular file"), "{e}");
        let e = LaunchPlan::load(Path::new("/dev/zero"), &[]).unwrap_err().to_string();
        assert!(e.contains("a character device"), "{e}");
        std::fs::write(dir.join("inc.yaml"), format!("launch:\n  - include: {{file: {}}}\n  - node: {{exec: x}}\n", fifo.display())).unwrap();
        let e = LaunchPlan::load(&dir.join("inc.yaml"), &[]).unwrap_err().to_string();
        assert!(e.contains("a FIFO, not a regular file"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn errors_name_what_is_wrong_and_the_line() {
        let dir = scratch("errors");
        let y = dir.join("y.yaml");
        let err = |text: &str, o: &[(String, String)]| LaunchPlan::parse(text, &y, o).unwrap_err().to_string();
        let e = err("launch:\n  - node: {exec: x, param: [{from: missing.yaml}]}\n", &[]);
        assert!(e.contains("missing.yaml does not exist"), "{e}");
        let e = err("launch:\n  - node: {exec: x, param: [{name: a, value: $(var nope)}]}\n", &[]);
        assert!(e.contains("unknown launch argument 'nope'") && e.contains("line 2"), "{e}");
        let e = err("launch:\n  - arg: {name: seed, default: '1'}\n  - node: {exec: x}\n", &[("sed".into(), "2".into())]);
        assert!(e.contains("no argument 'sed'") && e.contains("seed"), "{e}");
        let e = err("launch:\n  - node: {exec: x}\n  - timer: {period: 1}\n", &[]);
        assert!(e.contains("unsupported launch entry 'timer'") && e.contains("line 3"), "{e}");
        let e = err("launch:\n  - node:\n      exec: x\n      nmae: y\n", &[]);
        assert!(e.contains("no attribute 'nmae'") && e.contains("line 4"), "{e}");
        let e = err("launch:\n  - arg: {name: a, default: '$(var a)'}\n  - node: {exec: x}\n", &[]);
        assert!(e.contains("unknown launch argument 'a'"), "an argument cannot use itself: {e}");
        let e = err("launch:\n  - set_env: {name: X, value: '$(env SHEPHERD_SURELY_UNSET_VARIABLE)'}\n  - node: {exec: x}\n", &[]);
        assert!(e.contains("SHEPHERD_SURELY_UNSET_VARIABLE is not set"), "{e}");
        let ok = LaunchPlan::parse("launch:\n  - set_env: {name: X, value: '$(env SHEPHERD_SURELY_UNSET_VARIABLE fallback)'}\n  - node: {exec: x}\n", &y, &[]).unwrap();
        assert_eq!(ok.env[0].1, "fallback", "$(env NAME DEFAULT) looks up NAME, not 'NAME DEFAULT'");
        let e = err("launch:\n  - node: {exec: '$(command ls)'}\n", &[]);
        assert!(e.contains("unsupported substitution '$(command)'") && e.contains("in '$(command ls)'") && e.contains("line 2"), "{e}");
        let e = err("launch:\n  - arg: {name: a, default: '1'}\n", &[]);
        assert!(e.contains("no nodes"), "{e}");
        let e = err("launch:\n  - node: {exec: x}\n  - group: {forwarding: false, children: [{node: {exec: y}}]}\n", &[]);
        assert!(e.contains("forwarding: false is not supported") && e.contains("line 3"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
