//! `ipc rig`: the rig emulator (`ipc_rig_emulator`), so that the controller FMU's hardware path
//! runs without a rig.

use crate::error::usage;
use anyhow::{anyhow, Result};
use ipc_rig::listen::{parse_listen_address, ListenAddressError, RigEnd};
use ipc_rig::transport::set_precise_timers;
use ipc_rig_emulator::{Control, Emulator, EmulatorConfig, FaultPlan, RunEnd};
use std::io::{BufRead, Write};
use std::path::PathBuf;
use std::time::Duration;

const ABOUT: &str = "\
Emulates the pendulum rig behind the protocol of docs/protocol.md: the plant physics of the
plant FMU (paper rail friction on), encoders, the drive (F = K_t K_g I / R_p), a transport
delay, a command watchdog, and fault injection. Point the controller FMU at it with
io_backend = the URL printed on the first line of standard output (\"LISTEN <url>\").

The pendulum starts at rest, upright, with the cart at the rail centre (x0 = theta0 = 0), where a
balancing controller has nothing to do; the start state is printed on standard error. For the
paper's start [0.7 m, 0, 8 deg, 0] pass --set x0=0.7 --set theta0=8deg.";

const AFTER: &str = "\
Faults: --fault KIND:AT[:COUNT] injects a fault on COUNT answers from answer number AT (0 is the
answer to the controller's first contact, n the answer to its n-th step); repeatable. KIND:
timeout, crc, length, version, garbage, forge, gap, duplicate, restart, rail, angle, limit, drive,
estop, stall (COUNT = seconds), exit.

While it runs, standard input takes `fault KIND [COUNT]` (from the next answer) and `quit`.

Examples:
  ipc rig --listen udp://127.0.0.1:0 --set theta0=8deg --set x0=0.7
  ipc rig --serial --baud 1000000 --realtime --fault crc:500:3
  openssl rand -hex 32 > rig.key; ipc rig --listen udp://0.0.0.0:5005 --key-file rig.key";

#[derive(clap::Args)]
#[command(about = ABOUT, after_help = AFTER)]
#[command(group = clap::ArgGroup::new("link").required(true).args(["listen", "serial"]))]
pub struct Args {
    /// Answer on this UDP address, udp://IP:PORT (PORT 0: any free port)
    #[arg(long, value_name = "udp://IP:PORT")]
    listen: Option<String>,
    /// Create a pseudo-terminal pair; the controller opens the printed serial:///dev/pts/N URL
    #[arg(long)]
    serial: bool,
    /// Baud rate written into the printed serial URL
    #[arg(long, value_name = "N", default_value_t = 115200)]
    baud: u32,
    /// Run the plant on the wall clock (default: lockstep, exactly h per command, as the plant FMU steps)
    #[arg(long)]
    realtime: bool,
    /// Transport delay from command to force [s] (the plant FMU's input_delay)
    #[arg(long, value_name = "S")]
    delay: Option<String>,
    /// A parameter, named as the plant FMU's variable (x0, theta0, friction_model, pendulum_length, ...) or a
    /// rig one (x_counts_per_rev, theta_counts_per_rev, pulley_radius, torque_constant, gear_ratio,
    /// current_max, watchdog); SI units, or degrees with a 'deg' suffix (theta0=8deg)
    #[arg(long = "set", value_name = "NAME=VALUE")]
    sets: Vec<String>,
    /// Inject a fault (see below); repeatable
    #[arg(long = "fault", value_name = "KIND:AT[:COUNT]")]
    faults: Vec<String>,
    /// Pre-shared key file (16 to 64 bytes as hex text): speak keyed frames only (protocol version 2,
    /// HMAC-SHA-256 tags); give the controller FMU the same file in io_key_file
    #[arg(long, value_name = "FILE")]
    key_file: Option<PathBuf>,
    /// Write the true plant state at every answer (CSV)
    #[arg(long, value_name = "FILE")]
    record: Option<PathBuf>,
    /// Exit after S seconds
    #[arg(long, value_name = "S")]
    max_runtime: Option<f64>,
    /// No progress messages on standard error
    #[arg(long)]
    quiet: bool,
}

fn parse_value(text: &str) -> Result<f64> {
    let (num, deg) = match text.strip_suffix("deg") {
        Some(n) => (n, true),
        None => (text, false),
    };
    let v: f64 = num.trim().parse().map_err(|_| anyhow!("\"{text}\" is not a number"))?;
    Ok(if deg { v.to_radians() } else { v })
}

pub fn run(a: Args) -> Result<()> {
    let mut config = EmulatorConfig { realtime: a.realtime, ..EmulatorConfig::default() };
    if let Some(d) = &a.delay {
        let v = parse_value(d).map_err(|e| usage(format!("--delay: {e}")))?;
        config.set("input_delay", v).map_err(|e| usage(format!("--delay: {e}")))?;
    }
    for s in &a.sets {
        let (name, value) = s.split_once('=').ok_or_else(|| usage(format!("--set {s}: write NAME=VALUE")))?;
        let value = parse_value(value).map_err(|e| usage(format!("--set {name}: {e}")))?;
        config.set(name, value).map_err(|e| usage(format!("--set: {e}")))?;
    }
    for f in &a.faults {
        config.faults.push(FaultPlan::parse(f).map_err(|e| usage(format!("--fault {f}: {e}")))?);
    }
    let max_runtime = match a.max_runtime {
        Some(s) if s > 0.0 && s.is_finite() => Some(Duration::from_secs_f64(s)),
        Some(s) => return Err(usage(format!("--max-runtime {s} is not a positive number of seconds"))),
        None => None,
    };
    // The error names the file and what is wrong, never the key.
    let key =
        a.key_file.as_deref().map(ipc_rig::RigKey::from_file).transpose().map_err(|e| anyhow!("--key-file: {e}"))?;
    let verbose = !a.quiet;
    // The pty's other side (`_line`) stays open while the emulator runs.
    let RigEnd { transport, url, keep_open: _line } = match a.listen {
        Some(l) => {
            let addr = parse_listen_address(&l).map_err(|e| match e {
                ListenAddressError::NotUdp => usage(format!("--listen {l}: {e} (serial: --serial)")),
                ListenAddressError::NotIpPort(_) => usage(format!("--listen {l}: {e}")),
            })?;
            RigEnd::udp(addr)?
        }
        None => RigEnd::pty(a.baud)?,
    };
    let realtime = config.realtime;
    let start = config.initial;
    let mut emu = Emulator::new(config, transport).map_err(|e| anyhow!("{e}"))?;
    emu.verbose = verbose;
    let keyed = key.is_some();
    if let Some(k) = key {
        emu.set_key(k);
    }
    if let Some(path) = &a.record {
        emu.record_to(path).map_err(|e| anyhow!("cannot write {}: {e}", path.display()))?;
    }
    if realtime {
        set_precise_timers();
    }
    println!("LISTEN {url}");
    let _ = std::io::stdout().flush();
    if verbose {
        eprintln!(
            "{} emulator at {url} (session {:#010x}, {}); stdin: fault KIND [COUNT], quit",
            if realtime { "real-time" } else { "lockstep" },
            emu.session(),
            match &a.key_file {
                Some(p) if keyed => format!("keyed with {}", p.display()),
                _ => "unkeyed".to_string(),
            }
        );
        eprintln!(
            "start state: x0 = {} m, x_dot0 = {} m/s, theta0 = {} deg, theta_dot0 = {} deg/s{}",
            ipc_report::format::sig(start.x, 4),
            ipc_report::format::sig(start.x_dot, 4),
            ipc_report::format::sig(start.theta.to_degrees(), 4),
            ipc_report::format::sig(start.theta_dot.to_degrees(), 4),
            if start.x == 0.0 && start.theta == 0.0 && start.x_dot == 0.0 && start.theta_dot == 0.0 {
                " (at rest, upright; the paper's start: --set x0=0.7 --set theta0=8deg)"
            } else {
                ""
            }
        );
    }
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let stdin = std::io::stdin();
        for line in stdin.lock().lines() {
            let Ok(line) = line else { break };
            if line.trim().is_empty() {
                continue;
            }
            match Control::parse(line.trim()) {
                Ok(c) => {
                    if tx.send(c).is_err() {
                        break;
                    }
                }
                Err(e) => eprintln!("ipc rig: {e}"),
            }
        }
    });
    match emu.run(max_runtime, Some(&rx), None).map_err(|e| anyhow!("{e}"))? {
        RunEnd::Crashed => {
            eprintln!("exiting as injected (fault exit)");
            std::process::exit(3);
        }
        end => {
            if verbose {
                let r = emu.rejections();
                eprintln!(
                    "stopped ({end:?}); {} bad command frame(s){}",
                    r.bad_commands,
                    if keyed {
                        format!(", {} with a wrong tag, {} replayed", r.auth_failures, r.replayed_commands)
                    } else {
                        String::new()
                    }
                );
            }
            Ok(())
        }
    }
}
