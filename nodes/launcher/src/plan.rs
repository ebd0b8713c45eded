//! From a launch file to what to start, with launch_ros's semantics for the YAML front end:
//!
//! - `arg` (a `--arg NAME:=VALUE` or an including file's value wins over the default),
//!   `let`, `set_env`, `set_remap`, `push_ros_namespace` (also spelled
//!   `push-ros-namespace`), `group` (a list of entries, or `{scoped, forwarding, children}`;
//!   a scoped group, the default, restores the launch configurations, environment, remaps
//!   and namespace when it ends), `include` (`{file, arg: [{name, value}]}`; its arguments
//!   apply to the included file only), and `node` (`exec`, `pkg`, `name`, `namespace`,
//!   `param` values or `from:` files, `remap`, `env`, `args`, `ros_args`, `respawn`,
//!   `respawn_delay`, `output`);
//! - `if:` / `unless:` on every entry ("true"/"1" or "false"/"0", any case);
//! - substitutions `$(var NAME)`, `$(env NAME [DEFAULT])`, `$(dirname)` (the directory of
//!   the file being read), `$(find-pkg-share PKG)` (found through `AMENT_PREFIX_PATH`, as
//!   ament_index does);
//! - relative paths (`from:`, `include: file:`) are taken from the working directory, as
//!   launch_ros passes them on; write `$(dirname)/...` for a path beside the launch file.
//!
//! Anything else is refused with an error naming the file, the line and the entry.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde_yaml::{Mapping, Value};

/// One node to start.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NodeSpec {
    pub exec: String,
    pub name: String,
    pub namespace: String,
    /// Command-line arguments before `--ros-args` (the launch file's `args`).
    pub args: Vec<String>,
    /// `--ros-args` for the child: `-r __node:=`, `-r __ns:=`, `-p`, `--params-file`, `-r`,
    /// then the launch file's `ros_args`.
    pub ros_args: Vec<String>,
    /// Environment of the child beyond the launcher's (`set_env` in its scope, its own `env`).
    pub env: Vec<(String, String)>,
    /// Restart it this many seconds after it exits (`respawn: true`, `respawn_delay`).
    pub respawn_delay_s: Option<f64>,
}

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

/// The directory of package `pkg`'s share files, as ament_index finds it: the first prefix
/// of `AMENT_PREFIX_PATH` whose resource index lists the package.
fn find_pkg_share(pkg: &str) -> Result<PathBuf, String> {
    let prefixes = std::env::var("AMENT_PREFIX_PATH").unwrap_or_default();
    for prefix in prefixes.split(':').filter(|p| !p.is_empty()) {
        let prefix = Path::new(prefix);
        if prefix.join("share/ament_index/resource_index/packages").join(pkg).exists() {
            return Ok(prefix.join("share").join(pkg));
        }
    }
    Err(format!("package '{pkg}' not found: no prefix of AMENT_PREFIX_PATH ({}) lists it in share/ament_index/resource_index/packages", if prefixes.is_empty() { "unset".to_string() } else { prefixes }))
}

/// Whether a condition's text is true, as launch's IfCondition reads it.
fn truth(text: &str) -> Option<bool> {
    match text.trim().to_ascii_lowercase().as_str() {
        "true" | "1" => Some(true),
        "false" | "0" => Some(false),
        _ => None,
    }
}

const ENTRIES: &str = "arg, let, set_env, set_remap, push_ros_namespace, group, include, node";

impl Walker {
    fn expand(&self, src: &Source, s: &str, at: &str) -> Result<String, LaunchError> {
        let fail = |why: String| src.err(at, s, why);
        let mut out = String::new();
        let mut rest = s;
        while let Some(i) = rest.find("$(") {
            out.push_str(&rest[..i]);
            let j = rest[i..].find(')').ok_or_else(|| fail(format!("unclosed substitution in '{s}'")))? + i;
            let inner = rest[i + 2..j].trim();
            let words: Vec<&str> = inner.split_whitespace().collect();
            let value = match words.as_slice() {
                ["var", name] => self.scope.vars.get(*name).cloned().ok_or_else(|| fail(format!("unknown launch argument '{name}' in '{s}' (an argument is known after its `arg` or `let` entry)")))?,
                ["env", name] => std::env::var(name).map_err(|_| fail(format!("environment variable {name} is not set (give a default: $(env {name} DEFAULT))")))?,
                ["env", name, default @ ..] => std::env::var(name).unwrap_or_else(|_| default.join(" ")),
                ["dirname"] => src.dir.display().to_string(),
                ["find-pkg-share", pkg] => find_pkg_share(pkg).map_err(fail)?.display().to_string(),
                _ => return Err(fail(format!("unsupported substitution '$({inner})' in '{s}' (use $(var NAME), $(env NAME [DEFAULT]), $(dirname) or $(find-pkg-share PKG))"))),
            };
            out.push_str(&value);
            rest = &rest[j + 1..];
        }
        out.push_str(rest);
        Ok(out)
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
                let ns = ns.trim_matches('/');
                self.scope.namespace = if body_absolute(m) { format!("/{ns}") } else { join_ns(&self.scope.namespace, ns) };
            }
            "group" => {
                Self::only(src, m, &["scoped", "forwarding", "children"], at, "group")?;
                let scoped = self.flag(src, m, "scoped", at)?.unwrap_or(true);
                let children = m.get("children").cloned().unwrap_or(Value::Sequence(Vec::new()));
                self.group(src, &children, scoped, at)?;
            }
            "include" => {
                Self::only(src, m, &["file", "arg"], at, "include")?;
                let file = PathBuf::from(self.required(src, m, "file", at)?);
                let mut given = Vec::new();
                if let Some(args) = m.get("arg") {
                    for (k, a) in args.as_sequence().into_iter().flatten().enumerate() {
                        let a = a.as_mapping().ok_or_else(|| src.err(at, "arg:", "each include arg is {name: .., value: ..}"))?;
                        let at = format!("{at}.arg[{k}]");
                        Self::only(src, a, &["name", "value"], &at, "an include arg")?;
                        given.push((self.required(src, a, "name", &at)?, self.required(src, a, "value", &at)?));
                    }
                }
                if self.depth >= MAX_INCLUDE_DEPTH {
                    return Err(src.err(at, "include:", format!("includes nest deeper than {MAX_INCLUDE_DEPTH} (does {} include itself?)", file.display())));
                }
                // The included file's arguments and settings are its own: they end with it.
                let saved = self.scope.clone();
                for (k, v) in given {
                    self.scope.vars.insert(k, v);
                }
                let inner = load_source(&file).map_err(|e| match e {
                    LaunchError::Read { source, .. } => src.err(at, "file:", format!("cannot read included launch file {}: {source}", file.display())),
                    other => other,
                })?;
                self.depth += 1;
                let r = self.document(&inner);
                self.depth -= 1;
                r?;
                self.scope = saved;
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
        Self::only(src, m, &["exec", "pkg", "name", "namespace", "param", "remap", "env", "args", "ros_args", "respawn", "respawn_delay", "output", "launch-prefix"], at, "node")?;
        if m.contains_key("launch-prefix") {
            return Err(src.err(at, "launch-prefix:", "launch-prefix is not supported (start the node under the tool yourself)"));
        }
        let exec = self.required(src, m, "exec", at)?;
        let name = self.attr(src, m, "name", at)?.unwrap_or_else(|| exec.clone());
        let at = &format!("{at} ({name})");
        // A relative node namespace goes under the pushed one; an absolute one replaces it.
        let namespace = match self.attr(src, m, "namespace", at)? {
            Some(ns) if ns.starts_with('/') => format!("/{}", ns.trim_matches('/')),
            Some(ns) => join_ns(&self.scope.namespace, ns.trim_matches('/')),
            None => join_ns(&self.scope.namespace, ""),
        };
        let namespace = if namespace.is_empty() { "/".to_string() } else { namespace };
        let mut ros_args = vec!["--ros-args".to_string(), "-r".into(), format!("__node:={name}")];
        if namespace != "/" {
            ros_args.extend(["-r".into(), format!("__ns:={namespace}")]);
        }
        for (k, p) in m.get("param").and_then(Value::as_sequence).into_iter().flatten().enumerate() {
            let at = format!("{at}.param[{k}]");
            let p = p.as_mapping().ok_or_else(|| src.err(&at, "param:", "each param is {name: .., value: ..} or {from: FILE}"))?;
            if let Some(from) = self.attr(src, p, "from", &at)? {
                Self::only(src, p, &["from"], &at, "a parameter file entry")?;
                let f = PathBuf::from(&from);
                if !f.exists() {
                    return Err(LaunchError::ParamFile { path: src.path.clone(), line: src.line_of(&from_raw(p)), at, file: f });
                }
                ros_args.extend(["--params-file".into(), f.display().to_string()]);
            } else {
                Self::only(src, p, &["name", "value"], &at, "a parameter")?;
                let pname = self.required(src, p, "name", &at)?;
                let value = p.get("value").ok_or_else(|| src.err(&at, &pname, format!("parameter '{pname}' has no value")))?;
                let mut flat = Vec::new();
                self.param_values(src, &pname, value, &at, &mut flat)?;
                for (k, v) in flat {
                    ros_args.extend(["-p".into(), format!("{k}:={v}")]);
                }
            }
        }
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
            env.push((self.required(src, e, "name", &at)?, self.required(src, e, "value", &at)?));
        }
        let args = self.attr(src, m, "args", at)?.map(|a| a.split_whitespace().map(String::from).collect()).unwrap_or_default();
        if let Some(extra) = self.attr(src, m, "ros_args", at)? {
            ros_args.extend(extra.split_whitespace().map(String::from));
        }
        if let Some(o) = self.attr(src, m, "output", at)? {
            if !["screen", "log", "both"].contains(&o.as_str()) {
                return Err(src.err(at, "output:", format!("output must be screen, log or both, got '{o}'")));
            }
        }
        let respawn = self.flag(src, m, "respawn", at)?.unwrap_or(false);
        let delay = match self.attr(src, m, "respawn_delay", at)? {
            None => 0.0,
            Some(t) => t.trim().parse::<f64>().ok().filter(|d| d.is_finite() && *d >= 0.0).ok_or_else(|| src.err(at, "respawn_delay:", format!("respawn_delay must be a number of seconds >= 0, got '{t}'")))?,
        };
        self.plan.nodes.push(NodeSpec { exec, name, namespace, args, ros_args, env, respawn_delay_s: respawn.then_some(delay) });
        Ok(())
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

/// `push_ros_namespace: {namespace: /x}` replaces the namespace instead of nesting.
fn body_absolute(m: &Mapping) -> bool {
    m.get("namespace").and_then(Value::as_str).is_some_and(|s| s.starts_with('/'))
}

fn from_raw(p: &Mapping) -> String {
    p.get("from").and_then(scalar_text).unwrap_or_default()
}

/// `outer` (absolute or empty) joined with the relative `inner`.
fn join_ns(outer: &str, inner: &str) -> String {
    let outer = outer.trim_end_matches('/');
    match (outer.is_empty(), inner.is_empty()) {
        (true, true) => String::new(),
        (true, false) => format!("/{inner}"),
        (false, true) => outer.to_string(),
        (false, false) => format!("{outer}/{inner}"),
    }
}

fn load_source(path: &Path) -> Result<Source, LaunchError> {
    let text = std::fs::read_to_string(path).map_err(|source| LaunchError::Read { path: path.to_path_buf(), source })?;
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
        let text = std::fs::read_to_string(path).map_err(|source| LaunchError::Read { path: path.to_path_buf(), source })?;
        LaunchPlan::parse(&text, path, overrides)
    }

    /// Expands launch-file text read from `path` (whose directory `$(dirname)` names).
    pub fn parse(text: &str, path: &Path, overrides: &[(String, String)]) -> Result<LaunchPlan, LaunchError> {
        let src = source_of(text, path);
        let mut w = Walker { scope: Scope::default(), declared: Vec::new(), plan: LaunchPlan::default(), depth: 0 };
        // Command-line values are launch configurations before anything runs, as in ros2 launch.
        for (k, v) in overrides {
            w.scope.vars.insert(k.clone(), v.clone());
        }
        w.document(&src)?;
        if let Some((name, _)) = overrides.iter().find(|(k, _)| !w.declared.contains(k)) {
            let mut declared = w.declared.clone();
            declared.sort();
            declared.dedup();
            return Err(LaunchError::UnknownArg { path: path.to_path_buf(), name: name.clone(), declared: declared.join(", ") });
        }
        if w.plan.nodes.is_empty() {
            return Err(LaunchError::NoNodes { path: path.to_path_buf() });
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

    #[test]
    fn parses_args_params_and_remaps() {
        let dir = scratch("parse");
        std::fs::write(dir.join("p.yaml"), "/**:\n  ros__parameters:\n    preset: iarc\n").unwrap();
        let text = "launch:\n  - arg: {name: seed, default: '3'}\n  - arg: {name: label, default: 'run-$(var seed)'}\n  - set_env: {name: ROS_AUTOMATIC_DISCOVERY_RANGE, value: LOCALHOST}\n  - node:\n      exec: sim_plant\n      name: plant\n      namespace: /team\n      param:\n        - {name: seed, value: $(var seed)}\n        - {name: tag, value: $(var label)}\n        - {name: sensor, value: {sigma_heading: 0.5, sigma_pos: 0.1}}\n        - {from: $(dirname)/p.yaml}\n      remap:\n        - {from: /planner/setpoint, to: /px4/setpoint}\n";
        let f = LaunchPlan::parse(text, &dir.join("x.yaml"), &[("seed".into(), "9".into())]).unwrap();
        assert_eq!(f.env, vec![("ROS_AUTOMATIC_DISCOVERY_RANGE".to_string(), "LOCALHOST".to_string())]);
        let joined = joined(&f.nodes[0]);
        assert!(joined.contains("-r __node:=plant -r __ns:=/team"), "{joined}");
        assert!(joined.contains("-p seed:=9"), "{joined}");
        assert!(joined.contains("-p tag:=run-9"), "a default sees the arguments before it: {joined}");
        assert!(joined.contains("-p sensor.sigma_heading:=0.5 -p sensor.sigma_pos:=0.1"), "{joined}");
        assert!(joined.contains(&format!("--params-file {}", dir.join("p.yaml").display())), "{joined}");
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
        assert!(e.contains("cannot read included launch file /surely/missing.yaml") && e.contains("line 2"), "{e}");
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
        assert!(e.contains("respawn_delay must be a number"), "{e}");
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
        assert!(e.contains("unsupported substitution '$(command ls)'"), "{e}");
        let e = err("launch:\n  - arg: {name: a, default: '1'}\n", &[]);
        assert!(e.contains("no nodes"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
