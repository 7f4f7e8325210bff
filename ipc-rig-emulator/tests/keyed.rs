//! Keyed links (protocol version 2) against the emulator over UDP on 127.0.0.1: the keyed loop
//! is the unkeyed one bit for bit, key mismatches are named at SYNC (not a time-out), forged
//! commands from another socket never move the cart, replays of captured frames are rejected.
//! Every loop is bounded in steps, every emulator and relay thread in run time.

use ipc_rig::protocol::{command, CommandFrame};
use ipc_rig::{fault, OpenError, RigConfig, RigKey, RigLink};
use ipc_rig_emulator::{EmulatorConfig, LocalLink, LocalRig};
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

fn key(byte: u8) -> RigKey {
    RigKey::from_bytes(&[byte; 32], "test key").unwrap()
}

fn paper_start() -> EmulatorConfig {
    let mut c = EmulatorConfig::default();
    c.set("x0", 0.7).unwrap();
    c.set("theta0", 8f64.to_radians()).unwrap();
    c
}

fn rig(key: Option<RigKey>) -> LocalRig {
    LocalRig::spawn_keyed(paper_start(), LocalLink::Udp, Duration::from_secs(60), false, key).unwrap()
}

fn config() -> RigConfig {
    RigConfig { timeout: 0.5, ..RigConfig::PAPER }
}

fn current(k: usize) -> f64 {
    0.8 * (k as f64 * 0.05).sin()
}

/// `steps` lockstep exchanges with a sinusoidal current; the encoder positions, and the events
/// of every step; `between(k)` runs before step k.
fn drive(link: &mut RigLink, k0: usize, steps: usize, mut between: impl FnMut(usize)) -> (Vec<(f64, f64)>, Vec<u32>) {
    let h = 1e-3;
    let mut pos = Vec::new();
    let mut events = Vec::new();
    for k in k0..k0 + steps {
        between(k);
        let ex = link.exchange(current(k), true, k as f64 * h, h);
        let s = ex.sample.unwrap_or_else(|| panic!("step {k}: no sample: {:?}", ex.messages));
        pos.push((s.x, s.theta));
        events.push(ex.events);
    }
    (pos, events)
}

fn unkeyed_reference(steps: usize) -> Vec<(f64, f64)> {
    let r = rig(None);
    let mut link = RigLink::open(&r.url, config()).unwrap();
    link.sync(0.0).unwrap();
    drive(&mut link, 0, steps, |_| {}).0
}

#[test]
fn keyed_lockstep_equals_the_unkeyed_loop() {
    let reference = unkeyed_reference(300);
    let r = rig(Some(key(1)));
    let mut link = RigLink::open_keyed(&r.url, config(), Some(key(1))).unwrap();
    link.sync(0.0).unwrap();
    let (pos, events) = drive(&mut link, 0, 300, |_| {});
    assert!(events.iter().all(|e| *e == 0), "{events:?}");
    assert_eq!(pos, reference, "the tag changes nothing the plant sees");
    link.close();
    assert_eq!(r.finish(), Default::default(), "nothing rejected by the rig");
}

fn sync_error(rig_key: Option<RigKey>, controller_key: Option<RigKey>) -> String {
    let r = rig(rig_key);
    // A long io_timeout: a time-out would be NoAnswer after 5 s, not KeyMismatch.
    let cfg = RigConfig { timeout: 5.0, ..RigConfig::PAPER };
    let mut link = RigLink::open_keyed(&r.url, cfg, controller_key).unwrap();
    match link.sync(0.0) {
        Err(OpenError::KeyMismatch(m)) => m,
        other => panic!("expected a key mismatch, got {other:?}"),
    }
}

#[test]
fn key_mismatch_at_sync_is_named_not_a_timeout() {
    let m = sync_error(None, Some(key(1)));
    assert!(m.contains("rig is not keyed") && m.contains("io_key_file is set"), "{m}");
    let m = sync_error(Some(key(2)), Some(key(1)));
    assert!(m.contains("different keys"), "{m}");
    let m = sync_error(Some(key(2)), None);
    assert!(m.contains("rig is keyed") && m.contains("this controller has no key"), "{m}");
    // and the kind says so
    assert_eq!(OpenError::KeyMismatch(m).kind(), "keys differ");
}

/// A host without the key sends well-formed ENABLE commands with the full current to the rig
/// from its own socket (unkeyed, tagged with a guessed key, a SYNC with a guessed key): the cart
/// moves exactly as without it, and the controller's link sees nothing.
#[test]
fn a_forger_without_the_key_never_moves_the_cart() {
    let reference = unkeyed_reference(200);
    let r = rig(Some(key(1)));
    let rig_addr: SocketAddr = r.url.strip_prefix("udp://").unwrap().parse().unwrap();
    let mut link = RigLink::open_keyed(&r.url, config(), Some(key(1))).unwrap();
    link.sync(0.0).unwrap();
    let forger = UdpSocket::bind("127.0.0.1:0").unwrap();
    let guessed = key(9);
    let mut sent = 0;
    let (pos, events) = drive(&mut link, 0, 200, |k| {
        if k % 10 != 5 {
            return;
        }
        let push = CommandFrame {
            flags: command::ENABLE,
            seq: k as u32 + 2,
            current: 2.0,
            t: k as f64 * 1e-3,
            h: 1e-3,
            ..Default::default()
        };
        let mut wires = Vec::new();
        let mut w = Vec::new();
        push.encode(&mut w);
        wires.push(w);
        let mut w = Vec::new();
        CommandFrame { controller_nonce: 1, link_nonce: 1, ..push }.encode_keyed(&guessed, &mut w);
        wires.push(w);
        let mut w = Vec::new();
        CommandFrame { flags: command::SYNC, controller_nonce: 7, ..push }.encode_keyed(&guessed, &mut w);
        wires.push(w);
        for w in wires {
            forger.send_to(&w, rig_addr).unwrap();
            sent += 1;
        }
    });
    assert!(events.iter().all(|e| *e == 0), "the controller's answers are not redirected: {events:?}");
    assert_eq!(pos, reference, "forged commands moved the cart");
    link.close();
    let rej = r.finish();
    assert_eq!(rej.auth_failures, sent, "{rej:?}");
}

/// A UDP relay between controller and rig that records every datagram (what a host on the
/// path captures) and whose socket can inject frames either way.
struct Relay {
    sock: UdpSocket,
    rig: SocketAddr,
    controller: Arc<Mutex<Option<SocketAddr>>>,
    /// (to the rig?, datagram)
    captured: Arc<Mutex<Vec<(bool, Vec<u8>)>>>,
    stop: Arc<AtomicBool>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl Relay {
    fn new(rig: SocketAddr) -> Relay {
        let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
        sock.set_read_timeout(Some(Duration::from_millis(2))).unwrap();
        let controller: Arc<Mutex<Option<SocketAddr>>> = Arc::default();
        let captured: Arc<Mutex<Vec<(bool, Vec<u8>)>>> = Arc::default();
        let stop = Arc::new(AtomicBool::new(false));
        let (s, c, cap, st) = (sock.try_clone().unwrap(), Arc::clone(&controller), Arc::clone(&captured), Arc::clone(&stop));
        let handle = std::thread::spawn(move || {
            let end = Instant::now() + Duration::from_secs(60);
            let mut buf = [0u8; 512];
            while !st.load(Ordering::Relaxed) && Instant::now() < end {
                let Ok((n, from)) = s.recv_from(&mut buf) else { continue };
                let to_rig = from != rig;
                let to = if to_rig {
                    *c.lock().unwrap() = Some(from);
                    rig
                } else {
                    match *c.lock().unwrap() {
                        Some(a) => a,
                        None => continue,
                    }
                };
                cap.lock().unwrap().push((to_rig, buf[..n].to_vec()));
                let _ = s.send_to(&buf[..n], to);
            }
        });
        Relay { sock, rig, controller, captured, stop, handle: Some(handle) }
    }

    fn url(&self) -> String {
        format!("udp://{}", self.sock.local_addr().unwrap())
    }

    fn captured(&self, to_rig: bool) -> Vec<Vec<u8>> {
        self.captured.lock().unwrap().iter().filter(|(r, _)| *r == to_rig).map(|(_, d)| d.clone()).collect()
    }

    /// Send a datagram from the relay's socket (the address the controller talks to).
    fn inject(&self, to_rig: bool, datagram: &[u8]) {
        let to = if to_rig { self.rig } else { self.controller.lock().unwrap().expect("a controller") };
        self.sock.send_to(datagram, to).unwrap();
    }
}

impl Drop for Relay {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// Frames captured in one controller session and replayed in the next (commands to the rig,
/// sensor frames to the controller), and frames of the running session replayed: all rejected,
/// counted, and the second session runs exactly as the first.
#[test]
fn replayed_frames_are_rejected() {
    let r = rig(Some(key(1)));
    let relay = Relay::new(r.url.strip_prefix("udp://").unwrap().parse().unwrap());
    let mut first = RigLink::open_keyed(&relay.url(), config(), Some(key(1))).unwrap();
    first.sync(0.0).unwrap();
    let (pos1, _) = drive(&mut first, 0, 100, |_| {});
    drop(first); // BYE
    std::thread::sleep(Duration::from_millis(20)); // let the relay pass the BYE on
    let old_commands = relay.captured(true);
    let old_sensor = relay.captured(false);
    assert!(old_commands.len() >= 101 && old_sensor.len() >= 101);

    let mut second = RigLink::open_keyed(&relay.url(), config(), Some(key(1))).unwrap();
    second.sync(0.0).unwrap();
    let n_before = relay.captured(false).len();
    let (pos2, events) = drive(&mut second, 0, 100, |k| {
        if (10..40).contains(&k) {
            // the first session's commands, in order, to the rig
            relay.inject(true, &old_commands[k - 9]);
        }
        if (50..55).contains(&k) {
            relay.inject(false, &old_sensor[k]); // the first session's answers, to the controller
        }
        if (70..73).contains(&k) {
            // this session's own earlier answers, to the controller (old sequence numbers)
            let now = relay.captured(false);
            relay.inject(false, &now[n_before + k - 65]);
        }
        if k == 80 {
            let now = relay.captured(true);
            relay.inject(true, &now[now.len() - 3]); // this session's own earlier command
        }
    });
    assert_eq!(pos2, pos1, "replays changed what the rig did");
    let c = second.counters;
    assert_eq!(c.replayed_frames, 5, "{c:?}");
    assert_eq!(c.duplicate_frames, 3, "{c:?}");
    assert_eq!(c.auth_failures, 0, "{c:?}");
    let at = |k: usize| events[k];
    assert_eq!(at(50) & fault::AUTH, fault::AUTH);
    assert_eq!(at(70) & fault::SEQUENCE, fault::SEQUENCE);
    assert!(events[..50].iter().all(|e| *e == 0), "replayed commands are invisible to the controller: {events:?}");
    drop(second);
    drop(relay);
    let rej = r.finish();
    assert_eq!(rej.replayed_commands, 31, "{rej:?}");
    assert_eq!(rej.auth_failures, 0, "{rej:?}");
}
