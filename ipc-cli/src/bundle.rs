//! `ipc bundle`: build the FMU libraries in release mode and pack the FMU archives and the SSP.

use crate::paths::{fmu_dir, target_dir, workspace_root};
use anyhow::{bail, Context, Result};
use ipc_package::{cargo_library_file, pack, ssp, FMUS};
use std::path::PathBuf;
use std::process::Command;

#[derive(clap::Args)]
#[command(after_help = "Example:\n  ipc bundle --out dist/    # dist/IPC_Plant.fmu, dist/IPC_Controller.fmu, dist/IPC_ClosedLoop.ssp")]
pub struct Args {
    /// Output folder [default: target/fmu]
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Pack the libraries already in target/release instead of building them first
    #[arg(long)]
    no_build: bool,
}

/// Build all FMU libraries with cargo (release profile).
fn build_libraries() -> Result<()> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut cmd = Command::new(cargo);
    cmd.current_dir(workspace_root()).args(["build", "--release", "--lib"]);
    for f in FMUS {
        cmd.args(["-p", f.package]);
    }
    let status = cmd.status().context("could not run cargo")?;
    if !status.success() {
        bail!("cargo build of the FMU libraries failed ({status})");
    }
    Ok(())
}

pub fn run(args: Args) -> Result<()> {
    let out_dir = args.out.unwrap_or_else(fmu_dir);
    if !args.no_build {
        build_libraries()?;
    }
    for spec in FMUS {
        let lib = target_dir().join("release").join(cargo_library_file(spec.library));
        let path = pack(spec, &lib, &out_dir)?;
        println!("wrote {}", path.display());
    }
    let ssp = ssp::write_closed_loop(&out_dir, &out_dir)?;
    println!("wrote {}", ssp.display());
    Ok(())
}
