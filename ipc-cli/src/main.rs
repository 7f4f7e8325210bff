//! `ipc`: the project's command line. Each subcommand is one file that reads its arguments and
//! calls the crate that does the work; errors are reported once, here.

mod bundle;
mod demo;
mod error;
mod identify;
mod paths;
mod rig;
mod sweep;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

const EXAMPLES: &str = "\
Examples:
  ipc bundle                                    build target/fmu/IPC_Plant.fmu, IPC_Controller.fmu, IPC_ClosedLoop.ssp
  ipc demo                                      the paper's study through the FMUs: target/report/index.html
  ipc identify swing.csv --out id/              what the model gets wrong, and the fitted extension
  ipc sweep python/ipc_sweep/specs/length_friction.toml --out sweep/
  ipc rig --listen udp://127.0.0.1:5005         a rig emulator for the controller FMU's io_backend
  ipc completions bash > ~/.local/share/bash-completion/completions/ipc

Exit status: 0 done, 1 failed (including a file whose content is wrong), 2 usage error (an
argument that cannot be right: clap's own checks, an unknown parameter or fault name, a
malformed address or column mapping).

Outputs (--out) are relative to the current folder and printed as absolute paths.";

/// The high-friction inverted pendulum on a cart as FMI 2.0 FMUs: build them, run the paper's
/// study, identify a rig's model from measured data, sweep parameters, emulate a rig.
#[derive(Parser)]
#[command(name = "ipc", version, after_help = format!("{EXAMPLES}\n\n{}", paths::FMU_LOOKUP))]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Build the FMU libraries (release) and write IPC_Plant.fmu, IPC_Controller.fmu and IPC_ClosedLoop.ssp.
    Bundle(bundle::Args),
    /// Co-simulate the paper's cases through the FMUs: plots, metrics, verdicts on the paper's claims.
    Demo(demo::Args),
    /// Compare the plant model with measured data, name the physical cause, fit and validate an extended model.
    Identify(identify::Args),
    /// Robustness sweep over plant and controller parameters on Dask: results and stability maps.
    Sweep(sweep::SweepArgs),
    /// Worker side of a sweep: runs (JSON lines on stdin) through the FMUs, one JSON line of metrics per run.
    #[command(hide = true)]
    SweepBatch(sweep::BatchArgs),
    /// The rig emulator for the controller FMU's hardware back-ends (protocol of docs/protocol.md).
    Rig(rig::Args),
    /// Print a shell completion script, e.g. `ipc completions bash > ~/.local/share/bash-completion/completions/ipc`.
    Completions {
        /// bash, zsh, fish, elvish or powershell
        shell: clap_complete::Shell,
    },
}

fn main() -> ExitCode {
    // A closed pipe (`ipc completions zsh | head`) ends the process quietly, as it does any Unix
    // tool; Rust's default (SIGPIPE ignored) makes every later println! panic instead.
    #[cfg(unix)]
    // SAFETY: restoring a signal's default action before any thread is started.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    // Usage errors are clap's: a message naming the argument, exit status 2.
    let cli = Cli::parse();
    let (name, result) = match cli.command {
        Command::Bundle(a) => ("bundle", bundle::run(a)),
        Command::Demo(a) => ("demo", demo::run(a)),
        Command::Identify(a) => ("identify", identify::run(a)),
        Command::Sweep(a) => ("sweep", sweep::run(a)),
        Command::SweepBatch(a) => ("sweep-batch", sweep::run_batch(a)),
        Command::Rig(a) => ("rig", rig::run(a)),
        Command::Completions { shell } => {
            use clap::CommandFactory;
            clap_complete::generate(shell, &mut Cli::command(), "ipc", &mut std::io::stdout());
            ("completions", Ok(()))
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let status = error::exit_status(&e);
            let hint = if status == 2 { format!(" (see ipc {name} --help)") } else { String::new() };
            eprintln!("ipc {name}: {}{hint}", error::message(&e));
            ExitCode::from(status)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn completions_name_every_subcommand() {
        use clap::CommandFactory;
        let mut out = Vec::new();
        clap_complete::generate(clap_complete::Shell::Bash, &mut Cli::command(), "ipc", &mut out);
        let text = String::from_utf8(out).unwrap();
        for sub in ["bundle", "demo", "identify", "sweep", "rig", "completions"] {
            assert!(text.contains(sub), "bash completion lacks {sub}");
        }
        assert!(text.contains("--theta-offset"), "bash completion lacks identify's options");
    }

    #[test]
    fn the_command_line_is_consistent() {
        use clap::CommandFactory;
        Cli::command().debug_assert();
    }
}
