//! Default locations: the workspace this binary was built from, and its target folder.

use std::path::{Path, PathBuf};

/// Workspace root: the parent of this crate's manifest directory.
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("crate lies inside the workspace").to_path_buf()
}

/// `$CARGO_TARGET_DIR`, or the workspace's `target/`.
pub fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR").map(PathBuf::from).unwrap_or_else(|| workspace_root().join("target"))
}

/// Where `ipc bundle` writes the FMUs, and the other commands look for them.
pub fn fmu_dir() -> PathBuf {
    target_dir().join("fmu")
}
