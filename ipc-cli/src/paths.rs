//! Where things are when `ipc` on the PATH may be a link into another checkout (setup.sh links
//! `~/.cargo/bin/ipc` to the last checkout that ran it): the FMUs are found in the documented
//! order of [`FMU_LOOKUP`], the checkout is the one containing the current folder, and outputs
//! are relative to the current folder. Every path handed out is absolute, so messages name it.

use anyhow::{anyhow, Context, Result};
use std::path::{Path, PathBuf};

/// Environment variable naming the FMU folder (after `--fmu-dir`, before any checkout).
pub const FMU_DIR_ENV: &str = "IPC_FMU_DIR";

/// The lookup order, for the help texts.
pub const FMU_LOOKUP: &str = "\
FMUs (IPC_Plant.fmu, IPC_Controller.fmu) are taken from the first of:
  1. --fmu-dir DIR
  2. $IPC_FMU_DIR
  3. target/fmu of the checkout containing the current folder (the nearest folder upwards whose
     Cargo.toml is a workspace with ipc-cli); used even when not built, so that one checkout
     never runs another's FMUs
  4. outside any checkout: the target/fmu beside this binary's target/release/ (its own checkout's)
Every run prints the FMU folder it used, as an absolute path, on standard error.";

/// The FMU folder a command uses, and which rule of [`FMU_LOOKUP`] chose it.
pub struct FmuDir {
    pub path: PathBuf,
    pub why: &'static str,
}

impl FmuDir {
    /// The line on standard error that says which FMUs this run uses.
    pub fn announce(&self, command: &str) {
        eprintln!("ipc {command}: FMUs from {} ({})", self.path.display(), self.why);
    }
}

/// Resolve the FMU folder: `given` (--fmu-dir), else the environment, else a checkout's.
pub fn fmu_dir(given: Option<&Path>) -> Result<FmuDir> {
    let env = std::env::var_os(FMU_DIR_ENV).filter(|v| !v.is_empty()).map(PathBuf::from);
    let (path, why) = match (given, env) {
        (Some(p), _) => (p.to_path_buf(), "--fmu-dir"),
        (None, Some(p)) => (p, "$IPC_FMU_DIR"),
        (None, None) => match current_checkout() {
            Some(root) => (target_dir(&root).join("fmu"), "the checkout containing the current folder"),
            None => (binary_fmu_dir()?, "next to the ipc binary; the current folder is in no checkout"),
        },
    };
    Ok(FmuDir { path: absolute(&path)?, why })
}

/// `<exe>/../../fmu`: target/release/ipc -> target/fmu (the link on the PATH resolved).
fn binary_fmu_dir() -> Result<PathBuf> {
    let exe = std::env::current_exe().context("cannot locate the ipc binary")?;
    let exe = exe.canonicalize().unwrap_or(exe);
    exe.parent()
        .and_then(Path::parent)
        .map(|target| target.join("fmu"))
        .ok_or_else(|| anyhow!("{}: no folder above the binary to look for fmu/ in", exe.display()))
}

/// The checkout containing the current folder, if any.
pub fn current_checkout() -> Option<PathBuf> {
    let cwd = std::env::current_dir().ok()?;
    cwd.ancestors().find(|d| is_ipc_workspace(d)).map(Path::to_path_buf)
}

/// The checkout to build and to take `.venv` and `python/` from: the one containing the current
/// folder, else the one this binary was built in (if it is still there).
pub fn checkout() -> Result<PathBuf> {
    let built_in = Path::new(env!("CARGO_MANIFEST_DIR")).parent().map(Path::to_path_buf);
    current_checkout().or_else(|| built_in.filter(|d| is_ipc_workspace(d))).ok_or_else(|| {
        anyhow!(
            "the current folder is in no checkout of this project, and the one ipc was built in is gone: cd into one"
        )
    })
}

/// The Python of the sweep driver: `given` (--python), `$IPC_PYTHON`, or the checkout's `.venv`.
pub fn driver_python(given: Option<PathBuf>) -> PathBuf {
    given
        .or_else(|| std::env::var_os("IPC_PYTHON").map(PathBuf::from))
        .or_else(|| checkout().ok().map(|c| c.join(".venv/bin/python")))
        .unwrap_or_else(|| PathBuf::from(".venv/bin/python"))
}

/// PYTHONPATH for the driver: the checkout's `python/` first (the driver matches this binary; a
/// Python with ipc_sweep installed, `pip install ./python`, works without it), then the caller's.
pub fn driver_pythonpath() -> std::ffi::OsString {
    let mut path = checkout().map(|c| c.join("python").into_os_string()).unwrap_or_default();
    if let Some(old) = std::env::var_os("PYTHONPATH").filter(|o| !o.is_empty()) {
        if !path.is_empty() {
            path.push(":");
        }
        path.push(old);
    }
    path
}

/// A folder whose Cargo.toml is a workspace with the member `ipc-cli`.
fn is_ipc_workspace(dir: &Path) -> bool {
    let Ok(text) = std::fs::read_to_string(dir.join("Cargo.toml")) else { return false };
    let Ok(manifest) = text.parse::<toml::Table>() else { return false };
    let members = manifest.get("workspace").and_then(|w| w.get("members")).and_then(|m| m.as_array());
    members.is_some_and(|m| m.iter().any(|v| v.as_str() == Some("ipc-cli")))
}

/// `$CARGO_TARGET_DIR` (as cargo takes it, relative to the current folder), or `checkout/target`.
pub fn target_dir(checkout: &Path) -> PathBuf {
    match std::env::var_os("CARGO_TARGET_DIR").filter(|v| !v.is_empty()) {
        Some(t) => std::path::absolute(PathBuf::from(t)).unwrap_or_default(),
        None => checkout.join("target"),
    }
}

/// An output path as given, or `default`, relative to the current folder, made absolute.
pub fn output(given: Option<PathBuf>, default: &str) -> Result<PathBuf> {
    absolute(&given.unwrap_or_else(|| PathBuf::from(default)))
}

pub fn absolute(p: &Path) -> Result<PathBuf> {
    std::path::absolute(p).with_context(|| format!("{}: cannot make the path absolute", p.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_workspace_is_this_project_s_only_with_ipc_cli_among_its_members() {
        let dir = std::env::temp_dir().join(format!("ipc-paths-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("Cargo.toml"), "[workspace]\nmembers = [\"ipc-sim\", \"ipc-cli\"]\n").unwrap();
        assert!(is_ipc_workspace(&dir));
        std::fs::write(dir.join("Cargo.toml"), "[workspace]\nmembers = [\"other\"]\n").unwrap();
        assert!(!is_ipc_workspace(&dir));
        std::fs::write(dir.join("Cargo.toml"), "[package]\nname = \"ipc-cli\"\n").unwrap();
        assert!(!is_ipc_workspace(&dir));
        std::fs::remove_dir_all(&dir).unwrap();
        // This crate's own workspace is one.
        assert!(is_ipc_workspace(Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap()));
    }
}
