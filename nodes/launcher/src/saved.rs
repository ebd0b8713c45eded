//! What a bag keeps of the launch that recorded it (`launch.json` in the bag directory):
//! each node's executable, name, namespace and `--ros-args`, with its parameter files and
//! the files its parameters name (`*_file`, e.g. the decider's LUT or predictor) copied
//! into the bag, so the nodes' parameters can be resolved again offline, anywhere.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::plan::{LaunchPlan, NodeSpec};

pub const SAVED_LAUNCH: &str = "launch.json";

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SavedLaunch {
    pub nodes: Vec<SavedNode>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SavedNode {
    pub exec: String,
    pub name: String,
    pub namespace: String,
    /// As given, with the paths of copied files relative to the bag directory.
    pub ros_args: Vec<String>,
}

#[derive(Debug, thiserror::Error)]
pub enum SavedError {
    #[error("cannot {what} {path}: {source}")]
    Io { what: &'static str, path: PathBuf, source: std::io::Error },
    #[error("{path}: not a saved launch: {source}")]
    Parse { path: PathBuf, source: serde_json::Error },
}

fn io<'a>(what: &'static str, path: &'a Path) -> impl FnOnce(std::io::Error) -> SavedError + 'a {
    move |source| SavedError::Io { what, path: path.to_path_buf(), source }
}

/// The parameter a `-p NAME:=VALUE` argument names a file with, if it does (`NAME` ends in
/// `_file` and `VALUE` is an existing file).
fn file_param(arg: &str) -> Option<(&str, &Path)> {
    let (name, value) = arg.split_once(":=")?;
    (name.ends_with("_file") && !value.is_empty() && Path::new(value).is_file()).then(|| (name, Path::new(value)))
}

/// Writes `launch.json` (and copies of the files it refers to) into the bag directory.
pub fn save_launch(bag: &Path, plan: &LaunchPlan) -> Result<(), SavedError> {
    let mut copied = 0;
    let mut copy = |src: &Path, sub: &str| -> Result<String, SavedError> {
        let dir = bag.join(sub);
        std::fs::create_dir_all(&dir).map_err(io("create", &dir))?;
        let base = src.file_name().and_then(|s| s.to_str()).unwrap_or("file");
        let rel = format!("{sub}/{copied}_{base}");
        copied += 1;
        std::fs::copy(src, bag.join(&rel)).map_err(io("copy into the bag", src))?;
        Ok(rel)
    };
    let mut nodes = Vec::new();
    for n in &plan.nodes {
        let mut args = Vec::new();
        let mut it = n.ros_args.iter();
        while let Some(a) = it.next() {
            args.push(a.clone());
            match a.as_str() {
                "--params-file" => {
                    let Some(src) = it.next() else { break };
                    args.push(copy(Path::new(src), "params")?);
                }
                "-p" => {
                    let Some(p) = it.next() else { break };
                    match file_param(p) {
                        Some((name, src)) => args.push(format!("{name}:={}", copy(src, "assets")?)),
                        None => args.push(p.clone()),
                    }
                }
                _ => {}
            }
        }
        nodes.push(SavedNode { exec: n.exec.clone(), name: n.name.clone(), namespace: n.namespace.clone(), ros_args: args });
    }
    let path = bag.join(SAVED_LAUNCH);
    std::fs::write(&path, serde_json::to_string_pretty(&SavedLaunch { nodes }).expect("plain data serialises")).map_err(io("write", &path))
}

impl SavedLaunch {
    /// The saved launch of a bag directory, if it has one.
    pub fn load(bag: &Path) -> Result<Option<SavedLaunch>, SavedError> {
        let path = bag.join(SAVED_LAUNCH);
        if !path.exists() {
            return Ok(None);
        }
        let text = std::fs::read_to_string(&path).map_err(io("read", &path))?;
        Ok(Some(serde_json::from_str(&text).map_err(|source| SavedError::Parse { path: path.clone(), source })?))
    }

    /// How the node running `exec` was started, its files pointing at the bag's copies (so
    /// its parameters resolve as that node resolved them at start).
    pub fn node(&self, bag: &Path, exec: &str) -> Option<NodeSpec> {
        // With several node sets (namespaces), the first one's.
        let n = self.nodes.iter().find(|n| n.exec == exec)?;
        let mut args = n.ros_args.clone();
        for k in 1..args.len() {
            let value = &args[k];
            let rewritten = match args[k - 1].as_str() {
                "--params-file" => Some(bag.join(value).display().to_string()),
                "-p" => match value.split_once(":=") {
                    Some((name, v)) if name.ends_with("_file") && (v.starts_with("assets/") || v.starts_with("params/")) => Some(format!("{name}:={}", bag.join(v).display())),
                    _ => None,
                },
                _ => None,
            };
            if let Some(r) = rewritten {
                args[k] = r;
            }
        }
        Some(NodeSpec { exec: n.exec.clone(), name: n.name.clone(), namespace: n.namespace.clone(), ros_args: args, ..NodeSpec::default() })
    }
}
