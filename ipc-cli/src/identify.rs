//! `ipc identify FILE [FILE...] --out DIR`: what the simulation gets wrong, the named cause, the
//! extended model as FMU parameters, and the gain on held-out data (`ipc_identify`), checked by
//! re-simulating the held-out windows with the plant FMU itself.

use crate::paths;
use anyhow::{bail, Context, Result};
use ipc_identify::checks::Check;
use ipc_identify::pipeline::{self, EpisodeFile, PipelineError};
use ipc_identify::report::fmu_values;
use ipc_identify::{summary, ModelConfig, Options, Progress, ReadOptions};
use std::io::IsTerminal;
use std::path::Path;

mod args;
mod files;

pub use args::Args;
use files::{episode_name, input_files};

pub fn run(a: Args) -> Result<()> {
    let mut read = ReadOptions { theta_offset: a.theta_offset, theta_sign: a.theta_sign, ..ReadOptions::default() };
    read.columns.extend(a.columns);
    read.scale.extend(a.scales);
    let options = Options {
        horizon: a.horizon,
        max_effects: a.max_effects,
        min_gain: a.min_gain,
        threads: a.threads.map(|n| n as usize),
        ..Options::default()
    };
    let paths = input_files(&a.data)?;
    let files: Vec<EpisodeFile> =
        paths.iter().map(|p| EpisodeFile { name: episode_name(p, &paths), path: p.clone() }).collect();
    let record = pipeline::read_episodes(&files, &read).map_err(|e| match &e {
        // A column option that does not fit the file is the command line's mistake (exit 2).
        PipelineError::Read { usage: true, .. } => crate::error::usage(e.to_string()),
        _ => anyhow::Error::new(e),
    })?;
    print!("{}", summary::input(files.len(), &record));
    let mut skip: Vec<Check> = a.skip_checks.iter().flat_map(|c| c.checks()).collect();
    if a.force_free {
        skip.push(Check::Force);
    }
    pipeline::check(&record, &read, &skip)?;
    let nominal = match &a.params {
        Some(p) => nominal_from(p, record.data.x.is_none())?,
        None => ModelConfig::nominal(),
    };
    // The FMU to check with, before the fit (which takes a while): a given one must exist.
    let fmu_path = match &a.fmu {
        Some(p) if !p.is_file() => bail!("--fmu {}: no such file", p.display()),
        Some(p) => paths::absolute(p)?,
        None => paths::fmu_dir(None)?.path.join("IPC_Plant.fmu"),
    };
    let fmu_path = if fmu_path.exists() {
        eprintln!("ipc identify: the held-out windows are re-simulated with {}", fmu_path.display());
        Some(fmu_path)
    } else {
        eprintln!("ipc identify: no {} (see ipc --help): no re-simulation with the FMU", fmu_path.display());
        None
    };
    let out = paths::absolute(&a.out)?;
    let started = std::time::Instant::now();
    // Progress on stderr: one updated line on a terminal, a line per candidate in a log.
    let terminal = std::io::stderr().is_terminal();
    let show = |p: &Progress| {
        let line = format!(
            "ipc identify: round {} ({} accepted so far), fitting {}/{}: {} [{:.0} s]",
            p.round,
            p.round - 1,
            p.candidate,
            p.candidates,
            p.effect,
            started.elapsed().as_secs_f64()
        );
        if terminal {
            eprint!("\r\x1b[2K{line}");
        } else {
            eprintln!("{line}");
        }
    };
    let id = pipeline::identify(&record, nominal, &options, &show)?;
    if terminal {
        eprintln!();
    }
    let elapsed = started.elapsed().as_secs_f64();
    let fmu_check = match &fmu_path {
        Some(p) => Some(
            ipc_sim::replay::check_identification(p, &id)
                .with_context(|| format!("re-simulating with {}", p.display()))?,
        ),
        None => None,
    };
    // Everything is computed: now write, all files or none.
    let outputs = pipeline::outputs(&id, &record, fmu_check.as_ref(), elapsed);
    let files = [
        ("result.json".to_string(), serde_json::to_string_pretty(&outputs.result_json)?),
        (
            "parameters.ssv".to_string(),
            ipc_package::ssv::fmu_parameter_set(
                &ipc_plant_model::INFO,
                "identified",
                format!("ipc identify {}", env!("CARGO_PKG_VERSION")),
                &fmu_values(&id),
            )?,
        ),
        ("start_values.json".to_string(), serde_json::to_string_pretty(&outputs.start_values)?),
        ("report.html".to_string(), outputs.report_html),
    ];
    ipc_report::write_files(&out, &files)?;
    print!("{}", summary::result(&id, &outputs.scores, fmu_check.as_ref(), elapsed));
    for (name, _) in &files {
        println!("wrote {}", out.join(name).display());
    }
    Ok(())
}

/// The nominal model of `--params`, checked against the data's cart (fixed exactly when no x).
fn nominal_from(path: &Path, fixed: bool) -> Result<ModelConfig> {
    let params = ipc_package::plant_params::read(path)?;
    if let Some(given) = params.cart_fixed.filter(|&c| c != fixed) {
        bail!(
            "{}: cart_fixed = {given}, but the data {}: the cart is fixed exactly when no x is read \
             ({}), so remove cart_fixed or change the x column",
            path.display(),
            if fixed { "has no x column" } else { "has an x column" },
            if fixed { "name the column with --column x=NAME" } else { "--column x=- leaves it out" }
        );
    }
    if !params.ignored.is_empty() {
        println!(
            "{}: not used by the identification (start states come from the data; sensor and numerics are \
             not fitted): {}",
            path.display(),
            params.ignored.join(", ")
        );
    }
    Ok(params.config)
}
