//! Cache of fitted predictors and built tables, keyed by everything they depend on, so
//! that `shepherd sim` needs no preparation step and pays for a build only once.

use std::path::PathBuf;

/// `$SHEPHERD_CACHE_DIR`, else `$XDG_CACHE_HOME/shepherd`, else `~/.cache/shepherd`.
pub fn cache_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("SHEPHERD_CACHE_DIR") {
        return PathBuf::from(d);
    }
    if let Some(d) = std::env::var_os("XDG_CACHE_HOME") {
        return PathBuf::from(d).join("shepherd");
    }
    if let Some(h) = std::env::var_os("HOME") {
        return PathBuf::from(h).join(".cache").join("shepherd");
    }
    PathBuf::from("target").join("shepherd-cache")
}

pub fn path(name: &str) -> PathBuf {
    cache_dir().join(name)
}
