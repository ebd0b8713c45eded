//! Reading input files boundedly. Every file a node or the CLI reads on a user's word (launch
//! files, parameter files, rules, LUT, predictor and DQN files, bag metadata) goes through
//! here, so that none of them can hang a reader, make it allocate without bound, or drive a
//! parser into quadratic time:
//!
//! - only regular files are read: a FIFO, a device (`/dev/zero`), a socket or a directory
//!   is refused at once, naming what it is; the file is opened without blocking, so a FIFO
//!   with no writer does not hang the open;
//! - each kind of file has a size limit, and reading stops one byte past it;
//! - YAML's flow nesting (`[[[[...` or `{{{{...`) is bounded before a YAML parser sees the
//!   text (a 100 000-deep document took 34 s to parse).

use std::io::Read;
use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
use std::path::{Path, PathBuf};

/// Size limits of the kinds of input file, in bytes.
pub mod limits {
    /// Launch files, parameter files, rules files, airframes, bag metadata: hand-written text.
    pub const CONFIG: u64 = 4 << 20;
    /// LUT and predictor files (JSON tables).
    pub const TABLE: u64 = 64 << 20;
    /// DQN weights (safetensors): the trainer's parameter cap at 4 bytes each, and room.
    pub const WEIGHTS: u64 = 80 << 20;
}

/// The deepest YAML flow nesting accepted (our files nest a handful of levels).
pub const MAX_YAML_DEPTH: usize = 64;

#[derive(Debug, thiserror::Error)]
pub enum InputError {
    #[error("cannot read {what} {path}: {source}")]
    Io { what: &'static str, path: PathBuf, source: std::io::Error },
    #[error("cannot read {what} {path}: it is {kind}, not a regular file")]
    NotRegular { what: &'static str, path: PathBuf, kind: &'static str },
    #[error("cannot read {what} {path}: it is larger than the {limit} bytes such a file may have")]
    TooLarge { what: &'static str, path: PathBuf, limit: u64 },
    #[error("cannot read {what} {path}: it is not UTF-8 text (byte {at})")]
    NotText { what: &'static str, path: PathBuf, at: usize },
    #[error("cannot read {what} {path}: its YAML nests deeper than {max} levels (line {line})")]
    TooDeep { what: &'static str, path: PathBuf, max: usize, line: usize },
}

/// What a file system object is, in words.
pub fn kind_of(t: std::fs::FileType) -> &'static str {
    if t.is_dir() {
        "a directory"
    } else if t.is_fifo() {
        "a FIFO"
    } else if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_socket() {
        "a socket"
    } else if t.is_file() {
        "a regular file"
    } else {
        "not a regular file"
    }
}

/// The bytes of the regular file at `path` (through symlinks), at most `limit` of them.
pub fn read_bytes(path: &Path, what: &'static str, limit: u64) -> Result<Vec<u8>, InputError> {
    let io = |source| InputError::Io { what, path: path.to_path_buf(), source };
    // O_NONBLOCK: opening a FIFO for reading would otherwise wait for a writer.
    let file = std::fs::OpenOptions::new().read(true).custom_flags(libc::O_NONBLOCK).open(path).map_err(io)?;
    let meta = file.metadata().map_err(io)?;
    if !meta.is_file() {
        return Err(InputError::NotRegular { what, path: path.to_path_buf(), kind: kind_of(meta.file_type()) });
    }
    if meta.len() > limit {
        return Err(InputError::TooLarge { what, path: path.to_path_buf(), limit });
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    // The file may grow while it is read: stop one byte past the limit.
    file.take(limit + 1).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > limit {
        return Err(InputError::TooLarge { what, path: path.to_path_buf(), limit });
    }
    Ok(bytes)
}

/// The text of the regular file at `path`, at most `limit` bytes of UTF-8.
pub fn read_text(path: &Path, what: &'static str, limit: u64) -> Result<String, InputError> {
    let bytes = read_bytes(path, what, limit)?;
    String::from_utf8(bytes).map_err(|e| InputError::NotText { what, path: path.to_path_buf(), at: e.utf8_error().valid_up_to() })
}

/// The text of a YAML file at `path`: `read_text`, then `yaml_depth_ok`.
pub fn read_yaml(path: &Path, what: &'static str, limit: u64) -> Result<String, InputError> {
    let text = read_text(path, what, limit)?;
    yaml_depth_ok(&text).map_err(|line| InputError::TooDeep { what, path: path.to_path_buf(), max: MAX_YAML_DEPTH, line })?;
    Ok(text)
}

/// Checks that `text`'s YAML flow collections (`[..]`, `{..}`) and block indentation nest at
/// most `MAX_YAML_DEPTH` levels; on failure, the line where it went too deep. Brackets in
/// quoted scalars and comments do not count. (JSON is YAML: this bounds JSON too.)
pub fn yaml_depth_ok(text: &str) -> Result<(), usize> {
    let mut depth = 0usize;
    let mut indents: Vec<usize> = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line_no = n + 1;
        if depth == 0 {
            // Block structure: each deeper indentation of a content line is one level.
            let body = line.trim_start_matches(' ');
            if !body.is_empty() && !body.starts_with('#') {
                let indent = line.len() - body.len();
                while indents.last().is_some_and(|&i| i >= indent) {
                    indents.pop();
                }
                indents.push(indent);
                // A `- ` item opens a level of its own beyond its indentation.
                let dashes = body.split_inclusive(' ').take_while(|t| t.trim_end() == "-").count();
                if indents.len() + dashes > MAX_YAML_DEPTH {
                    return Err(line_no);
                }
            }
        }
        let mut quote: Option<char> = None;
        let mut prev = ' ';
        let mut chars = line.chars().peekable();
        while let Some(c) = chars.next() {
            match quote {
                Some('\'') if c == '\'' => {
                    if chars.peek() == Some(&'\'') {
                        chars.next();
                    } else {
                        quote = None;
                    }
                }
                Some('"') if c == '\\' => {
                    chars.next();
                }
                Some(q) if c == q => quote = None,
                Some(_) => {}
                None => match c {
                    '#' if prev == ' ' || prev == '\t' => break,
                    '\'' | '"' if matches!(prev, ' ' | '\t' | '[' | '{' | ',' | ':') => quote = Some(c),
                    '[' | '{' => {
                        depth += 1;
                        if depth + indents.len() > MAX_YAML_DEPTH {
                            return Err(line_no);
                        }
                    }
                    ']' | '}' => depth = depth.saturating_sub(1),
                    _ => {}
                },
            }
            prev = c;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("input-file-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn devices_fifos_and_directories_are_refused_without_blocking() {
        let d = scratch("kinds");
        let fifo = d.join("fifo");
        let _ = std::fs::remove_file(&fifo);
        let c = std::ffi::CString::new(fifo.as_os_str().as_encoded_bytes()).unwrap();
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        // No writer: a blocking open would hang here.
        let e = read_text(&fifo, "rules file", limits::CONFIG).unwrap_err().to_string();
        assert!(e.contains("a FIFO, not a regular file") && e.contains("rules file"), "{e}");
        let e = read_bytes(Path::new("/dev/zero"), "DQN weights", limits::WEIGHTS).unwrap_err().to_string();
        assert!(e.contains("a character device"), "{e}");
        let e = read_text(&d, "launch file", limits::CONFIG).unwrap_err().to_string();
        assert!(e.contains("a directory"), "{e}");
        let e = read_text(&d.join("absent"), "launch file", limits::CONFIG).unwrap_err().to_string();
        assert!(e.contains("No such file"), "{e}");
    }

    #[test]
    fn files_past_their_limit_are_refused_and_others_read_whole() {
        let d = scratch("size");
        let f = d.join("big");
        std::fs::write(&f, vec![b'a'; 1001]).unwrap();
        assert!(matches!(read_bytes(&f, "x", 1000), Err(InputError::TooLarge { limit: 1000, .. })));
        assert_eq!(read_bytes(&f, "x", 1001).unwrap().len(), 1001);
        std::fs::write(&f, [0xffu8, 0xfe]).unwrap();
        assert!(matches!(read_text(&f, "x", 10), Err(InputError::NotText { at: 0, .. })));
    }

    #[test]
    fn yaml_nesting_is_bounded_in_flow_and_block_style() {
        assert!(yaml_depth_ok(&"[".repeat(100_000)).is_err());
        assert!(yaml_depth_ok(&format!("{}{}", "{a: ".repeat(65), "}".repeat(65))).is_err());
        assert!(yaml_depth_ok(&format!("{}{}", "[".repeat(60), "]".repeat(60))).is_ok());
        let block: String = (0..70).map(|k| format!("{}k{k}:\n", " ".repeat(k))).collect();
        assert_eq!(yaml_depth_ok(&block), Err(65));
        let dashes = format!("a:\n  {}x\n", "- ".repeat(70));
        assert!(yaml_depth_ok(&dashes).is_err());
        // Brackets in quotes and comments do not nest, and closing ones unwind.
        let many = "a: '[[[[[[[[[['\nb: \"{{{{{{{{{{{{\"\n# [[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[\n".repeat(10);
        assert!(yaml_depth_ok(&many).is_ok());
        let flat = "k: [1, [2, [3]]]\n".repeat(10_000);
        assert!(yaml_depth_ok(&flat).is_ok());
        // This repo's launch files pass.
        for f in std::fs::read_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../../launch_configs")).unwrap() {
            let p = f.unwrap().path();
            if p.extension().is_none_or(|e| e != "yaml") {
                continue;
            }
            assert!(yaml_depth_ok(&std::fs::read_to_string(&p).unwrap()).is_ok(), "{}", p.display());
        }
    }
}
