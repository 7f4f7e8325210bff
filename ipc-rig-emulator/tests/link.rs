//! The back-end against the emulator, over UDP on the loopback interface and over a
//! pseudo-terminal pair: lockstep exactness, every injected fault, open errors, real-time pacing.
//! Every loop is bounded in steps, and every emulator thread in run time.

use ipc_physics::{Actuator, Plant, SensorModel};
use ipc_rig::transport::open_pty;
use ipc_rig::{fault, OpenError, RigConfig, RigLink};
use ipc_rig_emulator::{EmulatorConfig, FaultPlan, LocalLink, LocalRig};
use std::time::{Duration, Instant};

fn spawn(config: EmulatorConfig, serial: bool) -> LocalRig {
    let link = if serial { LocalLink::Pty } else { LocalLink::Udp };
    LocalRig::spawn(config, link, Duration::from_secs(60), false).unwrap()
}

fn paper_start() -> EmulatorConfig {
    let mut c = EmulatorConfig::default();
    c.set("x0", 0.7).unwrap();
    c.set("theta0", 8f64.to_radians()).unwrap();
    c
}

fn fast(mut c: RigConfig) -> RigConfig {
    c.timeout = 0.05;
    c
}

/// Lockstep: the counts are exactly those of the plant physics driven as IPC_Plant drives it.
fn lockstep_is_exact(serial: bool) {
    lockstep_is_exact_with(serial, paper_start());
}

fn lockstep_is_exact_with(serial: bool, cfg: EmulatorConfig) {
    let rig = spawn(cfg.clone(), serial);
    let rc = fast(RigConfig::PAPER);
    let mut link = RigLink::open(&rig.url, rc).unwrap();
    let first = link.sync(0.0).unwrap();
    // The reference: the same physics, stepped directly.
    let mut act = Actuator::new(cfg.actuator, 0.0, 0.0);
    let mut plant = Plant::new(cfg.plant, None, cfg.tolerance, cfg.initial, act.applied_force()).unwrap();
    let sensor = SensorModel { x_resolution: rc.x_resolution(), theta_resolution: rc.theta_resolution(), ..cfg.sensor };
    let q = |t: f64, p: &Plant| {
        let (x, th) = sensor.measure(t, p.state().x, p.state().theta);
        (x, th)
    };
    assert_eq!((first.x, first.theta), q(0.0, &plant));
    let h = 1e-3;
    for k in 0..300 {
        let t = k as f64 * h;
        let current = 0.8 * ((k as f64) * 0.05).sin();
        let ex = link.exchange(current, true, t, h);
        assert_eq!(ex.events, 0, "step {k}: {:?}", ex.messages);
        let s = ex.sample.unwrap();
        assert_eq!(s.dt, h, "lockstep dt is the step size exactly");
        act.drive(&mut plant, t, h, rc.force_for(current)).unwrap();
        assert_eq!((s.x, s.theta), q(t + h, &plant), "step {k}");
    }
    assert_eq!(link.counters.exchanges, 301);
}

#[test]
fn lockstep_udp_is_exact() {
    lockstep_is_exact(false);
}

#[test]
fn lockstep_serial_pty_is_exact() {
    lockstep_is_exact(true);
}

/// The transport delay is the plant FMU's input_delay: exact in lockstep too.
#[test]
fn lockstep_with_transport_delay_is_exact() {
    let mut cfg = paper_start();
    cfg.set("input_delay", 0.0123).unwrap();
    cfg.set("actuator_deadzone", 0.5).unwrap();
    lockstep_is_exact_with(false, cfg);
}

/// Run `steps` exchanges against a rig with `plan`; the event bits per step.
fn run_with(plan: &str, steps: usize, serial: bool) -> (Vec<u32>, RigLink, LocalRig) {
    let mut cfg = paper_start();
    cfg.faults.push(FaultPlan::parse(plan).unwrap());
    let rig = spawn(cfg, serial);
    let mut link = RigLink::open(&rig.url, fast(RigConfig::PAPER)).unwrap();
    link.sync(0.0).unwrap();
    let mut events = Vec::new();
    for k in 0..steps {
        let ex = link.exchange(0.0, false, k as f64 * 1e-3, 1e-3);
        events.push(ex.events);
    }
    (events, link, rig)
}

#[test]
fn every_injected_link_fault_is_detected_and_counted() {
    // answer 10 is the answer to the command of step index 9
    let cases: &[(&str, u32)] = &[
        ("crc:10:3", fault::CORRUPT),
        ("length:10", fault::CORRUPT),
        ("version:10", fault::CORRUPT),
        ("garbage:10", fault::CORRUPT),
        ("gap:10", fault::SEQUENCE),
        ("duplicate:10", fault::SEQUENCE),
        ("restart:10", fault::RIG_RESTART),
        ("timeout:10:2", fault::TIMEOUT),
    ];
    for serial in [false, true] {
        for (plan, bit) in cases {
            let (events, link, _rig) = run_with(plan, 20, serial);
            let hit: Vec<usize> = events.iter().enumerate().filter(|(_, e)| **e != 0).map(|(i, _)| i).collect();
            assert!(!hit.is_empty(), "{plan} (serial {serial}): no event");
            let all = events.iter().fold(0, |a, e| a | e);
            assert_eq!(all, *bit, "{plan} (serial {serial}): events {events:?}");
            let c = link.counters;
            match *plan {
                "crc:10:3" => assert_eq!(c.corrupt_frames, 3),
                "length:10" | "version:10" | "garbage:10" => assert_eq!(c.corrupt_frames, 1, "{plan}"),
                "gap:10" => assert_eq!(c.sequence_gaps, 1),
                "duplicate:10" => assert_eq!(c.duplicate_frames, 1),
                "restart:10" => assert_eq!(c.rig_restarts, 1),
                "timeout:10:2" => assert_eq!(c.timeouts, 2),
                _ => unreachable!(),
            }
            // every step but the faulty ones produced a sample
            let expected_samples = 20 - if *plan == "timeout:10:2" { 2 } else { 0 };
            assert_eq!(c.exchanges as usize, expected_samples + 1, "{plan}: {c:?}");
        }
    }
}

#[test]
fn sensor_faults_reach_the_sample() {
    use ipc_rig::protocol::status;
    use ipc_rig::safety::{conditions, Limits};
    let lim = Limits { x_max: 1.0, theta_max: 0.5 };
    for (plan, bit) in [
        ("rail:5", fault::RAIL_LIMIT),
        ("angle:5", fault::ANGLE_LIMIT),
        ("limit:5", fault::RAIL_LIMIT),
        ("drive:5", fault::DRIVE),
        ("estop:5", fault::DRIVE),
    ] {
        let mut cfg = paper_start();
        cfg.faults.push(FaultPlan::parse(plan).unwrap());
        let rig = spawn(cfg, false);
        let mut link = RigLink::open(&rig.url, fast(RigConfig::PAPER)).unwrap();
        link.sync(0.0).unwrap();
        let mut seen = 0;
        for k in 0..8 {
            let s = link.exchange(0.0, false, k as f64 * 1e-3, 1e-3).sample.unwrap();
            let (c, _) = conditions(&s, &lim);
            if k == 4 {
                assert_eq!(c, bit, "{plan}");
                seen += 1;
            } else {
                assert_eq!(c, 0, "{plan} step {k}");
            }
            assert_ne!(s.frame.flags & status::EMULATED, 0);
        }
        assert_eq!(seen, 1);
    }
}

#[test]
fn open_errors_say_what_failed() {
    let cfg = fast(RigConfig::PAPER);
    let err = |url: &str| RigLink::open(url, cfg).err().unwrap_or_else(|| panic!("{url} opened"));
    assert!(matches!(err("tcp://127.0.0.1:5000"), OpenError::UnknownScheme(_)));
    assert!(matches!(err("udp://127.0.0.1"), OpenError::BadUrl(_)));
    assert!(matches!(err("udp://127.0.0.1:99999"), OpenError::BadUrl(_)));
    assert!(matches!(err("udp://127.0.0.1:5000?bogus=1"), OpenError::BadUrl(_)));
    assert!(matches!(err("serial://dev/ttyUSB0"), OpenError::BadUrl(_)));
    assert!(matches!(err("serial:///dev/ttyS0?baud=12345"), OpenError::BadUrl(_)));
    assert!(matches!(err("serial:///dev/ttyDOESNOTEXIST0?baud=115200"), OpenError::NoDevice(_)));
    assert!(matches!(err("serial:///etc/hostname"), OpenError::NoDevice(_)));
    assert!(matches!(err("nonsense"), OpenError::BadUrl(_)));
    // a serial line already in use
    let pty = open_pty().unwrap();
    let url = format!("serial://{}?baud=115200", pty.path);
    let _first = RigLink::open(&url, cfg).unwrap();
    let e = err(&url);
    assert!(matches!(e, OpenError::Busy(_)), "{e:?}");
    // a UDP port already bound
    let taken = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let e = err(&format!("udp://127.0.0.1:5000?bind={}", taken.local_addr().unwrap()));
    assert!(matches!(e, OpenError::Busy(_)), "{e:?}");
    // nobody listening: refused, quickly
    let free = std::net::UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap();
    let mut link = RigLink::open(&format!("udp://{free}"), cfg).unwrap();
    let t0 = Instant::now();
    let e = link.sync(0.0).unwrap_err();
    assert!(matches!(e, OpenError::NoAnswer(ref m) if m.contains("refused")), "{e:?}");
    assert!(t0.elapsed() < Duration::from_secs(1));
}

#[test]
fn realtime_paces_to_the_wall_clock() {
    let mut cfg = paper_start();
    cfg.realtime = true;
    let rig = spawn(cfg, false);
    let mut rc = fast(RigConfig::PAPER);
    rc.realtime = true;
    let mut link = RigLink::open(&rig.url, rc).unwrap();
    ipc_rig::transport::set_precise_timers();
    link.sync(0.0).unwrap();
    let h = 2e-3;
    let n = 250;
    let start = Instant::now();
    let mut dts = Vec::new();
    for k in 0..n {
        let ex = link.exchange(0.0, false, k as f64 * h, h);
        if let Some(s) = ex.sample {
            dts.push(s.dt);
        }
    }
    let elapsed = start.elapsed().as_secs_f64();
    let c = link.counters;
    eprintln!(
        "real time {n} x {h} s: elapsed {elapsed:.4} s, misses {}, worst lateness {:.3} ms, last rtt {:.3} ms",
        c.deadline_misses,
        c.lateness_max * 1e3,
        c.round_trip_last * 1e3
    );
    // never ahead of the wall clock; behind only by what was reported as lateness
    assert!(elapsed >= n as f64 * h - 1e-3, "ran ahead: {elapsed}");
    assert!(elapsed <= n as f64 * h + 0.25, "too slow: {elapsed}");
    assert!(dts.len() >= n - 5);
    let mean = dts.iter().sum::<f64>() / dts.len() as f64;
    assert!((mean - h).abs() < 0.2 * h, "rig timestamps: mean sample period {mean}");
}
