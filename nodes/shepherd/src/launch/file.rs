//! The ROS 2 YAML launch format, as serde types: the entries this project uses (`arg`,
//! `set_env`, `node` with `exec`, `name`, `namespace`, `param` values or `from:` files,
//! `remap`). Anything else is refused by the parser, naming the line.
//!
//! ```yaml
//! launch:
//!   - arg: {name: seed, default: "1"}
//!   - set_env: {name: ROS_AUTOMATIC_DISCOVERY_RANGE, value: LOCALHOST}
//!   - node:
//!       exec: sim_plant
//!       name: sim_plant
//!       namespace: /
//!       param:
//!         - {name: seed, value: $(var seed)}
//!         - {from: params/sim.yaml}
//!       remap:
//!         - {from: /planner/setpoint, to: /fmu/setpoint}
//! ```

use serde::{Deserialize, Deserializer};

/// A launch file.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LaunchDoc {
    #[serde(with = "serde_yaml::with::singleton_map_recursive")]
    pub launch: Vec<Entry>,
}

/// One entry of the `launch:` list.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Entry {
    Arg(ArgDecl),
    SetEnv(SetEnv),
    Node(NodeDecl),
}

/// A launch argument, set with `--arg NAME:=VALUE` or taken from its default.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArgDecl {
    pub name: String,
    #[serde(default)]
    pub default: Option<Scalar>,
    #[serde(default)]
    pub description: Option<String>,
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SetEnv {
    pub name: String,
    pub value: Scalar,
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NodeDecl {
    pub exec: Scalar,
    /// Accepted for launch_ros compatibility; executables are found beside `shepherd` or on PATH.
    #[serde(default)]
    pub pkg: Option<Scalar>,
    #[serde(default)]
    pub name: Option<Scalar>,
    #[serde(default)]
    pub namespace: Option<Scalar>,
    #[serde(default)]
    pub param: Vec<ParamDecl>,
    #[serde(default)]
    pub remap: Vec<Remap>,
}

/// A node parameter: a value (a scalar, a list, or a group of nested values), or a ROS 2
/// parameter file.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(untagged, deny_unknown_fields)]
pub enum ParamDecl {
    File { from: Scalar },
    Value { name: Scalar, value: serde_yaml::Value },
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Remap {
    pub from: Scalar,
    pub to: Scalar,
}

/// A YAML scalar taken as text, as launch arguments are (`default: 1` is the text "1").
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Scalar(pub String);

impl<'de> Deserialize<'de> for Scalar {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        match serde_yaml::Value::deserialize(d)? {
            serde_yaml::Value::String(s) => Ok(Scalar(s)),
            serde_yaml::Value::Bool(b) => Ok(Scalar(b.to_string())),
            serde_yaml::Value::Number(n) => Ok(Scalar(n.to_string())),
            other => Err(serde::de::Error::custom(format!("expected a scalar (text, number or boolean), got {}", kind(&other)))),
        }
    }
}

pub(crate) fn kind(v: &serde_yaml::Value) -> &'static str {
    match v {
        serde_yaml::Value::Null => "nothing",
        serde_yaml::Value::Bool(_) => "a boolean",
        serde_yaml::Value::Number(_) => "a number",
        serde_yaml::Value::String(_) => "text",
        serde_yaml::Value::Sequence(_) => "a list",
        serde_yaml::Value::Mapping(_) => "a mapping",
        serde_yaml::Value::Tagged(_) => "a tagged value",
    }
}
