//! Timing benchmark of the hardware path (`cargo bench -p ipc-rig-emulator --bench jitter`):
//!
//! 1. timer: how late a thread wakes for a 1 ms periodic deadline (the pacing's floor);
//! 2. lockstep round trip controller -> emulator -> controller, UDP loopback and pty;
//! 3. real-time loop at 1 ms over UDP: lateness behind the deadline, period jitter, misses;
//! 4. the cost of keyed frames (protocol version 2): tagging and checking one exchange's two
//!    frames alone, and the lockstep round trip over UDP keyed against unkeyed.
//!
//! The emulator runs in a thread of this process. Numbers depend on the machine's load: run it
//! on the machine (and with the load) the rig will see.

use ipc_rig::transport::{set_precise_timers, sleep_until};
use ipc_rig::protocol::{cobs_decode, CommandFrame, SensorFrame};
use ipc_rig::{RigConfig, RigKey, RigLink};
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
    keyed_rig(realtime, serial, None)
}

fn keyed_rig(realtime: bool, serial: bool, key: Option<RigKey>) -> LocalRig {
    let mut cfg = EmulatorConfig { realtime, ..Default::default() };
    cfg.set("theta0", 0.0).unwrap();
    let link = if serial { LocalLink::Pty } else { LocalLink::Udp };
    LocalRig::spawn_keyed(cfg, link, Duration::from_secs(120), true, key).unwrap()
}

/// Time per exchange's frame work alone (encode the command, decode it, encode the sensor frame,
/// decode it), keyed or not, s.
fn frame_work(key: Option<&RigKey>, n: usize) -> f64 {
    let cmd = CommandFrame { flags: 1, seq: 7, current: 0.3, t: 1.0, h: 1e-3, controller_nonce: 3, link_nonce: 4, ..Default::default() };
    let sen = SensorFrame { flags: 8, seq: 9, echo: 7, session: 5, controller_nonce: 3, link_nonce: 4, ..Default::default() };
    let mut w = Vec::with_capacity(128);
    let mut sink = 0u64;
    let t0 = Instant::now();
    for k in 0..n {
        let c = CommandFrame { seq: k as u32, ..cmd };
        w.clear();
        match key {
            Some(key) => c.encode_keyed(key, &mut w),
            None => c.encode(&mut w),
        }
        let raw = cobs_decode(&w[..w.len() - 1]).unwrap();
        let back = match key {
            Some(key) => CommandFrame::decode_keyed(&raw, key),
            None => CommandFrame::decode(&raw),
        };
        sink += back.unwrap().seq as u64;
        let s = SensorFrame { seq: k as u32, ..sen };
        w.clear();
        match key {
            Some(key) => s.encode_keyed(key, &mut w),
            None => s.encode(&mut w),
        }
        let raw = cobs_decode(&w[..w.len() - 1]).unwrap();
        let back = match key {
            Some(key) => SensorFrame::decode_keyed(&raw, key),
            None => SensorFrame::decode(&raw),
        };
        sink += back.unwrap().seq as u64;
    }
    let per = t0.elapsed().as_secs_f64() / n as f64;
    assert!(sink > 0);
    per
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

    // 4. keyed frames: the tag's cost per exchange
    let key = RigKey::from_bytes(&[0x42; 32], "bench key").unwrap();
    let n = 200_000;
    let plain = frame_work(None, n);
    let keyed = frame_work(Some(&key), n);
    println!(
        "frames of one exchange (encode + decode command and sensor frame): unkeyed {:.2} us, keyed {:.2} us: \
         the tags add {:.2} us per exchange (n = {n})",
        plain * 1e6,
        keyed * 1e6,
        (keyed - plain) * 1e6
    );
    for key in [None, Some(key.clone())] {
        let r = keyed_rig(false, false, key.clone());
        let mut link = RigLink::open_keyed(&r.url, RigConfig { timeout: 0.5, ..RigConfig::PAPER }, key.clone()).unwrap();
        link.sync(0.0).unwrap();
        let n = 20000;
        let mut rtt = Vec::with_capacity(n);
        for k in 0..n {
            let ex = link.exchange(0.0, false, k as f64 * h, h);
            assert!(ex.sample.is_some(), "lost a frame in the benchmark: {:?}", ex.messages);
            rtt.push(link.counters.round_trip_last);
        }
        println!(
            "lockstep round trip (UDP, {}): {}",
            if key.is_some() { "keyed  " } else { "unkeyed" },
            percentiles(rtt)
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
