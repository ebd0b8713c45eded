//! Generates Rust message types and MCAP schema texts from the `.msg` files: `msg/` (this
//! package, `shepherd_msgs`) and `upstream/<pkg>/msg/` (the standard interfaces reused).
//! One source of truth: nothing about a message layout is written by hand anywhere else.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

#[derive(Clone, Debug)]
enum Base {
    Prim(&'static str, &'static str), // (ros name, rust type)
    Str,
    Msg(String, String), // (pkg, Type)
}

#[derive(Clone, Debug)]
enum Arr {
    None,
    Fixed(usize),
    Seq,
}

#[derive(Clone, Debug)]
struct Field {
    name: String,
    base: Base,
    arr: Arr,
    default: Option<String>,
}

#[derive(Clone, Debug)]
struct Constant {
    name: String,
    base: Base,
    value: String,
}

#[derive(Clone, Debug)]
struct MsgDef {
    pkg: String,
    /// "msg", or "srv" for the halves of a service.
    kind: &'static str,
    name: String,
    text: String,
    fields: Vec<Field>,
    constants: Vec<Constant>,
}

const EMPTY_MEMBER: &str = "structure_needs_at_least_one_member";

const PRIMS: &[(&str, &str)] = &[
    ("bool", "bool"),
    ("byte", "u8"),
    ("char", "u8"),
    ("int8", "i8"),
    ("uint8", "u8"),
    ("int16", "i16"),
    ("uint16", "u16"),
    ("int32", "i32"),
    ("uint32", "u32"),
    ("int64", "i64"),
    ("uint64", "u64"),
    ("float32", "f32"),
    ("float64", "f64"),
];

const KEYWORDS: &[&str] = &["type", "match", "fn", "move", "ref", "loop", "mod", "use", "impl", "self", "struct", "enum", "trait", "where", "const", "static", "in", "as", "box", "crate", "dyn", "super", "async", "await", "yield", "override", "final", "abstract", "macro", "priv", "virtual", "do", "try", "unsafe", "pub", "mut", "let", "if", "else", "while", "for", "break", "continue", "return", "true", "false", "extern", "typeof", "unsized", "become"];

fn parse_base(pkg: &str, t: &str) -> Base {
    let t = t.split("<=").next().unwrap();
    if let Some((_, r)) = PRIMS.iter().find(|(n, _)| *n == t) {
        let name = PRIMS.iter().find(|(n, _)| *n == t).unwrap().0;
        return Base::Prim(name, r);
    }
    if t == "string" {
        return Base::Str;
    }
    if t == "wstring" {
        panic!("wstring is not supported");
    }
    match t.split_once('/') {
        Some((p, n)) => Base::Msg(p.to_string(), n.to_string()),
        None => Base::Msg(pkg.to_string(), t.to_string()),
    }
}

fn parse(pkg: &str, name: &str, text: &str) -> MsgDef {
    let mut fields = Vec::new();
    let mut constants = Vec::new();
    for (lineno, raw) in text.lines().enumerate() {
        let line = match raw.find('#') {
            Some(i) => &raw[..i],
            None => raw,
        }
        .trim();
        if line.is_empty() {
            continue;
        }
        let (ty, rest) = line.split_once(char::is_whitespace).unwrap_or_else(|| panic!("{pkg}/{name}:{}: no field name in '{raw}'", lineno + 1));
        let rest = rest.trim();
        let (ty_base, arr) = match ty.find('[') {
            Some(i) => {
                let inner = &ty[i + 1..ty.len() - 1];
                let arr = if inner.is_empty() || inner.starts_with("<=") { Arr::Seq } else { Arr::Fixed(inner.parse().unwrap_or_else(|_| panic!("{pkg}/{name}: bad array '{ty}'"))) };
                (&ty[..i], arr)
            }
            None => (ty, Arr::None),
        };
        let base = parse_base(pkg, ty_base);
        if let Some((cname, value)) = rest.split_once('=') {
            constants.push(Constant { name: cname.trim().to_string(), base, value: value.trim().to_string() });
        } else {
            let (fname, default) = match rest.split_once(char::is_whitespace) {
                Some((f, d)) => (f.to_string(), Some(d.trim().to_string())),
                None => (rest.to_string(), None),
            };
            fields.push(Field { name: fname, base, arr, default });
        }
    }
    if fields.is_empty() {
        // As rosidl: an IDL struct needs a member, so a constants-only message carries one byte.
        fields.push(Field { name: EMPTY_MEMBER.into(), base: Base::Prim("uint8", "u8"), arr: Arr::None, default: None });
    }
    MsgDef { pkg: pkg.into(), kind: "msg", name: name.into(), text: text.to_string(), fields, constants }
}

fn rust_base(b: &Base) -> String {
    match b {
        Base::Prim(_, r) => r.to_string(),
        Base::Str => "::std::string::String".into(),
        Base::Msg(p, n) => format!("crate::{p}::msg::{n}"),
    }
}

fn rust_type(f: &Field) -> String {
    let b = rust_base(&f.base);
    match f.arr {
        Arr::None => b,
        Arr::Fixed(n) => format!("[{b}; {n}]"),
        Arr::Seq => format!("Vec<{b}>"),
    }
}

fn literal(b: &Base, v: &str) -> String {
    match b {
        Base::Prim("bool", _) => match v {
            "true" | "True" | "1" => "true".into(),
            _ => "false".into(),
        },
        Base::Prim(_, r) if r.starts_with('f') => {
            if v.contains('.') || v.contains('e') {
                v.to_string()
            } else {
                format!("{v}.0")
            }
        }
        Base::Prim(..) => v.to_string(),
        Base::Str => format!("{:?}", v.trim_matches(|c| c == '"' || c == '\'')),
        Base::Msg(..) => panic!("message constants are not allowed"),
    }
}

fn default_expr(f: &Field) -> String {
    let one = |b: &Base| match (b, &f.default) {
        (_, Some(d)) if matches!(f.arr, Arr::None) => match b {
            Base::Str => format!("::std::string::String::from({})", literal(b, d)),
            _ => literal(b, d),
        },
        (Base::Str, _) => "::std::string::String::new()".into(),
        (Base::Msg(..), _) => format!("{}::default()", rust_base(b)),
        (Base::Prim("bool", _), _) => "false".into(),
        (Base::Prim(_, r), _) if r.starts_with('f') => "0.0".into(),
        (Base::Prim(..), _) => "0".into(),
    };
    match f.arr {
        Arr::None => one(&f.base),
        Arr::Fixed(n) => match (&f.base, &f.default) {
            (Base::Prim(..), None) => format!("[{}; {n}]", one(&f.base)),
            _ => format!("core::array::from_fn(|_| {})", one(&f.base)),
        },
        Arr::Seq => "Vec::new()".into(),
    }
}

fn ident(n: &str) -> String {
    if KEYWORDS.contains(&n) {
        format!("r#{n}")
    } else {
        n.to_string()
    }
}

fn deps(defs: &BTreeMap<(String, String), MsgDef>, key: &(String, String), seen: &mut BTreeSet<(String, String)>, order: &mut Vec<(String, String)>) {
    let def = defs.get(key).unwrap_or_else(|| panic!("unknown message type {}/{}", key.0, key.1));
    for f in &def.fields {
        if let Base::Msg(p, n) = &f.base {
            let k = (p.clone(), n.clone());
            if seen.insert(k.clone()) {
                order.push(k.clone());
                deps(defs, &k, seen, order);
            }
        }
    }
}

/// Schema text as rosbag2 writes it: the root definition, then each dependency once.
fn schema(defs: &BTreeMap<(String, String), MsgDef>, key: &(String, String)) -> String {
    let mut seen = BTreeSet::new();
    let mut order = Vec::new();
    deps(defs, key, &mut seen, &mut order);
    let mut s = defs[key].text.trim_end().to_string();
    s.push('\n');
    for k in order {
        s.push_str(&"=".repeat(80));
        s.push('\n');
        let _ = writeln!(s, "MSG: {}/{}", k.0, k.1);
        s.push_str(defs[&k].text.trim_end());
        s.push('\n');
    }
    s
}

fn collect(dir: &Path, pkg: &str, defs: &mut BTreeMap<(String, String), MsgDef>) {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())).map(|e| e.unwrap().path()).filter(|p| p.extension().is_some_and(|x| x == "msg")).collect();
    files.sort();
    for p in files {
        println!("cargo:rerun-if-changed={}", p.display());
        let name = p.file_stem().unwrap().to_str().unwrap().to_string();
        let text = std::fs::read_to_string(&p).unwrap();
        defs.insert((pkg.to_string(), name.clone()), parse(pkg, &name, &text));
    }
}

fn collect_srv(dir: &Path, pkg: &str, defs: &mut BTreeMap<(String, String), MsgDef>) {
    let Ok(rd) = std::fs::read_dir(dir) else { return };
    let mut files: Vec<PathBuf> = rd.map(|e| e.unwrap().path()).filter(|p| p.extension().is_some_and(|x| x == "srv")).collect();
    files.sort();
    for p in files {
        println!("cargo:rerun-if-changed={}", p.display());
        let name = p.file_stem().unwrap().to_str().unwrap().to_string();
        let text = std::fs::read_to_string(&p).unwrap();
        let (req, resp) = text.split_once("---").unwrap_or_else(|| panic!("{}: no '---'", p.display()));
        for (half, body) in [("Request", req), ("Response", resp)] {
            let n = format!("{name}_{half}");
            let mut d = parse(pkg, &n, body.trim_start_matches('\n'));
            d.kind = "srv";
            // Fields of service halves name message types of the same package.
            defs.insert((pkg.to_string(), n), d);
        }
    }
}

/// The `"package"` an UPSTREAM.json declares, if any.
fn declared_package(dir: &Path) -> Option<String> {
    let text = std::fs::read_to_string(dir.join("UPSTREAM.json")).ok()?;
    let line = text.lines().find(|l| l.trim_start().starts_with("\"package\""))?;
    let value = line.split_once(':')?.1.trim().trim_end_matches(',').trim();
    Some(value.trim_matches('"').to_string())
}

fn main() {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap());
    let mut defs = BTreeMap::new();
    collect(&root.join("msg"), "shepherd_msgs", &mut defs);
    let upstream = root.join("upstream");
    let mut pkgs: Vec<PathBuf> = std::fs::read_dir(&upstream).unwrap().map(|e| e.unwrap().path()).filter(|p| p.is_dir()).collect();
    pkgs.sort();
    // A directory of another release's layouts names the ROS package they belong to in its
    // UPSTREAM.json ("package"); the directory name then only names the Rust module.
    let mut ros_pkg: BTreeMap<String, String> = BTreeMap::new();
    for p in pkgs {
        let pkg = p.file_name().unwrap().to_str().unwrap().to_string();
        collect(&p.join("msg"), &pkg, &mut defs);
        collect_srv(&p.join("srv"), &pkg, &mut defs);
        ros_pkg.insert(pkg.clone(), declared_package(&p).unwrap_or(pkg));
    }
    println!("cargo:rerun-if-changed=msg");
    println!("cargo:rerun-if-changed=upstream");

    let mut out = String::from("// Generated by build.rs from the .msg files. Do not edit.\n\n");
    let by_pkg: BTreeMap<&str, Vec<&MsgDef>> = defs.values().fold(BTreeMap::new(), |mut m, d| {
        m.entry(d.pkg.as_str()).or_default().push(d);
        m
    });
    let mut registry = String::new();
    let mut versioned = String::new();
    let mut each = String::new();
    let mut srv_each = String::new();
    for (module, list) in &by_pkg {
        let pkg = ros_pkg.get(*module).map(String::as_str).unwrap_or(module);
        let _ = writeln!(out, "pub mod {module} {{");
        for kind in ["msg", "srv"] {
        let in_kind: Vec<&&MsgDef> = list.iter().filter(|d| d.kind == kind).collect();
        if in_kind.is_empty() {
            continue;
        }
        let _ = writeln!(out, "    #[allow(non_camel_case_types)]\n    pub mod {kind} {{");
        for d in in_kind {
            let key = (d.pkg.clone(), d.name.clone());
            let schema_text = schema(&defs, &key);
            let _ = writeln!(out, "        /// `{pkg}/{kind}/{}`.\n        #[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]\n        pub struct {} {{", d.name, d.name);
            for f in &d.fields {
                if f.name == EMPTY_MEMBER {
                    let _ = writeln!(out, "            #[serde(default)]");
                }
                if matches!(f.arr, Arr::Fixed(n) if n > 32) {
                    let _ = writeln!(out, "            #[serde(with = \"serde_big_array::BigArray\")]");
                }
                let _ = writeln!(out, "            pub {}: {},", ident(&f.name), rust_type(f));
            }
            let _ = writeln!(out, "        }}\n        impl Default for {} {{\n            fn default() -> Self {{\n                Self {{", d.name);
            for f in &d.fields {
                let _ = writeln!(out, "                    {}: {},", ident(&f.name), default_expr(f));
            }
            let _ = writeln!(out, "                }}\n            }}\n        }}");
            if !d.constants.is_empty() {
                let _ = writeln!(out, "        impl {} {{", d.name);
                for c in &d.constants {
                    let ty = match &c.base {
                        Base::Str => "&'static str".to_string(),
                        b => rust_base(b),
                    };
                    let _ = writeln!(out, "            pub const {}: {ty} = {};", c.name, literal(&c.base, &c.value));
                }
                let _ = writeln!(out, "        }}");
            }
            let _ = writeln!(out, "        impl ros2_client::Message for {} {{}}", d.name);
            let _ = writeln!(
                out,
                "        impl crate::RosMessage for {} {{\n            const PACKAGE: &'static str = {:?};\n            const KIND: &'static str = {:?};\n            const NAME: &'static str = {:?};\n            const SCHEMA: &'static str = {:?};\n        }}",
                d.name, pkg, kind, d.name, schema_text
            );
            if kind == "srv" {
                let _ = writeln!(srv_each, "        $m!($crate::{module}::srv::{}, {:?});", d.name, format!("{module}/srv/{}", d.name));
                continue;
            }
            let _ = writeln!(registry, "    ({:?}, {:?}, <{module}::msg::{} as crate::RosMessage>::SCHEMA),", format!("{pkg}/msg/{}", d.name), d.name, d.name);
            if let Some(v) = d.constants.iter().find(|c| c.name == "MESSAGE_VERSION") {
                let _ = writeln!(versioned, "    ({:?}, {}, <{module}::msg::{} as crate::RosMessage>::SCHEMA),", format!("{pkg}/msg/{}", d.name), v.value, d.name);
            }
            let _ = writeln!(each, "        $m!($crate::{module}::msg::{}, {:?});", d.name, format!("{module}/msg/{}", d.name));
        }
        let _ = writeln!(out, "    }}");
        }
        let _ = writeln!(out, "}}\n");
    }
    let _ = writeln!(out, "/// Every message type: (`pkg/msg/Type`, `Type`, schema text). A type vendored in two\n/// releases' layouts (px4_msgs) is listed once per layout, the primary one first.\npub const ALL_TYPES: &[(&str, &str, &str)] = &[\n{registry}];");
    let _ = writeln!(out, "/// Every layout with a `MESSAGE_VERSION` constant (PX4's versioned messages): (`pkg/msg/Type`,\n/// version, schema text).\npub const VERSIONED_TYPES: &[(&str, u32, &str)] = &[\n{versioned}];");
    let _ = writeln!(out, "/// Invokes `$m!(Type, \"pkg/msg/Type\")` for every message type.\n#[macro_export]\nmacro_rules! for_each_message_type {{\n    ($m:ident) => {{\n{each}    }};\n}}");
    let _ = writeln!(out, "/// Invokes `$m!(Type, \"pkg/srv/Type_Request\")` for every half of every service type.\n#[macro_export]\nmacro_rules! for_each_service_half {{\n    ($m:ident) => {{\n{srv_each}    }};\n}}");
    let dest = PathBuf::from(std::env::var("OUT_DIR").unwrap()).join("generated.rs");
    std::fs::write(dest, out).unwrap();
}
