//! `ipc rig`: the rig emulator, so that the controller FMU's hardware path runs without a rig.

use ipc_rig_emulator::{Control, Emulator, EmulatorConfig, FaultPlan, RunEnd};
use ipc_rig::transport::{open_pty, set_precise_timers, Transport};
use std::io::{BufRead, Write};
use std::net::SocketAddr;
use std::time::Duration;

const HELP: &str = "\
usage: ipc rig (--listen udp://IP:PORT | --serial [--baud N]) [options]

Emulates the pendulum rig behind the protocol of docs/protocol.md: the plant physics of the
plant FMU (paper rail friction on), encoders, the drive (F = K_t K_g I / R_p), a transport
delay, a command watchdog, and fault injection. Point the controller FMU at it with
io_backend = the URL printed on the first line of standard output (\"LISTEN <url>\").

  --listen udp://IP:PORT   answer on this UDP address (PORT 0: any free port)
  --serial                 create a pseudo-terminal pair; the controller opens the printed
                           serial:///dev/pts/N URL
  --baud N                 baud rate written into the printed serial URL (default 115200)
  --realtime               run the plant on the wall clock (default: lockstep, exactly h per
                           command, as the plant FMU steps)
  --delay S                transport delay from command to force, s (the plant FMU's input_delay)
  --set NAME=VALUE         a parameter, named as the plant FMU's variable (x0, theta0,
                           friction_model, pendulum_length, ...) or a rig one
                           (x_counts_per_rev, theta_counts_per_rev, pulley_radius,
                           torque_constant, gear_ratio, current_max, watchdog); SI units,
                           or degrees with a 'deg' suffix (theta0=8deg)
  --fault KIND:AT[:COUNT]  inject a fault on COUNT answers from answer number AT (0 is the
                           answer to the controller's first contact, n the answer to its
                           n-th step); repeatable. KIND: timeout, crc, length, version,
                           garbage, gap, duplicate, restart, rail, angle, limit, drive, estop,
                           stall (COUNT = seconds), exit
  --record FILE            write the true plant state at every answer (CSV)
  --max-runtime S          exit after S seconds
  --quiet                  no progress messages on standard error

While it runs, standard input takes `fault KIND [COUNT]` (from the next answer) and `quit`.
";

fn parse_value(text: &str) -> Result<f64, String> {
    let (num, deg) = match text.strip_suffix("deg") {
        Some(n) => (n, true),
        None => (text, false),
    };
    let v: f64 = num.trim().parse().map_err(|_| format!("\"{text}\" is not a number"))?;
    Ok(if deg { v.to_radians() } else { v })
}

pub fn run(args: &[String]) -> Result<(), String> {
    let mut listen: Option<String> = None;
    let mut serial = false;
    let mut baud = 115200u32;
    let mut config = EmulatorConfig::default();
    let mut record = None;
    let mut max_runtime = None;
    let mut verbose = true;
    let mut it = args.iter();
    let need = |it: &mut std::slice::Iter<String>, opt: &str| -> Result<String, String> {
        it.next().cloned().ok_or_else(|| format!("ipc rig: {opt} needs a value (ipc rig --help)"))
    };
    while let Some(a) = it.next() {
        match a.as_str() {
            "--help" | "-h" => {
                print!("{HELP}");
                return Ok(());
            }
            "--listen" => listen = Some(need(&mut it, "--listen")?),
            "--serial" => serial = true,
            "--baud" => {
                let v = need(&mut it, "--baud")?;
                baud = v.parse().map_err(|_| format!("ipc rig: --baud {v} is not a number"))?;
            }
            "--realtime" => config.realtime = true,
            "--delay" => {
                let v = need(&mut it, "--delay")?;
                config.set("input_delay", parse_value(&v).map_err(|e| format!("ipc rig: --delay: {e}"))?)?;
            }
            "--set" => {
                let v = need(&mut it, "--set")?;
                let (name, value) = v.split_once('=').ok_or_else(|| format!("ipc rig: --set {v}: write NAME=VALUE"))?;
                let value = parse_value(value).map_err(|e| format!("ipc rig: --set {name}: {e}"))?;
                config.set(name, value).map_err(|e| format!("ipc rig: --set: {e}"))?;
            }
            "--fault" => {
                let v = need(&mut it, "--fault")?;
                config.faults.push(FaultPlan::parse(&v).map_err(|e| format!("ipc rig: {e}"))?);
            }
            "--record" => record = Some(std::path::PathBuf::from(need(&mut it, "--record")?)),
            "--max-runtime" => {
                let v = need(&mut it, "--max-runtime")?;
                let s: f64 = v
                    .parse()
                    .ok()
                    .filter(|s: &f64| *s > 0.0)
                    .ok_or_else(|| format!("ipc rig: --max-runtime {v} is not a positive number of seconds"))?;
                max_runtime = Some(Duration::from_secs_f64(s));
            }
            "--quiet" => verbose = false,
            other => return Err(format!("ipc rig: unknown option {other}\n\n{HELP}")),
        }
    }
    let (transport, url, _slave) = match (listen, serial) {
        (Some(_), true) => return Err("ipc rig: give either --listen or --serial, not both".into()),
        (None, false) => return Err(format!("ipc rig: give --listen udp://IP:PORT or --serial\n\n{HELP}")),
        (Some(l), false) => {
            let addr = l
                .strip_prefix("udp://")
                .ok_or_else(|| format!("ipc rig: --listen {l}: only udp://IP:PORT is supported (serial: --serial)"))?;
            let addr: SocketAddr =
                addr.parse().map_err(|_| format!("ipc rig: --listen {l}: \"{addr}\" is not IP:PORT"))?;
            let t = Transport::udp_server(addr).map_err(|e| format!("ipc rig: cannot listen on {addr}: {e}"))?;
            let local = t.local_addr().expect("UDP transport has an address");
            (t, format!("udp://{local}"), None)
        }
        (None, true) => {
            let pty = open_pty().map_err(|e| format!("ipc rig: cannot create a pseudo-terminal pair: {e}"))?;
            let url = format!("serial://{}?baud={baud}", pty.path);
            (Transport::stream(pty.master, &format!("pty {}", pty.path)), url, Some(pty.slave))
        }
    };
    let realtime = config.realtime;
    let mut emu = Emulator::new(config, transport).map_err(|e| format!("ipc rig: {e}"))?;
    emu.verbose = verbose;
    if let Some(path) = &record {
        emu.record_to(path).map_err(|e| format!("ipc rig: cannot write {}: {e}", path.display()))?;
    }
    if realtime {
        set_precise_timers();
    }
    println!("LISTEN {url}");
    let _ = std::io::stdout().flush();
    if verbose {
        eprintln!(
            "ipc rig: {} emulator at {url} (session {:#010x}); stdin: fault KIND [COUNT], quit",
            if realtime { "real-time" } else { "lockstep" },
            emu.session()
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
    match emu.run(max_runtime, Some(&rx), None).map_err(|e| format!("ipc rig: {e}"))? {
        RunEnd::Crashed => {
            eprintln!("ipc rig: exiting as injected (fault exit)");
            std::process::exit(3);
        }
        end => {
            if verbose {
                eprintln!("ipc rig: stopped ({end:?}); {} bad command frame(s)", emu.bad_commands);
            }
            Ok(())
        }
    }
}
