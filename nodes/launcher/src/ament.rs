//! Packages as ament_index finds them: the install prefix of a package is the first prefix of
//! `AMENT_PREFIX_PATH` whose resource index lists it
//! (`<prefix>/share/ament_index/resource_index/packages/<pkg>`, what
//! `ament_index_python.get_package_prefix` reads); its share files are under
//! `<prefix>/share/<pkg>` (`find-pkg-share`), and a node's `pkg` + `exec` is the executable
//! `<prefix>/lib/<pkg>/<exec>` (launch_ros `substitutions/executable_in_package.py`,
//! `ExecutableInPackage.perform`).

use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};

/// The install prefix of package `pkg`.
pub fn package_prefix(pkg: &str) -> Result<PathBuf, String> {
    let prefixes = std::env::var("AMENT_PREFIX_PATH").unwrap_or_default();
    for prefix in prefixes.split(':').filter(|p| !p.is_empty()) {
        let prefix = Path::new(prefix);
        if prefix.join("share/ament_index/resource_index/packages").join(pkg).exists() {
            return Ok(prefix.to_path_buf());
        }
    }
    Err(format!("package '{pkg}' not found: no prefix of AMENT_PREFIX_PATH ({}) lists it in share/ament_index/resource_index/packages", if prefixes.is_empty() { "unset".to_string() } else { prefixes }))
}

/// The directory of package `pkg`'s share files.
pub fn package_share(pkg: &str) -> Result<PathBuf, String> {
    Ok(package_prefix(pkg)?.join("share").join(pkg))
}

/// Executable `exec` of package `pkg`.
pub fn executable_in_package(exec: &str, pkg: &str) -> Result<PathBuf, String> {
    let prefix = package_prefix(pkg)?;
    let libexec = prefix.join("lib").join(pkg);
    if !libexec.is_dir() {
        return Err(format!("package '{pkg}' found at '{}', but libexec directory '{}' does not exist", prefix.display(), libexec.display()));
    }
    let path = libexec.join(exec);
    match std::fs::metadata(&path) {
        Ok(m) if m.is_file() && m.permissions().mode() & 0o111 != 0 => Ok(path),
        _ => Err(format!("executable '{exec}' not found on the libexec directory '{}'", libexec.display())),
    }
}
