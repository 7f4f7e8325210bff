//! `ipc sweep SPEC --out DIR`: robustness sweeps over plant and controller parameters, every run
//! a closed-loop co-simulation through IPC_Plant.fmu and IPC_Controller.fmu.
//!
//! `ipc_sweep::plan` checks the SPEC and writes the sweep folder; this command then hands over to
//! the Python driver (the `ipc_sweep` package in python/, run with the project's .venv), which
//! distributes batches of runs on Dask (a local cluster by default, `--scheduler` for an existing
//! one); each batch runs through `ipc sweep-batch` (`ipc_sweep::batch`) on a worker. Results
//! stream into DIR/results.csv (or results.parquet/), `--resume` skips the runs already there,
//! and the driver writes DIR/report.html at the end.

use crate::paths::{fmu_dir, workspace_root};
use anyhow::{anyhow, Result};
use ipc_sweep::plan::{prepare, Prepared, Request};
use std::path::PathBuf;

const AFTER: &str = "\
Examples:
  ipc sweep python/ipc_sweep/specs/length_friction.toml --out sweep/
  ipc sweep spec.toml --out sweep/ --scheduler tcp://head-node:8786
  ipc sweep spec.toml --out sweep/ --resume        # after an interruption: only the missing runs

One sweep at a time per DIR: DIR/sweep.lock is held until the sweep ends, and a second sweep into
the same DIR is refused with the PID of the one running. A parameter of one law (smc_*, afsmc_*)
multiplies only that law's runs.";

/// Runs every point of SPEC with each controller through IPC_Plant.fmu and IPC_Controller.fmu,
/// distributed on Dask, and writes DIR/results.csv and DIR/report.html.
#[derive(clap::Args)]
#[command(after_help = AFTER)]
pub struct SweepArgs {
    /// The sweep specification (TOML)
    #[arg(value_name = "SPEC.toml")]
    spec: PathBuf,
    /// Output directory
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Continue the sweep in DIR: runs already in its results are not redone
    #[arg(long)]
    resume: bool,
    /// Use an existing Dask cluster instead of a local one; the ipc binary, the FMUs and the task code are shipped
    /// to its workers, whose hosts need only python/cluster-requirements.txt (README)
    #[arg(long, value_name = "tcp://HOST:PORT", conflicts_with = "in_process")]
    scheduler: Option<String>,
    /// Worker processes of the local cluster [default: one per core]
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..), conflicts_with_all = ["scheduler", "in_process"])]
    workers: Option<u32>,
    /// No Dask: run the batches one after the other in the driver
    #[arg(long)]
    in_process: bool,
    /// Results file format (parquet needs pyarrow) [default: csv]
    #[arg(long, value_parser = ["csv", "parquet"])]
    format: Option<String>,
    /// Target simulation time per batch [s] [default: 1.0]
    #[arg(long, value_name = "S", value_parser = positive)]
    batch_seconds: Option<f64>,
    /// Where IPC_Plant.fmu and IPC_Controller.fmu are [default: target/fmu]
    #[arg(long, value_name = "DIR")]
    fmu_dir: Option<PathBuf>,
    /// Python of the driver [default: .venv/bin/python, or $IPC_PYTHON]
    #[arg(long, value_name = "PATH")]
    python: Option<PathBuf>,
    /// Check and expand SPEC, print the summary, write nothing
    #[arg(long)]
    dry_run: bool,
    /// Write DIR/sweep.json and DIR/runs.jsonl but start no run (then: python -m ipc_sweep run DIR --ipc PATH)
    #[arg(long)]
    prepare: bool,
    /// Do not write DIR/report.html
    #[arg(long)]
    no_report: bool,
    /// No progress bar
    #[arg(long)]
    no_progress: bool,
}

fn positive(v: &str) -> Result<f64, String> {
    match v.parse::<f64>() {
        Ok(x) if x > 0.0 && x.is_finite() => Ok(x),
        _ => Err(format!("{v} is not a positive number")),
    }
}

/// `ipc sweep-batch [--fmu-dir DIR] [--input FILE]` (runs as JSON lines on stdin or in FILE).
#[derive(clap::Args)]
pub struct BatchArgs {
    /// Where IPC_Plant.fmu and IPC_Controller.fmu are [default: target/fmu]
    #[arg(long, value_name = "DIR")]
    fmu_dir: Option<PathBuf>,
    /// Read the runs from FILE instead of standard input
    #[arg(long, value_name = "FILE")]
    input: Option<PathBuf>,
}

pub fn run_batch(a: BatchArgs) -> Result<()> {
    ipc_sweep::batch::run(&a.fmu_dir.unwrap_or_else(fmu_dir), a.input.as_deref()).map_err(anyhow::Error::msg)
}

pub fn run(a: SweepArgs) -> Result<()> {
    // The driver's Python, checked before anything is written.
    let python = a
        .python
        .clone()
        .or_else(|| std::env::var_os("IPC_PYTHON").map(PathBuf::from))
        .unwrap_or_else(|| workspace_root().join(".venv/bin/python"));
    let starts_driver = !(a.dry_run || a.prepare);
    let fmu_dir = a.fmu_dir.clone().unwrap_or_else(fmu_dir);
    let request = Request {
        spec: a.spec.clone(),
        out: a.out.clone(),
        fmu_dir,
        resume: a.resume,
        format: a.format.clone(),
        dry_run: a.dry_run,
    };
    if starts_driver && !python.exists() {
        return Err(anyhow!(
            "no Python at {} for the Dask driver; run `bash scripts/setup.sh --install` (or give --python / $IPC_PYTHON)",
            python.display()
        ));
    }
    // The checkout's ipc_sweep goes first (the driver matches this binary); a Python with
    // ipc_sweep installed (`pip install ./python`) works without it.
    let mut pythonpath = std::ffi::OsString::from(workspace_root().join("python").as_os_str());
    if let Some(old) = std::env::var_os("PYTHONPATH") {
        pythonpath.push(":");
        pythonpath.push(old);
    }
    if starts_driver && a.format.as_deref() == Some("parquet") {
        // The driver would refuse too, but only after the folder is written.
        let probe = std::process::Command::new(&python)
            .args(["-c", "import pyarrow, pyarrow.parquet"])
            .env("PYTHONPATH", &pythonpath)
            .output()
            .map_err(|e| anyhow!("cannot start {}: {e}", python.display()))?;
        if !probe.status.success() {
            let why = String::from_utf8_lossy(&probe.stderr);
            let why = why.trim().lines().last().unwrap_or("import failed");
            return Err(anyhow!(
                "--format parquet needs pyarrow in the driver's Python {} ({why}); install it there \
                 (pip install \"./python[parquet]\", the version pinned in tests/python/requirements.txt), \
                 or leave out --format for CSV; nothing was written",
                python.display()
            ));
        }
    }
    let (dir, lock) = match prepare(&request).map_err(anyhow::Error::msg)? {
        Prepared::DryRun { summary, runs, columns } => {
            eprintln!("sweep: {summary}");
            println!("{runs} runs; columns: {}", columns.join(","));
            return Ok(());
        }
        Prepared::Ready { summary, dir, manifest, lock } => {
            eprintln!("sweep: {summary}");
            if a.prepare {
                println!("{}", manifest.display());
                return Ok(());
            }
            (dir, lock)
        }
    };

    let mut driver: Vec<String> = Vec::new();
    if let Some(s) = &a.scheduler {
        driver.extend(["--scheduler".into(), s.clone()]);
    }
    if let Some(n) = a.workers {
        driver.extend(["--workers".into(), n.to_string()]);
    }
    if let Some(s) = a.batch_seconds {
        driver.extend(["--batch-seconds".into(), s.to_string()]);
    }
    for (on, flag) in [(a.in_process, "--in-process"), (a.no_report, "--no-report"), (a.no_progress, "--no-progress")] {
        if on {
            driver.push(flag.into());
        }
    }
    let exe = std::env::current_exe().map_err(|e| anyhow!("cannot locate the ipc binary: {e}"))?;
    let mut cmd = std::process::Command::new(&python);
    cmd.args(["-m", "ipc_sweep", "run"]).arg(&dir).arg("--ipc").arg(&exe).args(&driver).env("PYTHONPATH", pythonpath);
    #[cfg(unix)]
    {
        use std::os::unix::process::CommandExt;
        // The driver holds DIR's lock from here on, without a moment in which it is free.
        lock.hand_over(&mut cmd).map_err(anyhow::Error::msg)?;
        // The driver takes this process's place: signals (Ctrl-C) and the exit status are its own.
        let e = cmd.exec();
        Err(anyhow!("cannot start {}: {e}", python.display()))
    }
    #[cfg(not(unix))]
    {
        // No exec to hand the lock over: the driver takes it itself (a short gap in which
        // another sweep could start first; the driver then refuses).
        drop(lock);
        let status = cmd.status().map_err(|e| anyhow!("cannot start {}: {e}", python.display()))?;
        std::process::exit(status.code().unwrap_or(1));
    }
}
