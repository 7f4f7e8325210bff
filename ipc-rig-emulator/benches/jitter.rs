//! Timing benchmark of the hardware path (`cargo bench -p ipc-rig-emulator --bench jitter`):
//!
//! 1. timer: how late a thread wakes for a 1 ms periodic deadline (the pacing's floor);
//! 2. lockstep round trip controller -> emulator -> controller, UDP loopback and pty;
//! 3. real-time loop at 1 ms over UDP: lateness behind the deadline, period jitter, misses.
//!
//! The emulator runs in a thread of this process. Numbers depend on the machine's load: run it
//! on the machine (and with the load) the rig will see.

use ipc_rig::transport::{set_precise_timers, sleep_until};
use ipc_rig::{RigConfig, RigLink};
use ipc_rig_emulator::{EmulatorConfig, LocalLink, LocalRig};
use std::time::{Duration, Instant};

fn percentiles(mut v: Vec<f64>) -> String {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let p = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize] * 1e6;
    let mean = v.iter().sum::<f64>() / v.len() as f64 * 1e6;
    format!(
        "mean {mean:8.1}  p50 {:8.1}  p90 {:8.1}  p99 {:8.1}  p99.9 {:8.1}  max {:8.1}  us  (n = {})",
        p(0.5),
        p(0.9),
        p(0.99),
        p(0.999),
        p(1.0),
        v.len()
    )
}

fn rig(realtime: bool, serial: bool) -> LocalRig {
    let mut cfg = EmulatorConfig { realtime, ..Default::default() };
    cfg.set("theta0", 0.0).unwrap();
    let link = if serial { LocalLink::Pty } else { LocalLink::Udp };
    LocalRig::spawn(cfg, link, Duration::from_secs(120), true).unwrap()
}

fn timer_lateness(n: usize, h: f64) -> Vec<f64> {
    let start = Instant::now();
    let mut late = Vec::with_capacity(n);
    for k in 1..=n {
        let d = start + Duration::from_secs_f64(k as f64 * h);
        sleep_until(d);
        late.push(Instant::now().duration_since(d).as_secs_f64());
    }
    late
}

fn main() {
    let h = 1e-3;

    // 1. timer wake-up lateness at 1 ms, with the default timer slack and with the least
    std::thread::spawn(move || {
        println!("timer wake-up lateness, default slack:    {}", percentiles(timer_lateness(2000, h)));
    })
    .join()
    .unwrap();
    set_precise_timers();
    println!("timer wake-up lateness, slack 1 ns:       {}", percentiles(timer_lateness(2000, h)));

    // 2. lockstep round trips
    for serial in [false, true] {
        let r = rig(false, serial);
        let mut link = RigLink::open(&r.url, RigConfig { timeout: 0.5, ..RigConfig::PAPER }).unwrap();
        link.sync(0.0).unwrap();
        let n = 20000;
        let mut rtt = Vec::with_capacity(n);
        let t0 = Instant::now();
        for k in 0..n {
            let ex = link.exchange(0.0, false, k as f64 * h, h);
            assert!(ex.sample.is_some(), "lost a frame in the benchmark: {:?}", ex.messages);
            rtt.push(link.counters.round_trip_last);
        }
        let per = t0.elapsed().as_secs_f64() / n as f64;
        println!(
            "lockstep round trip ({}): {}  [{:.1} us per step incl. plant]",
            if serial { "pty " } else { "UDP " },
            percentiles(rtt),
            per * 1e6
        );
    }

    // 3. real-time loop at 1 ms over UDP
    let r = rig(true, false);
    let mut link = RigLink::open(&r.url, RigConfig { realtime: true, timeout: 0.05, ..RigConfig::PAPER }).unwrap();
    link.sync(0.0).unwrap();
    let n = 5000;
    let mut lateness = Vec::with_capacity(n);
    let mut periods = Vec::with_capacity(n);
    let mut dts = Vec::with_capacity(n);
    let mut last = Instant::now();
    for k in 0..n {
        let ex = link.exchange(0.0, false, k as f64 * h, h);
        let now = Instant::now();
        periods.push(now.duration_since(last).as_secs_f64());
        last = now;
        lateness.push(link.counters.lateness_last);
        if let Some(s) = ex.sample {
            dts.push((s.dt - h).abs());
        }
    }
    let c = link.counters;
    println!("real time 1 ms, UDP: lateness behind deadline: {}", percentiles(lateness));
    println!("real time 1 ms, UDP: step period:              {}", percentiles(periods[1..].to_vec()));
    println!("real time 1 ms, UDP: |rig sample interval - h|: {}", percentiles(dts));
    println!(
        "real time 1 ms, UDP: {} deadline misses (> {} us) in {n} steps, worst lateness {:.1} us, {} time-outs",
        c.deadline_misses,
        RigConfig::PAPER.lateness_tolerance * 1e6,
        c.lateness_max * 1e6,
        c.timeouts
    );
}
