//! `ipc`: the project's command line.

mod bundle;
mod demo;
mod identify;
mod rig;
mod ssp;
mod sweep;

const USAGE: &str = "\
usage: ipc <command> [options]

commands:
  bundle [--out DIR] [--no-build]   build the FMU libraries (release) and write
                                    target/fmu/IPC_Plant.fmu, IPC_Controller.fmu and
                                    IPC_ClosedLoop.ssp
  demo [--fmu-dir DIR] [--out DIR]  co-simulate the paper's cases through the FMUs and
                                    write plots, metrics and a report to target/report/
  identify DATA.csv --out DIR       compare the plant model with measured data, name the
                                    physical cause of the disagreement, fit and validate
                                    an extended model (ipc identify --help for options)
  sweep SPEC.toml --out DIR         robustness sweep over plant and controller parameters on
                                    Dask: results.csv and report.html with stability maps
                                    (ipc sweep --help for options)
  sweep-batch [--fmu-dir DIR]       worker side of a sweep: runs (JSON lines on stdin) through
                                    the FMUs, one JSON line of metrics per run
  rig --listen udp://IP:PORT|--serial  the rig emulator for the controller FMU's hardware
                                    back-ends (ipc rig --help for options)
  help                              this text
";

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(String::as_str) {
        Some("bundle") => bundle::run(&args[1..]),
        Some("demo") => demo::run(&args[1..]),
        Some("identify") => identify::run(&args[1..]),
        Some("rig") => rig::run(&args[1..]),
        Some("sweep") => sweep::run(&args[1..]),
        Some("sweep-batch") => sweep::run_batch(&args[1..]),
        Some("help") | Some("--help") | Some("-h") => {
            print!("{USAGE}");
            Ok(())
        }
        Some(other) => Err(format!("unknown command '{other}'\n\n{USAGE}")),
        None => Err(USAGE.to_string()),
    };
    if let Err(e) = result {
        eprintln!("ipc: {e}");
        std::process::exit(2);
    }
}
