//! `ipc sweep SPEC --out DIR`: robustness sweeps over plant and controller parameters, every run
//! a closed-loop co-simulation through IPC_Plant.fmu and IPC_Controller.fmu.
//!
//! `ipc_sweep::plan` checks the SPEC and writes the sweep folder; this command then hands over to
//! the Python driver (the `ipc_sweep` package in python/, run with the project's .venv), which
//! distributes batches of runs on Dask (a local cluster by default, `--scheduler` for an existing
//! one); each batch runs through `ipc sweep-batch` (`ipc_sweep::batch`) on a worker. Results
//! stream into DIR/results.csv (or results.parquet/), `--resume` skips the runs already there,
//! and the driver writes DIR/report.html at the end.

use crate::paths::{self, FMU_LOOKUP};
use anyhow::{anyhow, Result};
use ipc_sweep::driver::{Driver, DriverOptions};
use ipc_sweep::plan::{prepare, Prepared, Request};
use std::path::PathBuf;

const AFTER: &str = "\
Examples:
  ipc sweep python/ipc_sweep/specs/length_friction.toml --out sweep/
  ipc sweep spec.toml --out sweep/ --scheduler tcp://head-node:8786
  ipc sweep spec.toml --out sweep/ --resume        # after an interruption: only the missing runs

One sweep at a time per DIR: DIR/sweep.lock is held until the sweep ends, and a second sweep into
the same DIR is refused with the PID of the one running. A parameter of one law (smc_*, afsmc_*)
multiplies only that law's runs. --scheduler is checked (a TCP connection) before anything is
written; a sweep refused before it starts leaves nothing in DIR.
";

/// Runs every point of SPEC with each controller through IPC_Plant.fmu and IPC_Controller.fmu,
/// distributed on Dask, and writes DIR/results.csv and DIR/report.html.
#[derive(clap::Args)]
#[command(after_help = format!("{AFTER}\n{FMU_LOOKUP}"))]
pub struct SweepArgs {
    /// The sweep specification (TOML)
    #[arg(value_name = "SPEC.toml")]
    spec: PathBuf,
    /// Output directory, relative to the current folder (not needed with --dry-run)
    #[arg(long, value_name = "DIR", required_unless_present = "dry_run")]
    out: Option<PathBuf>,
    /// Continue the sweep in DIR: runs already in its results are not redone
    #[arg(long)]
    resume: bool,
    /// Use an existing Dask cluster instead of a local one; the ipc binary, the FMUs and the task code are shipped
    /// to its workers, whose hosts need only python/cluster-requirements.txt (README)
    #[arg(long, value_name = "tcp://HOST:PORT", conflicts_with = "in_process", value_parser = scheduler_address)]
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
    /// Where IPC_Plant.fmu and IPC_Controller.fmu are [default: see below]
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

fn scheduler_address(v: &str) -> Result<String, ipc_sweep::scheduler::SchedulerError> {
    ipc_sweep::scheduler::host_port(v).map(|_| v.to_string())
}

/// A `--batch-seconds` value that is not a positive number.
#[derive(Debug, thiserror::Error)]
#[error("{0} is not a positive number")]
struct NotPositive(String);

fn positive(v: &str) -> Result<f64, NotPositive> {
    match v.parse::<f64>() {
        Ok(x) if x > 0.0 && x.is_finite() => Ok(x),
        _ => Err(NotPositive(v.to_string())),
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
    let fmu_dir = paths::fmu_dir(a.fmu_dir.as_deref())?.path;
    Ok(ipc_sweep::batch::run(&fmu_dir, a.input.as_deref())?)
}

pub fn run(a: SweepArgs) -> Result<()> {
    // The driver's Python, checked before anything is written.
    let driver = Driver { python: paths::driver_python(a.python.clone()), pythonpath: paths::driver_pythonpath() };
    let starts_driver = !(a.dry_run || a.prepare);
    let found = paths::fmu_dir(a.fmu_dir.as_deref())?;
    found.announce("sweep");
    let request = Request {
        spec: a.spec.clone(),
        out: a.out.as_deref().map(paths::absolute).transpose()?,
        fmu_dir: found.path,
        resume: a.resume,
        format: a.format.clone(),
        dry_run: a.dry_run,
    };
    if starts_driver {
        driver.check_python()?;
        if a.format.as_deref() == Some("parquet") {
            driver.check_parquet()?;
        }
        if let Some(address) = a.scheduler.as_deref() {
            // Before the folder exists: the driver would wait 30 s for it with results.csv open.
            ipc_sweep::scheduler::check_reachable(address).map_err(|e| anyhow!("{e}; nothing was written"))?;
        }
    }
    let (dir, lock) = match prepare(&request)? {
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
    let options = DriverOptions {
        scheduler: a.scheduler,
        workers: a.workers,
        batch_seconds: a.batch_seconds,
        in_process: a.in_process,
        no_report: a.no_report,
        no_progress: a.no_progress,
    };
    let exe = std::env::current_exe().map_err(|e| anyhow!("cannot locate the ipc binary: {e}"))?;
    // On Unix the driver takes this process's place: signals (Ctrl-C) and the exit status are its own.
    let code = driver.run(&dir, &exe, &options, lock)?;
    std::process::exit(code);
}
