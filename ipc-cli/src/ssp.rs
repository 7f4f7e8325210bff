//! `IPC_ClosedLoop.ssp`: the closed loop as an SSP 1.0 package, written by `ipc bundle`.

use std::path::Path;

pub fn write_closed_loop(_fmu_dir: &Path, _out_dir: &Path) -> Result<std::path::PathBuf, String> {
    Err("SSP export is being written".into())
}
