//! From a launch file to what to start: launch arguments resolved in order (`--arg`
//! overrides, else defaults, which may use earlier arguments), then every `$(var NAME)`,
//! `$(env NAME [DEFAULT])` and `$(dirname)` substituted, and each node's parameters and
//! remappings turned into its `--ros-args`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::file::{Entry, LaunchDoc, ParamDecl, Scalar};

/// One node to start.
#[derive(Clone, Debug, PartialEq)]
pub struct NodeSpec {
    pub exec: String,
    pub name: String,
    pub namespace: String,
    /// `--ros-args` for the child: `-r __node:=`, `-p`, `--params-file`, `-r`.
    pub ros_args: Vec<String>,
}

/// What a launch file starts.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LaunchPlan {
    pub env: Vec<(String, String)>,
    pub nodes: Vec<NodeSpec>,
}

#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    #[error("cannot read launch file {path}: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("launch file {path}: {source}")]
    Parse { path: PathBuf, source: serde_yaml::Error },
    #[error("--arg expects NAME:=VALUE, got '{0}'")]
    BadOverride(String),
    #[error("launch file {path} declares no argument '{name}' (it declares: {declared})")]
    UnknownArg { path: PathBuf, name: String, declared: String },
    #[error("launch file {path}: launch argument '{name}' has no default and was not given (--arg {name}:=VALUE)")]
    NoDefault { path: PathBuf, name: String },
    #[error("launch file {path}: {at}: {why}")]
    Substitution { path: PathBuf, at: String, why: String },
    #[error("launch file {path}: node '{node}': parameter file {file} does not exist")]
    ParamFile { path: PathBuf, node: String, file: PathBuf },
    #[error("launch file {path}: no nodes to launch")]
    NoNodes { path: PathBuf },
}

/// `NAME:=VALUE` pairs of `--arg`.
pub fn parse_overrides(args: &[String]) -> Result<Vec<(String, String)>, LaunchError> {
    args.iter().map(|s| s.split_once(":=").filter(|(k, _)| !k.is_empty()).map(|(k, v)| (k.to_string(), v.to_string())).ok_or_else(|| LaunchError::BadOverride(s.clone()))).collect()
}

/// The substitution context: the launch arguments known so far and the launch file's directory.
struct Subst<'a> {
    vars: BTreeMap<String, String>,
    dir: &'a Path,
    path: &'a Path,
}

impl Subst<'_> {
    fn expand(&self, s: &str, at: &str) -> Result<String, LaunchError> {
        let fail = |why: String| LaunchError::Substitution { path: self.path.to_path_buf(), at: at.to_string(), why };
        let mut out = String::new();
        let mut rest = s;
        while let Some(i) = rest.find("$(") {
            out.push_str(&rest[..i]);
            let j = rest[i..].find(')').ok_or_else(|| fail(format!("unclosed substitution in '{s}'")))? + i;
            let inner = rest[i + 2..j].trim();
            let mut words = inner.split_whitespace();
            let value = match (words.next(), words.next(), words.next(), words.next()) {
                (Some("var"), Some(name), None, None) => self.vars.get(name).cloned().ok_or_else(|| fail(format!("unknown launch argument '{name}' in '{s}' (an argument is known after its `arg` entry)")))?,
                (Some("env"), Some(name), default, None) => match (std::env::var(name), default) {
                    (Ok(v), _) => v,
                    (Err(_), Some(d)) => d.to_string(),
                    (Err(_), None) => return Err(fail(format!("environment variable {name} is not set (give a default: $(env {name} DEFAULT))"))),
                },
                (Some("dirname"), None, None, None) => self.dir.display().to_string(),
                _ => return Err(fail(format!("unsupported substitution '$({inner})' in '{s}' (use $(var NAME), $(env NAME [DEFAULT]) or $(dirname))"))),
            };
            out.push_str(&value);
            rest = &rest[j + 1..];
        }
        out.push_str(rest);
        Ok(out)
    }

    fn scalar(&self, s: &Scalar, at: &str) -> Result<String, LaunchError> {
        self.expand(&s.0, at)
    }

    /// Flattens `{name: a, value: {b: 1}}` into `a.b := 1`, substituting every scalar.
    fn param_values(&self, prefix: &str, v: &serde_yaml::Value, at: &str, out: &mut Vec<(String, String)>) -> Result<(), LaunchError> {
        let leaf = |v: &serde_yaml::Value| -> Result<String, LaunchError> {
            match v {
                serde_yaml::Value::String(s) => self.expand(s, at),
                serde_yaml::Value::Bool(b) => Ok(b.to_string()),
                serde_yaml::Value::Number(n) => Ok(n.to_string()),
                other => Err(LaunchError::Substitution { path: self.path.to_path_buf(), at: at.to_string(), why: format!("parameter '{prefix}' must be a scalar, a list of scalars or a group, got {}", super::file::kind(other)) }),
            }
        };
        match v {
            serde_yaml::Value::Mapping(m) => {
                for (k, v) in m {
                    let k = k.as_str().ok_or_else(|| LaunchError::Substitution { path: self.path.to_path_buf(), at: at.to_string(), why: format!("parameter names under '{prefix}' must be text") })?;
                    self.param_values(&format!("{prefix}.{k}"), v, at, out)?;
                }
            }
            serde_yaml::Value::Sequence(items) => {
                let parts: Result<Vec<String>, LaunchError> = items.iter().map(leaf).collect();
                out.push((prefix.to_string(), format!("[{}]", parts?.join(", "))));
            }
            other => out.push((prefix.to_string(), leaf(other)?)),
        }
        Ok(())
    }
}

impl LaunchPlan {
    /// Reads and expands the launch file at `path`; `overrides` set launch arguments.
    pub fn load(path: &Path, overrides: &[(String, String)]) -> Result<LaunchPlan, LaunchError> {
        let text = std::fs::read_to_string(path).map_err(|source| LaunchError::Read { path: path.to_path_buf(), source })?;
        LaunchPlan::parse(&text, path, overrides)
    }

    /// Expands launch-file text (read from `path`, which relative parameter files are found beside).
    pub fn parse(text: &str, path: &Path, overrides: &[(String, String)]) -> Result<LaunchPlan, LaunchError> {
        let doc: LaunchDoc = serde_yaml::from_str(text).map_err(|source| LaunchError::Parse { path: path.to_path_buf(), source })?;
        let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
        let declared: Vec<&str> = doc.launch.iter().filter_map(|e| if let Entry::Arg(a) = e { Some(a.name.as_str()) } else { None }).collect();
        if let Some((name, _)) = overrides.iter().find(|(k, _)| !declared.contains(&k.as_str())) {
            return Err(LaunchError::UnknownArg { path: path.to_path_buf(), name: name.clone(), declared: declared.join(", ") });
        }
        let mut sub = Subst { vars: BTreeMap::new(), dir, path };
        let mut plan = LaunchPlan::default();
        for (k, entry) in doc.launch.iter().enumerate() {
            let at = format!("launch[{k}]");
            match entry {
                Entry::Arg(a) => {
                    let value = match overrides.iter().rev().find(|(n, _)| *n == a.name) {
                        Some((_, v)) => v.clone(),
                        None => {
                            let d = a.default.as_ref().ok_or_else(|| LaunchError::NoDefault { path: path.to_path_buf(), name: a.name.clone() })?;
                            sub.scalar(d, &format!("{at} (arg {})", a.name))?
                        }
                    };
                    sub.vars.insert(a.name.clone(), value);
                }
                Entry::SetEnv(e) => plan.env.push((e.name.clone(), sub.scalar(&e.value, &at)?)),
                Entry::Node(n) => {
                    let exec = sub.scalar(&n.exec, &at)?;
                    let name = match &n.name {
                        Some(v) => sub.scalar(v, &at)?,
                        None => exec.clone(),
                    };
                    let at = format!("{at} (node {name})");
                    // launch_ros makes a relative namespace absolute.
                    let namespace = match &n.namespace {
                        Some(v) => match sub.scalar(v, &at)? {
                            ns if ns.starts_with('/') => ns,
                            ns => format!("/{ns}"),
                        },
                        None => "/".into(),
                    };
                    let mut ros_args = vec!["--ros-args".to_string(), "-r".into(), format!("__node:={name}")];
                    if namespace != "/" && !namespace.is_empty() {
                        ros_args.extend(["-r".into(), format!("__ns:={namespace}")]);
                    }
                    for p in &n.param {
                        match p {
                            ParamDecl::File { from } => {
                                let f = PathBuf::from(sub.scalar(from, &at)?);
                                let f = if f.is_absolute() { f } else { dir.join(f) };
                                if !f.exists() {
                                    return Err(LaunchError::ParamFile { path: path.to_path_buf(), node: name.clone(), file: f });
                                }
                                ros_args.extend(["--params-file".into(), f.display().to_string()]);
                            }
                            ParamDecl::Value { name: pname, value } => {
                                let mut flat = Vec::new();
                                sub.param_values(&sub.scalar(pname, &at)?, value, &at, &mut flat)?;
                                for (k, v) in flat {
                                    ros_args.extend(["-p".into(), format!("{k}:={v}")]);
                                }
                            }
                        }
                    }
                    for r in &n.remap {
                        ros_args.extend(["-r".into(), format!("{}:={}", sub.scalar(&r.from, &at)?, sub.scalar(&r.to, &at)?)]);
                    }
                    plan.nodes.push(NodeSpec { exec, name, namespace, ros_args });
                }
            }
        }
        if plan.nodes.is_empty() {
            return Err(LaunchError::NoNodes { path: path.to_path_buf() });
        }
        Ok(plan)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("launch-test-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn parses_args_params_and_remaps() {
        let dir = scratch("parse");
        std::fs::write(dir.join("p.yaml"), "/**:\n  ros__parameters:\n    preset: iarc\n").unwrap();
        let text = "launch:\n  - arg: {name: seed, default: '3'}\n  - arg: {name: label, default: 'run-$(var seed)'}\n  - set_env: {name: ROS_AUTOMATIC_DISCOVERY_RANGE, value: LOCALHOST}\n  - node:\n      exec: sim_plant\n      name: plant\n      namespace: /team\n      param:\n        - {name: seed, value: $(var seed)}\n        - {name: tag, value: $(var label)}\n        - {name: sensor, value: {rate_hz: 5, sigma_pos: 0.1}}\n        - {from: p.yaml}\n      remap:\n        - {from: /planner/setpoint, to: /px4/setpoint}\n";
        let f = LaunchPlan::parse(text, &dir.join("x.yaml"), &[("seed".into(), "9".into())]).unwrap();
        assert_eq!(f.env, vec![("ROS_AUTOMATIC_DISCOVERY_RANGE".to_string(), "LOCALHOST".to_string())]);
        let joined = f.nodes[0].ros_args.join(" ");
        assert!(joined.contains("-r __node:=plant -r __ns:=/team"), "{joined}");
        assert!(joined.contains("-p seed:=9"), "{joined}");
        assert!(joined.contains("-p tag:=run-9"), "a default sees the arguments before it: {joined}");
        assert!(joined.contains("-p sensor.rate_hz:=5 -p sensor.sigma_pos:=0.1"), "{joined}");
        assert!(joined.contains(&format!("--params-file {}", dir.join("p.yaml").display())), "{joined}");
        assert!(joined.contains("-r /planner/setpoint:=/px4/setpoint"), "{joined}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn errors_name_what_is_wrong() {
        let dir = scratch("errors");
        let y = dir.join("y.yaml");
        let err = |text: &str, o: &[(String, String)]| LaunchPlan::parse(text, &y, o).unwrap_err().to_string();
        let e = err("launch:\n  - node: {exec: x, param: [{from: missing.yaml}]}\n", &[]);
        assert!(e.contains("missing.yaml does not exist"), "{e}");
        let e = err("launch:\n  - node: {exec: x, param: [{name: a, value: $(var nope)}]}\n", &[]);
        assert!(e.contains("unknown launch argument 'nope'"), "{e}");
        let e = err("launch:\n  - arg: {name: seed, default: '1'}\n  - node: {exec: x}\n", &[("sed".into(), "2".into())]);
        assert!(e.contains("no argument 'sed'") && e.contains("seed"), "{e}");
        let e = err("launch:\n  - group: {}\n", &[]);
        assert!(e.contains("unknown variant `group`") && e.contains("line 2"), "{e}");
        let e = err("launch:\n  - node: {exec: x, nmae: y}\n", &[]);
        assert!(e.contains("nmae"), "{e}");
        let e = err("launch:\n  - arg: {name: a, default: '$(var a)'}\n  - node: {exec: x}\n", &[]);
        assert!(e.contains("unknown launch argument 'a'"), "an argument cannot use itself: {e}");
        let e = err("launch:\n  - set_env: {name: X, value: '$(env SHEPHERD_SURELY_UNSET_VARIABLE)'}\n  - node: {exec: x}\n", &[]);
        assert!(e.contains("SHEPHERD_SURELY_UNSET_VARIABLE is not set"), "{e}");
        let ok = LaunchPlan::parse("launch:\n  - set_env: {name: X, value: '$(env SHEPHERD_SURELY_UNSET_VARIABLE fallback)'}\n  - node: {exec: x}\n", &y, &[]).unwrap();
        assert_eq!(ok.env[0].1, "fallback");
        let e = err("launch:\n  - arg: {name: a, default: '1'}\n", &[]);
        assert!(e.contains("no nodes"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
