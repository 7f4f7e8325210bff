//! Handing a prepared sweep folder to the Python driver (`python -m ipc_sweep run DIR --ipc PATH`,
//! the package in python/): its checks before anything is written (a Python there, pyarrow for
//! Parquet), its command line, and the hand-over of the folder's lock (on Unix by exec, so that the
//! lock never lapses and the driver's exit status and signals are the sweep's).

use crate::lock::{DirLock, LockError};
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Why the driver cannot be started.
#[derive(Debug, thiserror::Error)]
pub enum DriverError {
    #[error(
        "no Python at {} for the Dask driver; run `bash scripts/setup.sh --install` (or give --python / $IPC_PYTHON)",
        .python.display()
    )]
    NoPython { python: PathBuf },
    #[error("cannot start {}: {source}", .python.display())]
    Start { python: PathBuf, source: std::io::Error },
    /// `why` is the last line of the failed import's error output.
    #[error(
        "--format parquet needs pyarrow in the driver's Python {} ({why}); install it there \
         (pip install \"./python[parquet]\", the version pinned in tests/python/requirements.txt), \
         or leave out --format for CSV; nothing was written",
        .python.display()
    )]
    NoPyarrow { python: PathBuf, why: String },
    #[error(transparent)]
    Lock(#[from] LockError),
}

/// The driver's options besides the folder (`python -m ipc_sweep run --help`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DriverOptions {
    /// An existing Dask cluster's scheduler address.
    pub scheduler: Option<String>,
    /// Worker processes of a local cluster.
    pub workers: Option<u32>,
    /// Target simulation time per batch [s].
    pub batch_seconds: Option<f64>,
    pub in_process: bool,
    pub no_report: bool,
    pub no_progress: bool,
}

impl DriverOptions {
    /// The options as the driver's arguments.
    pub fn args(&self) -> Vec<String> {
        let mut args: Vec<String> = Vec::new();
        if let Some(s) = &self.scheduler {
            args.extend(["--scheduler".into(), s.clone()]);
        }
        if let Some(n) = self.workers {
            args.extend(["--workers".into(), n.to_string()]);
        }
        if let Some(s) = self.batch_seconds {
            args.extend(["--batch-seconds".into(), s.to_string()]);
        }
        for (on, flag) in
            [(self.in_process, "--in-process"), (self.no_report, "--no-report"), (self.no_progress, "--no-progress")]
        {
            if on {
                args.push(flag.into());
            }
        }
        args
    }
}

/// The driver's Python and the PYTHONPATH that finds the `ipc_sweep` package.
#[derive(Clone, Debug)]
pub struct Driver {
    pub python: PathBuf,
    pub pythonpath: OsString,
}

impl Driver {
    /// The Python must exist (checked before the folder is written).
    pub fn check_python(&self) -> Result<(), DriverError> {
        if self.python.exists() {
            Ok(())
        } else {
            Err(DriverError::NoPython { python: self.python.clone() })
        }
    }

    /// `--format parquet`: pyarrow must import in the driver's Python. The driver would refuse
    /// too, but only after the folder is written.
    pub fn check_parquet(&self) -> Result<(), DriverError> {
        let probe = Command::new(&self.python)
            .args(["-c", "import pyarrow, pyarrow.parquet"])
            .env("PYTHONPATH", &self.pythonpath)
            .output()
            .map_err(|source| DriverError::Start { python: self.python.clone(), source })?;
        if probe.status.success() {
            return Ok(());
        }
        let why = String::from_utf8_lossy(&probe.stderr);
        let why = why.trim().lines().last().unwrap_or("import failed").to_string();
        Err(DriverError::NoPyarrow { python: self.python.clone(), why })
    }

    /// `python -m ipc_sweep run DIR --ipc IPC [options]`.
    pub fn command(&self, dir: &Path, ipc: &Path, options: &DriverOptions) -> Command {
        let mut cmd = Command::new(&self.python);
        cmd.args(["-m", "ipc_sweep", "run"])
            .arg(dir)
            .arg("--ipc")
            .arg(ipc)
            .args(options.args())
            .env("PYTHONPATH", &self.pythonpath);
        cmd
    }

    /// Run the driver on the folder `lock` holds. On Unix the driver takes this process's place
    /// (exec) with the lock handed over, so this returns only if it could not be started;
    /// elsewhere the lock is released first (a short gap in which another sweep could start
    /// first; the driver then refuses) and the driver's exit code is returned.
    pub fn run(&self, dir: &Path, ipc: &Path, options: &DriverOptions, lock: DirLock) -> Result<i32, DriverError> {
        let mut cmd = self.command(dir, ipc, options);
        #[cfg(unix)]
        {
            use std::os::unix::process::CommandExt;
            lock.hand_over(&mut cmd)?;
            let source = cmd.exec();
            Err(DriverError::Start { python: self.python.clone(), source })
        }
        #[cfg(not(unix))]
        {
            drop(lock);
            let status = cmd.status().map_err(|source| DriverError::Start { python: self.python.clone(), source })?;
            Ok(status.code().unwrap_or(1))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_command_line_carries_each_option_once() {
        let driver = Driver { python: "/opt/py/bin/python".into(), pythonpath: "/repo/python".into() };
        let options = DriverOptions {
            scheduler: Some("tcp://head:8786".into()),
            workers: None,
            batch_seconds: Some(0.25),
            in_process: false,
            no_report: true,
            no_progress: false,
        };
        let cmd = driver.command(Path::new("/sweeps/a"), Path::new("/bin/ipc"), &options);
        assert_eq!(cmd.get_program(), "/opt/py/bin/python");
        let args: Vec<String> = cmd.get_args().map(|a| a.to_string_lossy().into_owned()).collect();
        assert_eq!(
            args,
            [
                "-m",
                "ipc_sweep",
                "run",
                "/sweeps/a",
                "--ipc",
                "/bin/ipc",
                "--scheduler",
                "tcp://head:8786",
                "--batch-seconds",
                "0.25",
                "--no-report"
            ]
        );
        let envs: Vec<_> = cmd.get_envs().collect();
        assert_eq!(envs, [(std::ffi::OsStr::new("PYTHONPATH"), Some(std::ffi::OsStr::new("/repo/python")))]);
        assert!(DriverOptions::default().args().is_empty());
    }

    #[test]
    fn a_missing_python_or_pyarrow_is_named_with_the_fix() {
        let python = std::env::temp_dir().join("ipc-sweep-no-such-python");
        let driver = Driver { python: python.clone(), pythonpath: OsString::new() };
        let e = driver.check_python().unwrap_err();
        assert!(matches!(&e, DriverError::NoPython { python: p } if *p == python), "{e}");
        assert!(e.to_string().contains("scripts/setup.sh --install"), "{e}");
        assert!(matches!(driver.check_parquet(), Err(DriverError::Start { .. })));

        // A stand-in "python" that fails the import as Python would. In the same test as the
        // spawn above: a script written while another thread forks can be "text file busy".
        let dir = std::env::temp_dir().join(format!("ipc-sweep-driver-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let python = dir.join("python");
        std::fs::write(
            &python,
            "#!/bin/sh\necho 'Traceback' >&2\necho \"ModuleNotFoundError: No module named 'pyarrow'\" >&2\nexit 1\n",
        )
        .unwrap();
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(&python, std::fs::Permissions::from_mode(0o755)).unwrap();
            let driver = Driver { python: python.clone(), pythonpath: OsString::new() };
            driver.check_python().unwrap();
            match driver.check_parquet() {
                Err(DriverError::NoPyarrow { why, .. }) => {
                    assert_eq!(why, "ModuleNotFoundError: No module named 'pyarrow'")
                }
                other => panic!("{other:?}"),
            }
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
