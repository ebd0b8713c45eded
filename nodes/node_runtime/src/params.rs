//! Typed node parameters. Each node declares one parameter struct with `node_parameters!`;
//! its doc comments are the parameter descriptions, dotted names (`planner.rho`) reach
//! nested fields, and values from `--params-file` and `-p` land in the struct after a type
//! check, with errors that name the node, the key and the value.

use serde::{de::DeserializeOwned, Serialize};
use serde_json::Value;

use crate::args::{params_from_file, FileParam, RosArgs};
use crate::RuntimeError;

/// The parameters' descriptions, from their doc comments (implemented by `node_parameters!`).
pub trait ParamDocs {
    /// (top-level name, description) of each parameter.
    fn descriptions() -> Vec<(&'static str, String)>;
}

/// A node's parameter struct.
pub trait NodeParameters: ParamDocs + Serialize + DeserializeOwned + Default + Clone + Send + Sync + 'static {
    /// Checks the values together (ranges, consistency); names the bad parameter.
    fn validate(&self) -> Result<(), String> {
        Ok(())
    }
}

/// The longest span of time any option or parameter takes, s (about 11.6 days): beyond it a
/// duration, a deadline or an allocation sized by it is a mistake, not a wish.
pub const MAX_SECONDS: f64 = 1e6;

/// Checks that each named value is a finite number in `[lo, hi]`; the error names the first
/// that is not.
pub fn in_ranges(values: &[(&str, f64, f64, f64)]) -> Result<(), String> {
    for &(name, v, lo, hi) in values {
        if !(v.is_finite() && v >= lo && v <= hi) {
            return Err(format!("{name} = {v} must be a finite number from {lo} to {hi}"));
        }
    }
    Ok(())
}

/// A span of seconds from outside the process as a `Duration`: finite, from 0 to
/// [`MAX_SECONDS`], named in the error. The one conversion every seconds option and
/// parameter goes through.
pub fn seconds(name: &str, v: f64) -> Result<std::time::Duration, String> {
    in_ranges(&[(name, v, 0.0, MAX_SECONDS)])?;
    Ok(std::time::Duration::from_secs_f64(v))
}

/// Declares a node's parameter struct with defaults; doc comments become descriptions.
/// Lines `#[common] pub name: Type,` first take in a struct of parameters several nodes
/// share (itself declared with this macro): its members are the node's own top-level
/// parameters (serde's flatten), described where the shared struct declares them.
#[macro_export]
macro_rules! node_parameters {
    ($(#[$meta:meta])* pub struct $name:ident { $( #[common] pub $cfield:ident : $cty:ty , )* $( $(#[doc = $doc:literal])* pub $field:ident : $ty:ty = $default:expr ),* $(,)? }) => {
        $(#[$meta])*
        #[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
        pub struct $name { $( #[serde(flatten)] pub $cfield: $cty, )* $( $(#[doc = $doc])* pub $field: $ty ),* }
        impl Default for $name {
            fn default() -> Self {
                Self { $( $cfield: <$cty as Default>::default(), )* $( $field: $default ),* }
            }
        }
        impl $crate::params::ParamDocs for $name {
            fn descriptions() -> Vec<(&'static str, String)> {
                #[allow(unused_mut)]
                let mut d: Vec<(&'static str, String)> = Vec::new();
                $( d.extend(<$cty as $crate::params::ParamDocs>::descriptions()); )*
                d.extend([ $( (stringify!($field), concat!($($doc, "\n"),*).trim().replace('\n', " ")) ),* ]);
                d
            }
        }
    };
}

/// The flat dotted names and values of a parameter struct.
pub fn flatten<P: Serialize>(p: &P) -> Vec<(String, Value)> {
    let mut out = Vec::new();
    fn walk(prefix: &str, v: &Value, out: &mut Vec<(String, Value)>) {
        match v {
            Value::Object(m) => {
                for (k, v) in m {
                    let name = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                    walk(&name, v, out);
                }
            }
            other => out.push((prefix.to_string(), other.clone())),
        }
    }
    walk("", &serde_json::to_value(p).expect("parameters serialise"), &mut out);
    out
}

fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(n) if n.is_f64() => "a number",
        Value::Number(_) => "an integer",
        Value::String(_) => "a string",
        Value::Array(_) => "a list",
        Value::Object(_) => "a group",
    }
}

/// Sets dotted `name` to `value` in `tree`, checking that the parameter exists and that the
/// value has its type.
pub fn set(tree: &mut Value, node: &str, name: &str, value: Value) -> Result<(), RuntimeError> {
    let mut value = value;
    let mut cur = &mut *tree;
    for part in name.split('.') {
        cur = match cur.get_mut(part) {
            Some(c) => c,
            None => return Err(RuntimeError::UnknownParameter { node: node.into(), name: name.into() }),
        };
    }
    // An empty value (`-p name:=`, or a launch argument that expands to nothing) is YAML's
    // null: for a text parameter it is the empty text.
    if value.is_null() && cur.is_string() {
        value = Value::String(String::new());
    }
    let bad = |why: String| RuntimeError::BadParameter { node: node.into(), name: name.into(), value: value.to_string(), why };
    let ok = match (&*cur, &value) {
        (Value::Object(_), _) => return Err(bad("it is a group of parameters; set its members".into())),
        (Value::Null, _) => true,
        (Value::Number(d), Value::Number(v)) => !(d.is_u64() || d.is_i64()) || v.is_u64() || v.is_i64(),
        (Value::Bool(_), Value::Bool(_)) | (Value::String(_), Value::String(_)) | (Value::Array(_), Value::Array(_)) => true,
        _ => false,
    };
    if !ok {
        // YAML reads an integer too large for 64 bits as text.
        let out_of_range = matches!((&*cur, &value), (Value::Number(_), Value::String(s)) if s.parse::<f64>().is_ok_and(f64::is_finite));
        if out_of_range {
            return Err(bad(format!("{} out of range for {}", "a number", kind(cur))));
        }
        return Err(bad(format!("expected {}, got {}", kind(cur), kind(&value))));
    }
    if let Value::Number(v) = &value {
        if v.as_f64().is_some_and(|f| !f.is_finite()) {
            return Err(bad("must be finite".into()));
        }
    }
    *cur = value;
    Ok(())
}

/// The parameters a node started with `ros_args` as `name` in `namespace` resolves (its
/// `--ros-args` and parameter files, as the node itself reads them; a remapped `__node` or
/// `__ns` wins), without starting it.
pub fn of_command_line<P: NodeParameters>(ros_args: &[String], name: &str, namespace: &str) -> Result<P, RuntimeError> {
    let ros = RosArgs::parse(ros_args.iter().cloned(), name)?;
    let node = ros.node_name.clone().unwrap_or_else(|| name.to_string());
    let ns = ros.namespace.clone().unwrap_or_else(|| namespace.to_string());
    resolve::<P>(&node, &crate::args::qualify(&node, &ns), &ros)
}

/// The node's parameters: defaults, then each `--params-file` in order, then each `-p`.
pub fn resolve<P: NodeParameters>(node: &str, fq_name: &str, args: &RosArgs) -> Result<P, RuntimeError> {
    let mut tree = serde_json::to_value(P::default()).expect("parameters serialise");
    // Each value with where it came from: a parameter file, or the command line (None).
    let mut entries: Vec<(Option<&str>, FileParam)> = Vec::new();
    for f in &args.params_files {
        entries.extend(params_from_file(f, fq_name)?.into_iter().map(|p| (Some(f.as_str()), p)));
    }
    entries.extend(args.params.iter().map(|(name, value)| (None, FileParam { name: name.clone(), value: value.clone(), wildcard: false })));
    for (file, entry) in entries {
        apply_entry::<P>(&mut tree, node, entry).map_err(|e| match file {
            Some(path) => RuntimeError::InFile { path: path.to_string(), source: Box::new(e) },
            None => e,
        })?;
    }
    let p: P = serde_json::from_value(tree).map_err(|e| RuntimeError::Invalid { node: node.into(), why: e.to_string() })?;
    p.validate().map_err(|why| RuntimeError::Invalid { node: node.into(), why })?;
    Ok(p)
}

/// Sets one parameter in the tree, checking that `P` still takes it.
fn apply_entry<P: NodeParameters>(tree: &mut Value, node: &str, FileParam { name, value, wildcard }: FileParam) -> Result<(), RuntimeError> {
    let shown = serde_yaml::to_string(&value).map(|t| t.trim().to_string()).unwrap_or_else(|_| format!("{value:?}"));
    let bad = |why: String| RuntimeError::BadParameter { node: node.into(), name: name.clone(), value: shown.clone(), why };
    if let serde_yaml::Value::Number(n) = &value {
        if n.as_f64().is_some_and(|f| !f.is_finite()) {
            return Err(bad("must be finite".into()));
        }
    }
    let v = serde_json::to_value(&value).map_err(|e| bad(e.to_string()))?;
    match set(tree, node, &name, v) {
        Err(RuntimeError::UnknownParameter { .. }) if wildcard => {
            log::debug!("{node}: /** parameter '{name}' is not one of this node's; skipped");
            return Ok(());
        }
        r => r?,
    }
    // The struct must still take the value (a preset or policy name, an integer's range).
    if let Err(e) = serde_json::from_value::<P>(tree.clone()) {
        return Err(bad(e.to_string()));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seconds_and_ranges_name_what_is_out() {
        assert_eq!(seconds("timeout", 1.5).unwrap(), std::time::Duration::from_millis(1500));
        for bad in [f64::NAN, f64::INFINITY, -5.0, 1e300] {
            let e = seconds("timeout", bad).unwrap_err();
            assert!(e.starts_with(&format!("timeout = {bad} must be")), "{e}");
        }
        assert!(in_ranges(&[("a", 1.0, 0.0, 2.0), ("b", 3.0, 0.0, 2.0)]).unwrap_err().starts_with("b = 3"));
    }

    #[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize, Default)]
    pub struct Inner {
        pub rho: f64,
        pub samples: u32,
    }

    crate::node_parameters! {
        /// Test node parameters.
        pub struct TestParams {
            /// Use /clock.
            pub use_sim_time: bool = false,
            /// The policy.
            pub policy: String = "rollout".into(),
            /// Planner settings.
            pub planner: Inner = Inner { rho: 1.5, samples: 16 },
        }
    }

    impl NodeParameters for TestParams {
        fn validate(&self) -> Result<(), String> {
            if self.planner.rho <= 0.0 {
                return Err(format!("planner.rho = {} must be positive", self.planner.rho));
            }
            Ok(())
        }
    }

    fn args(ps: &[(&str, &str)]) -> RosArgs {
        // As the command line reads values: YAML, else text.
        RosArgs { params: ps.iter().map(|(k, v)| (k.to_string(), serde_yaml::from_str(v).unwrap_or_else(|_| serde_yaml::Value::String(v.to_string())))).collect(), ..RosArgs::default() }
    }

    #[test]
    fn an_empty_value_of_a_text_parameter_is_the_empty_text() {
        let p: TestParams = resolve("t", "/t", &args(&[("policy", "")])).unwrap();
        assert_eq!(p.policy, "");
        // ...but not of a number.
        assert!(resolve::<TestParams>("t", "/t", &args(&[("planner.rho", "")])).is_err());
    }

    #[test]
    fn overrides_land_in_the_struct() {
        let p: TestParams = resolve("t", "/t", &args(&[("use_sim_time", "true"), ("planner.rho", "2"), ("planner.samples", "8"), ("policy", "paper-lut")])).unwrap();
        assert!(p.use_sim_time);
        assert_eq!(p.planner, Inner { rho: 2.0, samples: 8 });
        assert_eq!(p.policy, "paper-lut");
        assert_eq!(<TestParams as crate::params::ParamDocs>::descriptions()[0], ("use_sim_time", "Use /clock.".to_string()));
        assert!(flatten(&p).iter().any(|(k, _)| k == "planner.samples"));
    }

    #[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
    #[serde(rename_all = "lowercase")]
    pub enum Mode {
        Fast,
        Slow,
    }

    crate::node_parameters! {
        /// Typed fields.
        pub struct TypedParams {
            /// A mode.
            pub mode: Mode = Mode::Fast,
            /// A count.
            pub count: u8 = 3,
        }
    }

    impl NodeParameters for TypedParams {}

    #[test]
    fn typed_fields_take_their_names_and_refuse_others_by_name() {
        let p: TypedParams = resolve("t", "/t", &args(&[("mode", "slow")])).unwrap();
        assert_eq!(p.mode, Mode::Slow);
        let e = resolve::<TypedParams>("t", "/t", &args(&[("mode", "warp")])).unwrap_err().to_string();
        assert!(e.contains("parameter 'mode' := warp") && e.contains("unknown variant `warp`"), "{e}");
        let e = resolve::<TypedParams>("t", "/t", &args(&[("count", "300")])).unwrap_err().to_string();
        assert!(e.contains("parameter 'count' := 300"), "{e}");
        let e = resolve::<TypedParams>("t", "/t", &args(&[("count", "99999999999999999999")])).unwrap_err().to_string();
        assert!(e.contains("parameter 'count'") && e.contains("out of range for an integer"), "{e}");
    }

    crate::node_parameters! {
        /// Shared by several nodes.
        pub struct SharedParams {
            /// Use /clock.
            pub use_sim_time: bool = false,
            /// A mode.
            pub mode: Mode = Mode::Fast,
        }
    }

    impl NodeParameters for SharedParams {}

    crate::node_parameters! {
        /// A node with the shared ones.
        pub struct WithShared {
            #[common] pub shared: SharedParams,
            /// A count.
            pub count: u8 = 3,
            /// Planner settings.
            pub planner: Inner = Inner { rho: 1.5, samples: 16 },
        }
    }

    impl NodeParameters for WithShared {}

    #[test]
    fn shared_parameters_are_the_nodes_own_top_level_names() {
        let p: WithShared = resolve("t", "/t", &args(&[("use_sim_time", "true"), ("mode", "slow"), ("count", "7"), ("planner.rho", "2")])).unwrap();
        assert_eq!((p.shared.use_sim_time, &p.shared.mode, p.count, p.planner.rho), (true, &Mode::Slow, 7, 2.0));
        let names: Vec<String> = flatten(&p).into_iter().map(|(k, _)| k).collect();
        assert_eq!(names, ["count", "mode", "planner.rho", "planner.samples", "use_sim_time"]);
        let docs: Vec<&str> = <WithShared as ParamDocs>::descriptions().into_iter().map(|(k, _)| k).collect();
        assert_eq!(docs, ["use_sim_time", "mode", "count", "planner"]);
        // Errors name the shared parameter as any other.
        let e = resolve::<WithShared>("t", "/t", &args(&[("mode", "warp")])).unwrap_err().to_string();
        assert!(e.contains("parameter 'mode' := warp") && e.contains("unknown variant `warp`"), "{e}");
        let e = resolve::<WithShared>("t", "/t", &args(&[("shared.mode", "slow")])).unwrap_err().to_string();
        assert!(e.contains("unknown parameter 'shared.mode'"), "{e}");
        let e = resolve::<WithShared>("t", "/t", &args(&[("use_sim_time", "7")])).unwrap_err().to_string();
        assert!(e.contains("parameter 'use_sim_time' := 7"), "{e}");
    }

    #[test]
    fn errors_name_key_and_value() {
        let e = resolve::<TestParams>("t", "/t", &args(&[("planner.rh0", "2")])).unwrap_err().to_string();
        assert!(e.contains("unknown parameter 'planner.rh0'"), "{e}");
        let e = resolve::<TestParams>("t", "/t", &args(&[("planner.rho", "fast")])).unwrap_err().to_string();
        assert!(e.contains("planner.rho") && e.contains("fast") && e.contains("expected a number, got a string"), "{e}");
        let e = resolve::<TestParams>("t", "/t", &args(&[("planner.samples", "1.5")])).unwrap_err().to_string();
        assert!(e.contains("expected an integer"), "{e}");
        let e = resolve::<TestParams>("t", "/t", &args(&[("planner.rho", "-1")])).unwrap_err().to_string();
        assert!(e.contains("planner.rho = -1 must be positive"), "{e}");
        let e = resolve::<TestParams>("t", "/t", &args(&[("planner.rho", ".nan")])).unwrap_err().to_string();
        assert!(e.contains("parameter 'planner.rho' := .nan") && e.contains("must be finite"), "{e}");
    }
}
