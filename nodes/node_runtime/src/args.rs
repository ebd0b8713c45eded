//! `--ros-args` parsing, as rcl does it: `-p name:=value` / `--param`, `--params-file FILE`,
//! `-r from:=to` / `--remap` (including `__node:=` and `__ns:=`, optionally prefixed with
//! `node:`), `--log-level LEVEL`; several `--ros-args` blocks, each ended by `--` or the end.

use crate::RuntimeError;

/// What the command line said.
#[derive(Clone, Debug, PartialEq)]
pub struct RosArgs {
    /// `-p` assignments in order, values as YAML.
    pub params: Vec<(String, serde_yaml::Value)>,
    pub params_files: Vec<String>,
    /// Remappings that apply to this node: (from, to), with `node:` prefixes resolved.
    pub remaps: Vec<(String, String)>,
    pub node_name: Option<String>,
    pub namespace: Option<String>,
    /// `--log-level LEVEL`: the default level.
    pub log_level: Option<log::LevelFilter>,
    /// `--log-level NAME:=LEVEL`: the level of logger NAME.
    pub logger_levels: Vec<(String, log::LevelFilter)>,
    /// Arguments outside `--ros-args` blocks (the program's own).
    pub other: Vec<String>,
    /// Log to the console (`--disable-stdout-logs` turns it off).
    pub stdout_logs: bool,
    /// Log to `/rosout` (`--disable-rosout-logs` turns it off).
    pub rosout_logs: bool,
}

impl Default for RosArgs {
    fn default() -> Self {
        RosArgs { params: Vec::new(), params_files: Vec::new(), remaps: Vec::new(), node_name: None, namespace: None, log_level: None, logger_levels: Vec::new(), other: Vec::new(), stdout_logs: true, rosout_logs: true }
    }
}

/// An rcutils severity (`debug`, `info`, `warn`, `error`, `fatal`, any case).
fn parse_level(s: &str) -> Result<log::LevelFilter, RuntimeError> {
    match s.to_ascii_lowercase().as_str() {
        "debug" => Ok(log::LevelFilter::Debug),
        "info" => Ok(log::LevelFilter::Info),
        "warn" => Ok(log::LevelFilter::Warn),
        "error" | "fatal" => Ok(log::LevelFilter::Error),
        _ => Err(RuntimeError::Args(format!("--log-level: unknown severity '{s}' (expected debug, info, warn, error or fatal)"))),
    }
}

impl RosArgs {
    /// The level of logger `name` (a node's logger is `ns.node`, without the leading slash).
    pub fn level_of(&self, name: &str) -> log::LevelFilter {
        self.logger_levels.iter().rev().find(|(n, _)| n == name).map(|(_, l)| *l).or(self.log_level).unwrap_or(log::LevelFilter::Info)
    }
}

fn split_assign(flag: &str, s: &str) -> Result<(String, String), RuntimeError> {
    match s.split_once(":=") {
        Some((a, b)) if !a.is_empty() => Ok((a.to_string(), b.to_string())),
        _ => Err(RuntimeError::Args(format!("{flag} expects NAME:=VALUE, got '{s}'"))),
    }
}

impl RosArgs {
    /// Parses `argv` (without the program name). `default_node` is the node's own name, for
    /// node-prefixed remaps (`node:from:=to`).
    pub fn parse<I: IntoIterator<Item = String>>(argv: I, default_node: &str) -> Result<RosArgs, RuntimeError> {
        let mut out = RosArgs::default();
        let mut it = argv.into_iter();
        let mut in_ros = false;
        let mut remaps = Vec::new();
        while let Some(a) = it.next() {
            if a == "--ros-args" {
                in_ros = true;
                continue;
            }
            if !in_ros {
                out.other.push(a);
                continue;
            }
            let mut value = |flag: &str| it.next().ok_or_else(|| RuntimeError::Args(format!("{flag} needs a value")));
            match a.as_str() {
                "--" => in_ros = false,
                "-p" | "--param" => {
                    let (k, v) = split_assign(&a, &value(&a)?)?;
                    let v: serde_yaml::Value = serde_yaml::from_str(&v).unwrap_or(serde_yaml::Value::String(v));
                    out.params.push((k, v));
                }
                "--params-file" => out.params_files.push(value(&a)?),
                "-r" | "--remap" => remaps.push(split_assign(&a, &value(&a)?)?),
                "--log-level" => {
                    let v = value(&a)?;
                    match v.split_once(":=") {
                        Some((name, level)) => out.logger_levels.push((name.to_string(), parse_level(level)?)),
                        None => out.log_level = Some(parse_level(&v)?),
                    }
                }
                "-e" | "--enclave" => {
                    value(&a)?;
                }
                "--disable-rosout-logs" => out.rosout_logs = false,
                "--enable-rosout-logs" => out.rosout_logs = true,
                "--disable-stdout-logs" => out.stdout_logs = false,
                "--enable-stdout-logs" => out.stdout_logs = true,
                // No external logging library here.
                "--disable-external-lib-logs" | "--enable-external-lib-logs" => {}
                other => return Err(RuntimeError::Args(format!("unknown --ros-args option '{other}'"))),
            }
        }
        // First resolve the node name (a later remap wins), then keep what applies to it.
        for (from, to) in &remaps {
            let (node, key) = match from.split_once(':') {
                Some((n, k)) if !k.starts_with('=') => (Some(n), k),
                _ => (None, from.as_str()),
            };
            if node.is_some_and(|n| n != default_node) {
                continue;
            }
            if to.is_empty() {
                return Err(RuntimeError::Args(format!("-r {from}:= : a remap needs a replacement name")));
            }
            match key {
                "__node" | "__name" => {
                    validate_node_name(to).map_err(|why| RuntimeError::Args(format!("-r {key}:={to}: {why}")))?;
                    out.node_name = Some(to.clone());
                }
                "__ns" if to.starts_with('/') => {
                    validate_namespace(to).map_err(|why| RuntimeError::Args(format!("-r __ns:={to}: {why}")))?;
                    out.namespace = Some(to.clone());
                }
                "__ns" => return Err(RuntimeError::Args(format!("-r __ns:={to}: a namespace must be absolute (start with '/'), as rcl requires"))),
                _ => out.remaps.push((key.to_string(), to.clone())),
            }
        }
        Ok(out)
    }

    /// The topic name after remapping (exact match on the name as written or fully qualified).
    pub fn remap(&self, name: &str, namespace: &str) -> String {
        let fq = qualify(name, namespace);
        for (from, to) in &self.remaps {
            if *from == name || qualify(from, namespace) == fq {
                return qualify(to, namespace);
            }
        }
        fq
    }
}

/// A node name as rmw_validate_node_name takes it: 1 to 255 of `[A-Za-z0-9_]`, not starting
/// with a digit; the error names the first character that breaks it and where.
pub fn validate_node_name(name: &str) -> Result<(), String> {
    if name.is_empty() {
        return Err("a node name must not be empty".into());
    }
    if let Some((i, c)) = name.char_indices().find(|(_, c)| !(c.is_ascii_alphanumeric() || *c == '_')) {
        return Err(format!("node name '{name}' holds '{}' at index {i}: only letters, digits and '_' are allowed", c.escape_debug()));
    }
    if name.as_bytes()[0].is_ascii_digit() {
        return Err(format!("node name '{name}' starts with a digit"));
    }
    if name.len() > 255 {
        return Err(format!("node name is {} characters long; at most 255", name.len()));
    }
    Ok(())
}

/// A namespace as rmw_validate_namespace takes it: absolute, `/` or `/`-separated tokens of
/// `[A-Za-z0-9_]` not starting with a digit, no empty token (`//`), no trailing `/`.
pub fn validate_namespace(ns: &str) -> Result<(), String> {
    if ns == "/" {
        return Ok(());
    }
    let Some(rest) = ns.strip_prefix('/') else { return Err(format!("namespace '{ns}' must be absolute (start with '/')")) };
    if rest.ends_with('/') && !rest.trim_end_matches('/').is_empty() {
        return Err(format!("namespace '{ns}' must not end with '/'"));
    }
    check_tokens("namespace", ns, rest)?;
    if ns.len() > 255 {
        return Err(format!("namespace is {} characters long; at most 255", ns.len()));
    }
    Ok(())
}

/// A topic name as rcl_validate_topic_name takes it (without substitutions): `/`-separated
/// tokens of `[A-Za-z0-9_]` not starting with a digit, absolute or relative (`~` first
/// allowed), no empty token, no trailing `/`.
pub fn validate_topic_name(name: &str) -> Result<(), String> {
    let body = name.strip_prefix("~/").or_else(|| name.strip_prefix('/')).unwrap_or(name);
    if body.is_empty() || body.ends_with('/') {
        return Err(format!("topic name '{name}' is empty or ends with '/'"));
    }
    check_tokens("topic name", name, body)
}

/// The `/`-separated tokens of `body` (of the `kind` named `whole`) as rmw takes them: none
/// empty, each of `[A-Za-z0-9_]` and not starting with a digit.
fn check_tokens(kind: &str, whole: &str, body: &str) -> Result<(), String> {
    for tok in body.split('/') {
        if tok.is_empty() {
            return Err(format!("{kind} '{whole}' holds an empty token ('//')"));
        }
        if let Some((i, c)) = tok.char_indices().find(|(_, c)| !(c.is_ascii_alphanumeric() || *c == '_')) {
            return Err(format!("{kind} '{whole}' holds '{}' in token '{tok}' at index {i}: only letters, digits, '_' and '/' between tokens are allowed", c.escape_debug()));
        }
        if tok.as_bytes()[0].is_ascii_digit() {
            return Err(format!("{kind} '{whole}': token '{tok}' starts with a digit"));
        }
    }
    Ok(())
}

/// Fully qualified name: relative names live in the node's namespace.
pub fn qualify(name: &str, namespace: &str) -> String {
    if name.starts_with('/') {
        name.to_string()
    } else if namespace == "/" || namespace.is_empty() {
        format!("/{name}")
    } else {
        format!("{}/{name}", namespace.trim_end_matches('/'))
    }
}

/// One parameter from a file; `wildcard` when it came from a `/**` entry (meant for every
/// node, so a node skips the names it does not have).
#[derive(Clone, Debug, PartialEq)]
pub struct FileParam {
    pub name: String,
    pub value: serde_yaml::Value,
    pub wildcard: bool,
}

/// Reads a ROS 2 parameter file (`node: ros__parameters: {...}`) and returns the flat
/// dotted parameters that apply to the node `fq_name` (`/ns/name`): entries under `/**`,
/// under the node's name, or under its fully qualified name, in file order.
pub fn params_from_file(path: &str, fq_name: &str) -> Result<Vec<FileParam>, RuntimeError> {
    let text = input_file::read_yaml(std::path::Path::new(path), "parameter file", input_file::limits::CONFIG).map_err(|e| RuntimeError::ParamsFile { path: path.into(), why: e.to_string() })?;
    params_from_yaml(&text, fq_name).map_err(|why| RuntimeError::ParamsFile { path: path.into(), why })
}

pub fn params_from_yaml(text: &str, fq_name: &str) -> Result<Vec<FileParam>, String> {
    let doc: serde_yaml::Value = serde_yaml::from_str(text).map_err(|e| format!("not YAML: {e}"))?;
    let map = doc.as_mapping().ok_or("the top level must be a mapping of node names")?;
    let short = fq_name.rsplit('/').next().unwrap_or(fq_name);
    let mut out = Vec::new();
    for (k, v) in map {
        let key = k.as_str().ok_or("node names must be strings")?;
        let applies = key == fq_name || key == short || key == fq_name.trim_start_matches('/') || node_pattern_matches(key, fq_name)?;
        if !applies {
            continue;
        }
        let params = v.get("ros__parameters").ok_or_else(|| format!("entry '{key}' has no 'ros__parameters'"))?;
        // `ros__parameters:` with nothing under it sets nothing (as rcl_yaml_param_parser).
        if params.is_null() {
            continue;
        }
        if !params.is_mapping() {
            return Err(format!("entry '{key}': ros__parameters must be a mapping of parameter names to values, got {}", serde_yaml::to_string(params).unwrap_or_default().trim()));
        }
        let mut flat = Vec::new();
        flatten("", params, &mut flat).map_err(|e| format!("under '{key}': {e}"))?;
        let wildcard = key.contains('*');
        out.extend(flat.into_iter().map(|(name, value)| FileParam { name, value, wildcard }));
    }
    Ok(out)
}

/// Whether the parameter file's node key `pattern` names the node `fq_name` (`/ns/name`),
/// with rcl's wildcards: `*` is one name token, `**` any number of them (none included),
/// between slashes; a partial wildcard (`foo*`) is an error, as in rcl. `/**`, `/*`,
/// `/**/*`, `/a/*` and `/**/talker` are such keys.
pub fn node_pattern_matches(pattern: &str, fq_name: &str) -> Result<bool, String> {
    if !pattern.contains('*') {
        return Ok(false);
    }
    let p: Vec<&str> = pattern.trim_start_matches('/').split('/').collect();
    if let Some(bad) = p.iter().find(|t| t.contains('*') && **t != "*" && **t != "**") {
        return Err(format!("node key '{pattern}': '{bad}' is a partial wildcard (a token is '*', '**' or a name)"));
    }
    let n: Vec<&str> = fq_name.trim_start_matches('/').split('/').filter(|t| !t.is_empty()).collect();
    fn go(p: &[&str], n: &[&str]) -> bool {
        match p.split_first() {
            None => n.is_empty(),
            Some((&"**", rest)) => (0..=n.len()).any(|k| go(rest, &n[k..])),
            Some((&"*", rest)) => !n.is_empty() && go(rest, &n[1..]),
            Some((t, rest)) => n.first() == Some(t) && go(rest, &n[1..]),
        }
    }
    Ok(go(&p, &n))
}

fn flatten(prefix: &str, v: &serde_yaml::Value, out: &mut Vec<(String, serde_yaml::Value)>) -> Result<(), String> {
    match v {
        serde_yaml::Value::Mapping(m) => {
            for (k, v) in m {
                let k = k.as_str().ok_or("parameter names must be strings")?;
                let name = if prefix.is_empty() { k.to_string() } else { format!("{prefix}.{k}") };
                flatten(&name, v, out)?;
            }
            Ok(())
        }
        other => {
            out.push((prefix.to_string(), other.clone()));
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn argv(s: &str) -> Vec<String> {
        s.split_whitespace().map(String::from).collect()
    }

    #[test]
    fn parses_a_typical_command_line() {
        let a = RosArgs::parse(argv("--verbose --ros-args -p use_sim_time:=true -p planner.rho:=1.5 -p name:=hello --params-file p.yaml -r __node:=dec2 -r __ns:=/team -r /arena/state:=/est/state -r other:__node:=x -- tail"), "decider").unwrap();
        assert_eq!(a.other, vec!["--verbose", "tail"]);
        assert_eq!(a.params[0], ("use_sim_time".into(), serde_yaml::Value::Bool(true)));
        assert_eq!(a.params[1].1.as_f64(), Some(1.5));
        assert_eq!(a.params[2].1.as_str(), Some("hello"));
        assert_eq!(a.params_files, vec!["p.yaml"]);
        assert_eq!(a.node_name.as_deref(), Some("dec2"));
        assert_eq!(a.namespace.as_deref(), Some("/team"));
        assert_eq!(a.remap("/arena/state", "/team"), "/est/state");
        assert_eq!(a.remap("decision", "/team"), "/team/decision");
    }

    #[test]
    fn errors_name_the_problem() {
        let e = RosArgs::parse(argv("--ros-args -p rho"), "n").unwrap_err().to_string();
        assert!(e.contains("-p expects NAME:=VALUE, got 'rho'"), "{e}");
        let e = RosArgs::parse(argv("--ros-args --frobnicate"), "n").unwrap_err().to_string();
        assert!(e.contains("unknown --ros-args option '--frobnicate'"), "{e}");
        let e = RosArgs::parse(argv("--ros-args -p"), "n").unwrap_err().to_string();
        assert!(e.contains("-p needs a value"), "{e}");
        let e = RosArgs::parse(argv("--ros-args --log-level bogus"), "n").unwrap_err().to_string();
        assert!(e.contains("unknown severity 'bogus'"), "{e}");
        let e = RosArgs::parse(argv("--ros-args -r __ns:=no_slash"), "n").unwrap_err().to_string();
        assert!(e.contains("must be absolute"), "{e}");
    }

    #[test]
    fn console_and_rosout_switches() {
        let a = RosArgs::parse(["--ros-args", "--disable-rosout-logs", "--disable-stdout-logs"].map(String::from), "n").unwrap();
        assert!(!a.rosout_logs && !a.stdout_logs);
        let a = RosArgs::parse(["--ros-args", "--disable-rosout-logs", "--enable-rosout-logs"].map(String::from), "n").unwrap();
        assert!(a.rosout_logs && a.stdout_logs, "on by default; the later switch wins");
    }

    #[test]
    fn log_levels_default_and_per_logger() {
        let a = RosArgs::parse(argv("--ros-args --log-level WARN --log-level team.dec:=debug"), "dec").unwrap();
        assert_eq!(a.level_of("team.dec"), log::LevelFilter::Debug);
        assert_eq!(a.level_of("other"), log::LevelFilter::Warn);
        assert_eq!(RosArgs::default().level_of("x"), log::LevelFilter::Info);
    }

    #[test]
    fn params_file_wildcards_and_nesting() {
        let y = "/**:\n  ros__parameters:\n    use_sim_time: true\ndecider:\n  ros__parameters:\n    policy: rollout\n    rollout:\n      samples: 8\nother:\n  ros__parameters:\n    x: 1\n";
        let p = params_from_yaml(y, "/decider").unwrap();
        let names: Vec<&str> = p.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, vec!["use_sim_time", "policy", "rollout.samples"]);
        assert!(p[0].wildcard && !p[1].wildcard);
        assert!(params_from_yaml("decider: {}", "/decider").unwrap_err().contains("no 'ros__parameters'"));
        assert!(params_from_yaml("decider:\n  ros__parameters:\n", "/decider").unwrap().is_empty(), "an empty ros__parameters sets nothing");
        assert!(params_from_yaml("[1, 2", "/x").unwrap_err().contains("not YAML"));
        assert!(params_from_yaml("decider:\n  ros__parameters: 5\n", "/decider").unwrap_err().contains("must be a mapping"));
    }

    /// Names and namespaces as rmw validates them (hostile probe: `//` and `/a/` were
    /// accepted, `-r a:=` too, and a bad name was reported with the wrong character).
    #[test]
    fn names_namespaces_and_remaps_are_validated_as_rmw_does() {
        for ns in ["/", "/team", "/uav1/cam_2"] {
            assert!(validate_namespace(ns).is_ok(), "{ns}");
        }
        for (ns, why) in [("//", "empty token"), ("/a/", "end with '/'"), ("/a//b", "empty token"), ("a", "absolute"), ("/a-b", "'-' in token 'a-b' at index 1"), ("/1a", "starts with a digit")] {
            let e = validate_namespace(ns).unwrap_err();
            assert!(e.contains(why), "{ns}: {e}");
        }
        assert!(validate_node_name("decider_2").is_ok());
        for (n, why) in [("", "empty"), ("dec.ider", "'.' at index 3"), ("2dec", "digit"), ("déc", "'é' at index 1")] {
            let e = validate_node_name(n).unwrap_err();
            assert!(e.contains(why), "{n}: {e}");
        }
        assert!(validate_node_name(&"a".repeat(256)).is_err());
        for t in ["/arena/state", "chatter", "~/status", "/uav1/fmu/in/trajectory_setpoint"] {
            assert!(validate_topic_name(t).is_ok(), "{t}");
        }
        for (t, why) in [("not a topic", "' ' in token"), ("/a//b", "empty token"), ("/a/", "ends with '/'"), ("", "empty"), ("/1x", "digit")] {
            let e = validate_topic_name(t).unwrap_err();
            assert!(e.contains(why), "{t}: {e}");
        }
        for bad in ["--ros-args -r a:=", "--ros-args -r __ns:=//", "--ros-args -r __ns:=/a/", "--ros-args -r __node:=a.b"] {
            assert!(RosArgs::parse(argv(bad), "n").is_err(), "{bad}");
        }
    }

    /// rcl's node-name wildcards (hostile probe: `/*`, `/**/*`, `*`, `/a/*` were skipped
    /// without a word): `*` one token, `**` any number.
    #[test]
    fn params_file_node_keys_match_with_rcl_wildcards() {
        let cases = [
            ("/**", "/decider", true),
            ("/**", "/uav1/cam/decider", true),
            ("/*", "/decider", true),
            ("/*", "/uav1/decider", false),
            ("*", "/decider", true),
            ("/**/*", "/uav1/decider", true),
            ("/**/*", "/decider", true),
            ("/a/*", "/a/decider", true),
            ("/a/*", "/b/decider", false),
            ("/a/*", "/a/b/decider", false),
            ("/**/decider", "/x/y/decider", true),
            ("/**/decider", "/x/planner", false),
            ("/*/decider", "/decider", false),
            ("/a/**/decider", "/a/decider", true),
        ];
        for (key, node, expected) in cases {
            let y = format!("'{key}':\n  ros__parameters:\n    x: 1\n");
            let p = params_from_yaml(&y, node).unwrap();
            assert_eq!(p.len() == 1, expected, "{key} vs {node}");
            if expected {
                assert!(p[0].wildcard, "{key}");
            }
        }
        let e = params_from_yaml("/dec*:\n  ros__parameters:\n    x: 1\n", "/decider").unwrap_err();
        assert!(e.contains("partial wildcard"), "{e}");
    }
}
