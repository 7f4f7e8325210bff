//! The controller side of the rig link: open it from the `io_backend` URL, exchange one
//! command/sensor frame pair per communication step, pace to the wall clock, detect and count
//! link faults.
//!
//! One step `[t, t + h]` is one exchange: the command frame (current, `t`, `h`, "sample after")
//! goes out, the rig applies the current at once and answers with one sensor frame whose
//! encoder counts are latched at the end of the step:
//! * **lockstep** (`realtime = false`): `sample_after = 0`; a real rig answers at once, a
//!   lockstep emulator integrates exactly `h` first. The step takes as long as the rig needs.
//! * **real time**: the step's deadline is `wall0 + (t + h - t0)`; the command asks the rig to
//!   sample `deadline - now - overhead` later, so that the answer arrives at the deadline. A
//!   step never returns before its deadline (a fast master is held back); a step that ends later
//!   than `lateness_tolerance` after it is a deadline miss, and the schedule then slips by the
//!   lateness (later steps are not hurried to catch up, which would sample at the wrong rate).
//!
//! Link faults are reported per exchange as bits of [`fault`] with a message for each; what to
//! do about them (safe state, latching, logging once) is [`crate::safety`]'s business.

use crate::auth::RigKey;
use crate::protocol::{command, status, CommandFrame, FrameError, SensorFrame, VERSION, VERSION_KEYED};
use crate::transport::{sleep_until, Endpoint, OpenError, Transport};
use std::time::{Duration, Instant};

/// Fault bits (the FMU's `fault_code` output is the OR of those latched in an episode).
pub mod fault {
    /// No sensor frame within `io_timeout` (rig silent, unreachable, or its answer lost).
    pub const TIMEOUT: u32 = 1 << 0;
    /// A corrupt frame: bad CRC, wrong length, wrong version or type, broken framing.
    pub const CORRUPT: u32 = 1 << 1;
    /// Sequence gap (sensor frames missing) or duplicate / out-of-order sensor frame.
    pub const SEQUENCE: u32 = 1 << 2;
    /// The rig restarted (new session id).
    pub const RIG_RESTART: u32 = 1 << 3;
    /// Cart beyond the rail limit, or a limit switch pressed.
    pub const RAIL_LIMIT: u32 = 1 << 4;
    /// Pendulum beyond the safety angle.
    pub const ANGLE_LIMIT: u32 = 1 << 5;
    /// Drive fault, emergency stop, or the rig's command watchdog disabled the drive.
    pub const DRIVE: u32 = 1 << 6;
    /// The rig has been silent for longer than `io_discard_after`: the step is discarded.
    pub const LINK_LOST: u32 = 1 << 7;
    /// Keyed link: a frame whose tag does not verify (forged, another key, or no tag), or a
    /// correctly tagged frame of another session (replayed).
    pub const AUTH: u32 = 1 << 8;

    /// Names of the bits, in bit order.
    pub const NAMES: [&str; 9] = [
        "timeout",
        "corrupt frame",
        "sequence",
        "rig restart",
        "rail limit",
        "angle limit",
        "drive",
        "link lost",
        "authentication",
    ];

    /// "timeout, drive" for a set of bits.
    pub fn describe(bits: u32) -> String {
        let names: Vec<&str> = (0..NAMES.len()).filter(|i| bits & (1 << i) != 0).map(|i| NAMES[i]).collect();
        if names.is_empty() {
            "none".into()
        } else {
            names.join(", ")
        }
    }
}

/// Unit conversions and link settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigConfig {
    /// Pace to the wall clock (else lockstep).
    pub realtime: bool,
    /// Longest wait for a sensor frame beyond the requested sampling delay, s.
    pub timeout: f64,
    /// Lateness beyond which a real-time step is a deadline miss, s.
    pub lateness_tolerance: f64,
    /// Cart encoder counts per revolution of the belt pulley.
    pub x_counts_per_rev: f64,
    /// Pendulum encoder counts per revolution.
    pub theta_counts_per_rev: f64,
    /// Belt pulley radius R_p, m.
    pub pulley_radius: f64,
    /// Motor torque constant K_t, N.m/A.
    pub torque_constant: f64,
    /// Gear ratio K_g between motor and pulley.
    pub gear_ratio: f64,
    /// Motor current limit, A.
    pub current_max: f64,
}

impl RigConfig {
    /// The paper's drive (Table 3: R_p = 0.03184 m, K_t = 0.49 N.m/A, K_g = 5) with this
    /// project's default encoders.
    pub const PAPER: RigConfig = RigConfig {
        realtime: false,
        timeout: 0.1,
        lateness_tolerance: 5e-4,
        x_counts_per_rev: 20000.0,
        theta_counts_per_rev: 4096.0,
        pulley_radius: 0.03184,
        torque_constant: 0.49,
        gear_ratio: 5.0,
        current_max: 2.0,
    };

    /// Cart travel per count, m: `2 pi R_p / x_counts_per_rev`.
    pub fn x_resolution(&self) -> f64 {
        std::f64::consts::TAU * self.pulley_radius / self.x_counts_per_rev
    }
    /// Pendulum angle per count, rad: `2 pi / theta_counts_per_rev`.
    pub fn theta_resolution(&self) -> f64 {
        std::f64::consts::TAU / self.theta_counts_per_rev
    }
    /// Force on the cart per ampere, N/A: `K_t K_g / R_p` (paper: F = K_t K_g I / R_p).
    pub fn newton_per_amp(&self) -> f64 {
        self.torque_constant * self.gear_ratio / self.pulley_radius
    }
    /// Current for a force command, clamped to the current limit: `(current, clamped)`.
    pub fn current_for(&self, force: f64) -> (f64, bool) {
        let i = force / self.newton_per_amp();
        if i.abs() > self.current_max {
            (self.current_max.copysign(i), true)
        } else {
            (i, false)
        }
    }
    /// Force of a current.
    pub fn force_for(&self, current: f64) -> f64 {
        current * self.newton_per_amp()
    }
    /// Positions of encoder counts: `(x [m], theta [rad])`.
    pub fn positions(&self, cart_counts: i32, pendulum_counts: i32) -> (f64, f64) {
        (cart_counts as f64 * self.x_resolution(), pendulum_counts as f64 * self.theta_resolution())
    }

    /// Check the settings; the error names the FMU parameter at fault.
    pub fn check(&self) -> Result<(), ParameterError> {
        let err = |parameter, message| Err(ParameterError { parameter, message });
        let positive = [
            ("io_timeout", self.timeout),
            ("x_counts_per_rev", self.x_counts_per_rev),
            ("theta_counts_per_rev", self.theta_counts_per_rev),
            ("pulley_radius", self.pulley_radius),
            ("torque_constant", self.torque_constant),
            ("gear_ratio", self.gear_ratio),
            ("current_max", self.current_max),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return err(name, format!("must be a finite value > 0, got {v}"));
            }
        }
        if !(self.lateness_tolerance.is_finite() && self.lateness_tolerance >= 0.0) {
            return err("io_lateness_tolerance", format!("must be >= 0 s, got {}", self.lateness_tolerance));
        }
        Ok(())
    }
}

/// A link setting that makes no sense, with what is wrong (the shape of
/// `ipc_physics::ParameterError`; this crate does not depend on the plant physics).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{parameter}: {message}")]
pub struct ParameterError {
    /// Name of the offending parameter (as the controller FMU calls it).
    pub parameter: &'static str,
    pub message: String,
}

/// A sensor frame accepted as the measurement of a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    pub frame: SensorFrame,
    /// Cart position, m.
    pub x: f64,
    /// Pendulum angle, rad.
    pub theta: f64,
    /// Time since the previous accepted sample, s: the sum of the step sizes for a lockstep
    /// rig (exactly `h` when no frame was lost), the rig timestamps' difference otherwise.
    pub dt: f64,
    /// First sample of a new rig session (the previous history does not apply).
    pub restarted: bool,
}

/// Totals since the link was opened.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Counters {
    /// Exchanges that produced a sample.
    pub exchanges: u64,
    pub timeouts: u64,
    pub corrupt_frames: u64,
    pub sequence_gaps: u64,
    pub duplicate_frames: u64,
    /// Late answers to earlier commands, discarded (follow a timeout; not faults themselves).
    pub stale_frames: u64,
    pub rig_restarts: u64,
    /// Keyed link: frames whose tag does not verify (or without a tag), rejected.
    pub auth_failures: u64,
    /// Keyed link: correctly tagged frames of another session (another controller run or link
    /// nonce: captured and replayed), rejected.
    pub replayed_frames: u64,
    pub deadline_misses: u64,
    /// Lateness of the last real-time step, s.
    pub lateness_last: f64,
    /// Worst lateness of a real-time step, s.
    pub lateness_max: f64,
    /// Round trip of the last exchange (send to answer), s.
    pub round_trip_last: f64,
}

/// What one exchange produced.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Exchange {
    pub sample: Option<Sample>,
    /// Fault bits of link events in this exchange.
    pub events: u32,
    /// One message per event (first of each kind), for the log.
    pub messages: Vec<(u32, String)>,
}

impl Exchange {
    fn event(&mut self, bit: u32, message: String) {
        if self.events & bit == 0 {
            self.messages.push((bit, message));
        }
        self.events |= bit;
    }
}

/// An open link to a rig.
pub struct RigLink {
    transport: Transport,
    url: String,
    pub config: RigConfig,
    cmd_seq: u32,
    /// `(session, seq)` of the last sensor frame seen.
    last_sensor: Option<(u32, u32)>,
    last_timestamp_us: Option<u64>,
    /// Simulated time since the last accepted sample (sum of `h`).
    pending_dt: f64,
    /// Real time: wall clock of simulated time `t0`.
    wall0: Instant,
    t0: f64,
    /// Real time: estimated time from sending a command to its answer, beyond the requested
    /// sampling delay, s.
    overhead: f64,
    last_good: Instant,
    pub counters: Counters,
    closed: bool,
    /// Keyed link (protocol version 2): the pre-shared key and the nonces of this session.
    key: Option<RigKey>,
    controller_nonce: u32,
    link_nonce: u32,
}

/// A random non-zero u32 (the kernel's generator; the clock if it is unavailable): nonces need
/// only never repeat, the tags make them unforgeable.
pub fn random_nonce() -> u32 {
    let mut b = [0u8; 4];
    // SAFETY: writes at most 4 bytes into `b`.
    let n = unsafe { libc::getrandom(b.as_mut_ptr() as *mut libc::c_void, 4, 0) };
    let mut x = u32::from_le_bytes(b);
    if n != 4 {
        let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos());
        x = (nanos as u32) ^ ((nanos >> 32) as u32).rotate_left(13) ^ std::process::id();
    }
    x.max(1)
}

/// What a keyed controller makes of a frame during SYNC that says something about the keys.
fn key_mismatch(text: String) -> OpenError {
    OpenError::KeyMismatch(text)
}

fn secs(d: f64) -> Duration {
    Duration::from_secs_f64(d.max(0.0))
}

impl RigLink {
    /// Open the transport named by `url` (nothing is sent yet), unkeyed (protocol version 1).
    pub fn open(url: &str, config: RigConfig) -> Result<RigLink, OpenError> {
        Self::open_keyed(url, config, None)
    }

    /// Open the transport named by `url`; with a key, every frame is keyed (protocol version 2).
    pub fn open_keyed(url: &str, config: RigConfig, key: Option<RigKey>) -> Result<RigLink, OpenError> {
        let transport = match Endpoint::parse(url)? {
            Endpoint::Udp { rig, bind, text } => Transport::udp_client(rig, bind, &text)?,
            Endpoint::Serial { path, baud } => Transport::serial(&path, baud)?,
        };
        let now = Instant::now();
        Ok(RigLink {
            transport,
            url: url.to_string(),
            config,
            cmd_seq: 0,
            last_sensor: None,
            last_timestamp_us: None,
            pending_dt: 0.0,
            wall0: now,
            t0: 0.0,
            overhead: 0.0,
            last_good: now,
            counters: Counters::default(),
            closed: false,
            key,
            controller_nonce: random_nonce(),
            link_nonce: 0,
        })
    }

    /// The link is keyed (protocol version 2).
    pub fn is_keyed(&self) -> bool {
        self.key.is_some()
    }

    pub fn url(&self) -> &str {
        &self.url
    }

    fn next_seq(&mut self) -> u32 {
        self.cmd_seq = self.cmd_seq.wrapping_add(1);
        if self.cmd_seq == 0 {
            self.cmd_seq = 1;
        }
        self.cmd_seq
    }

    fn send(&mut self, frame: &CommandFrame) -> std::io::Result<()> {
        let mut wire = Vec::with_capacity(96);
        match &self.key {
            Some(key) => {
                let keyed = CommandFrame { controller_nonce: self.controller_nonce, link_nonce: self.link_nonce, ..*frame };
                keyed.encode_keyed(key, &mut wire);
            }
            None => frame.encode(&mut wire),
        }
        self.transport.send(&wire)
    }

    /// Decode a sensor frame as this link speaks them (keyed or not).
    fn decode(&self, raw: &[u8]) -> Result<SensorFrame, FrameError> {
        match &self.key {
            Some(key) => SensorFrame::decode_keyed(raw, key),
            None => SensorFrame::decode(raw),
        }
    }

    /// Count and report a frame that is not valid; an unkeyed frame on a keyed link is an
    /// authentication failure (it has no tag), not damage.
    fn reject(&mut self, fe: &FrameError, ex: &mut Exchange) {
        let keyed = self.key.is_some();
        match fe {
            FrameError::Tag => {
                self.counters.auth_failures += 1;
                ex.event(
                    fault::AUTH,
                    "sensor frame with a wrong authentication tag rejected (forged, or made with another key)".into(),
                );
            }
            FrameError::Version(v) if keyed && *v == VERSION => {
                self.counters.auth_failures += 1;
                ex.event(
                    fault::AUTH,
                    "unauthenticated sensor frame (protocol version 1, no tag) rejected on a keyed link".into(),
                );
            }
            _ => {
                self.counters.corrupt_frames += 1;
                ex.event(fault::CORRUPT, format!("corrupt frame from the rig: {fe}"));
            }
        }
    }

    /// A keyed frame whose tag verifies but that belongs to another session: replayed.
    fn replayed(&mut self, f: &SensorFrame, ex: &mut Exchange) -> bool {
        if self.key.is_none() || (f.controller_nonce == self.controller_nonce && f.link_nonce == self.link_nonce) {
            return false;
        }
        self.counters.replayed_frames += 1;
        ex.event(
            fault::AUTH,
            format!(
                "replayed sensor frame rejected: correctly tagged but of another session (controller nonce \
                 {:#010x}, link nonce {:#010x}; this session {:#010x}, {:#010x})",
                f.controller_nonce, f.link_nonce, self.controller_nonce, self.link_nonce
            ),
        );
        true
    }

    fn make_sample(&mut self, frame: SensorFrame, restarted: bool) -> Sample {
        let (x, theta) = self.config.positions(frame.cart_counts, frame.pendulum_counts);
        let dt = if frame.flags & status::LOCKSTEP != 0 {
            self.pending_dt
        } else {
            match self.last_timestamp_us {
                Some(ts) if frame.timestamp_us > ts => (frame.timestamp_us - ts) as f64 * 1e-6,
                _ => self.pending_dt,
            }
        };
        self.pending_dt = 0.0;
        self.last_timestamp_us = Some(frame.timestamp_us);
        self.last_good = Instant::now();
        self.counters.exchanges += 1;
        Sample { frame, x, theta, dt, restarted }
    }

    fn no_answer_reason(e: &std::io::Error, url: &str) -> String {
        match e.kind() {
            std::io::ErrorKind::ConnectionRefused => {
                format!("connection refused: nothing listens at {url} (rig bridge or emulator not running?)")
            }
            _ => format!("link error: {e}"),
        }
    }

    /// First contact: ask for the encoders (SYNC) until a rig answers or `timeout` passes.
    /// Starts the real-time clock: simulated time `t` is now.
    ///
    /// Keyed or not, a key on one side only, or two different keys, end the wait at once with
    /// [`OpenError::KeyMismatch`]: a keyed rig answers an unkeyed or wrongly keyed SYNC with a
    /// keyed refusal (`AUTH_REJECTED`), which an unkeyed controller sees as protocol version 2
    /// and a controller with another key as a tag that does not verify; a keyed controller whose
    /// SYNC gets no answer in the first resend interval adds an unkeyed SYNC (it applies
    /// nothing), which a version-1 rig answers in version 1.
    pub fn sync(&mut self, t: f64) -> Result<Sample, OpenError> {
        self.transport.discard_input();
        let start = Instant::now();
        let give_up = start + secs(self.config.timeout);
        let resend = secs(self.config.timeout.min(0.05));
        let mut reason = format!("no answer within io_timeout = {} s", self.config.timeout);
        let mut my_seqs = Vec::new();
        let mut probe_seqs = Vec::new();
        let mut round = 0;
        self.link_nonce = 0;
        loop {
            let seq = self.next_seq();
            my_seqs.push(seq);
            let frame = CommandFrame { flags: command::SYNC, seq, t, ..Default::default() };
            let sent = Instant::now();
            if let Err(e) = self.send(&frame) {
                reason = Self::no_answer_reason(&e, &self.url);
            }
            if self.key.is_some() && round > 0 {
                // Is an unkeyed (version-1) rig there? Its answer says so.
                let probe = CommandFrame { seq: self.next_seq(), ..frame };
                probe_seqs.push(probe.seq);
                let mut wire = Vec::with_capacity(64);
                probe.encode(&mut wire);
                let _ = self.transport.send(&wire);
            }
            round += 1;
            let wait_until = (sent + resend).min(give_up);
            loop {
                match self.transport.recv(Some(wait_until)) {
                    Ok(None) => break,
                    Err(e) => {
                        reason = Self::no_answer_reason(&e, &self.url);
                        if e.kind() == std::io::ErrorKind::BrokenPipe {
                            return Err(OpenError::NoAnswer(reason));
                        }
                        // e.g. connection refused: try again a little later
                        let now = Instant::now();
                        if now < wait_until {
                            std::thread::sleep((wait_until - now).min(Duration::from_millis(5)));
                        }
                        break;
                    }
                    Ok(Some(Err(fe))) => {
                        self.counters.corrupt_frames += 1;
                        reason = format!("frames arrive but are not valid: {fe}");
                    }
                    Ok(Some(Ok(raw))) => match self.decode(&raw) {
                        Err(fe) => {
                            self.counters.corrupt_frames += 1;
                            reason = format!("frames arrive but are not valid: {fe}");
                            if let Some(e) = self.sync_failure(&fe, &raw, &my_seqs, &probe_seqs) {
                                return Err(e);
                            }
                        }
                        Ok(f) if my_seqs.contains(&f.echo) && (self.key.is_none() || f.controller_nonce == self.controller_nonce) => {
                            if f.flags & status::AUTH_REJECTED != 0 {
                                return Err(key_mismatch(
                                    "the rig rejected the SYNC's authentication tag although its own answer \
                                     verifies under io_key_file: check the rig's key file"
                                        .into(),
                                ));
                            }
                            self.last_sensor = Some((f.session, f.seq));
                            self.last_timestamp_us = None;
                            self.pending_dt = 0.0;
                            self.link_nonce = f.link_nonce;
                            let s = self.make_sample(f, false);
                            self.counters.round_trip_last = sent.elapsed().as_secs_f64();
                            self.wall0 = Instant::now();
                            self.t0 = t;
                            return Ok(Sample { dt: 0.0, ..s });
                        }
                        Ok(_) => {} // answer to somebody else's or an older command
                    },
                }
            }
            if Instant::now() >= give_up {
                return Err(OpenError::NoAnswer(reason));
            }
        }
    }

    /// A frame during SYNC that shows the two sides' keys differ (an answer to one of this
    /// session's SYNCs: its `echo` is read without trusting it, only to name the failure).
    fn sync_failure(&self, fe: &FrameError, raw: &[u8], my_seqs: &[u32], probe_seqs: &[u32]) -> Option<OpenError> {
        let echo = (raw.len() >= 12).then(|| u32::from_le_bytes([raw[8], raw[9], raw[10], raw[11]]));
        let answers_mine = echo.is_some_and(|e| my_seqs.contains(&e) || probe_seqs.contains(&e));
        match (fe, self.key.is_some()) {
            (FrameError::Version(v), false) if *v == VERSION_KEYED => Some(key_mismatch(
                "the rig is keyed (it answers in protocol version 2, with authentication tags) and this \
                 controller has no key: set io_key_file to the rig's key file (docs/protocol.md, section 11)"
                    .into(),
            )),
            (FrameError::Version(v), true) if *v == VERSION && answers_mine => Some(key_mismatch(
                "the rig is not keyed (it answers in protocol version 1, without authentication tags) while \
                 io_key_file is set: give the rig the same key file (ipc rig --key-file FILE), or leave \
                 io_key_file empty for an unkeyed rig"
                    .into(),
            )),
            (FrameError::Tag, true) if answers_mine => Some(key_mismatch(
                "the rig answers with tags that do not verify under the key of io_key_file: the rig and the \
                 controller have different keys (or a host without the key answers in the rig's place)"
                    .into(),
            )),
            (FrameError::Version(v), _) => Some(OpenError::NoAnswer(format!(
                "the rig speaks protocol version {v}, this controller version {} (or {VERSION_KEYED} with a \
                 key): update the rig firmware or the controller FMU so that both use the same version \
                 (docs/protocol.md)",
                VERSION
            ))),
            _ => None,
        }
    }

    /// Time since the last accepted sensor frame.
    pub fn silent_for(&self) -> Duration {
        self.last_good.elapsed()
    }

    /// One step `[t, t + h]`: send `current` (drive enabled if `enable`), receive the sample at
    /// `t + h`. Never blocks longer than the sampling delay plus `timeout`.
    pub fn exchange(&mut self, current: f64, enable: bool, t: f64, h: f64) -> Exchange {
        let mut ex = Exchange::default();
        let seq = self.next_seq();
        let realtime = self.config.realtime;
        let deadline = self.wall0 + secs(t + h - self.t0);
        let start = Instant::now();
        let hold = if realtime {
            deadline.saturating_duration_since(start).saturating_sub(secs(self.overhead))
        } else {
            Duration::ZERO
        };
        let hold_us = hold.as_micros().min(u32::MAX as u128) as u32;
        let frame = CommandFrame {
            flags: if enable { command::ENABLE } else { 0 },
            seq,
            echo: self.last_sensor.map_or(0, |s| s.1),
            sample_after_us: hold_us,
            current: if enable { current } else { 0.0 },
            t,
            h,
            ..Default::default()
        };
        self.pending_dt += h;
        let sent = Instant::now();
        let give_up = sent + Duration::from_micros(hold_us as u64) + secs(self.config.timeout);
        let mut accepted = None;
        match self.send(&frame) {
            Err(e) => {
                self.counters.timeouts += 1;
                ex.event(
                    fault::TIMEOUT,
                    format!("no sensor frame: cannot send the command: {}", Self::no_answer_reason(&e, &self.url)),
                );
            }
            Ok(()) => loop {
                match self.transport.recv(Some(give_up)) {
                    Ok(None) => {
                        self.counters.timeouts += 1;
                        ex.event(
                            fault::TIMEOUT,
                            format!(
                                "no sensor frame within io_timeout = {} s of command {seq} (rig silent or answer lost)",
                                self.config.timeout
                            ),
                        );
                        break;
                    }
                    Err(e) => {
                        self.counters.timeouts += 1;
                        ex.event(fault::TIMEOUT, format!("no sensor frame: {}", Self::no_answer_reason(&e, &self.url)));
                        break;
                    }
                    Ok(Some(Err(fe))) => {
                        self.counters.corrupt_frames += 1;
                        ex.event(fault::CORRUPT, format!("corrupt frame from the rig: {fe}"));
                    }
                    Ok(Some(Ok(raw))) => match self.decode(&raw) {
                        Err(fe) => self.reject(&fe, &mut ex),
                        Ok(f) if f.flags & status::AUTH_REJECTED != 0 => {
                            // A keyed rig's refusal of this controller's unkeyed SYNC probe
                            // (sent when the rig was slow to answer at initialisation): never a
                            // sample.
                            self.counters.stale_frames += 1;
                        }
                        Ok(f) => {
                            if self.replayed(&f, &mut ex) {
                                continue;
                            }
                            if let Some(s) = self.classify(f, seq, &mut ex) {
                                accepted = Some(s);
                                break;
                            }
                        }
                    },
                }
            },
        }
        let arrival = Instant::now();
        if accepted.is_some() {
            self.counters.round_trip_last = (arrival - sent).as_secs_f64();
        }
        if realtime {
            if arrival < deadline {
                sleep_until(deadline);
            }
            let lateness = arrival.saturating_duration_since(deadline).as_secs_f64();
            self.counters.lateness_last = lateness;
            self.counters.lateness_max = self.counters.lateness_max.max(lateness);
            if lateness > self.config.lateness_tolerance {
                self.counters.deadline_misses += 1;
                // Slip the schedule: the following steps keep their period.
                self.wall0 += secs(lateness);
            }
            if accepted.is_some() && hold_us > 0 {
                // Learn the link's overhead only from answers the rig held as asked.
                let measured = (arrival - sent).as_secs_f64() - hold.as_secs_f64();
                if measured >= 0.0 && measured < h {
                    self.overhead = 0.8 * self.overhead + 0.2 * measured;
                }
            }
        }
        ex.sample = accepted;
        ex
    }

    /// Sequence checks of a decoded sensor frame received while waiting for the answer to
    /// command `seq`; the sample if it is that answer.
    fn classify(&mut self, f: SensorFrame, seq: u32, ex: &mut Exchange) -> Option<Sample> {
        let mut restarted = false;
        if let Some((session, last)) = self.last_sensor {
            if f.session != session {
                self.counters.rig_restarts += 1;
                ex.event(
                    fault::RIG_RESTART,
                    format!(
                        "the rig restarted (session {session:#010x} -> {:#010x}, sensor seq {last} -> {}): \
                         its state before the restart is gone",
                        f.session, f.seq
                    ),
                );
                self.last_sensor = None;
                self.last_timestamp_us = None;
                restarted = true;
            } else if f.seq == last || f.seq.wrapping_sub(last) > 0x8000_0000 {
                self.counters.duplicate_frames += 1;
                ex.event(
                    fault::SEQUENCE,
                    format!("duplicate or out-of-order sensor frame: seq {} after seq {last}", f.seq),
                );
                return None;
            }
        }
        if f.echo != seq {
            // A late answer to an earlier command (after a time-out): not this step's sample.
            self.counters.stale_frames += 1;
            self.last_sensor = Some((f.session, f.seq));
            return None;
        }
        if let Some((_, last)) = self.last_sensor {
            let expected = last.wrapping_add(1);
            if f.seq != expected {
                self.counters.sequence_gaps += 1;
                ex.event(
                    fault::SEQUENCE,
                    format!(
                        "sequence gap: sensor seq {} after {last}, {} frame(s) missing",
                        f.seq,
                        f.seq.wrapping_sub(expected)
                    ),
                );
            }
        }
        self.last_sensor = Some((f.session, f.seq));
        Some(self.make_sample(f, restarted))
    }

    /// Tell the rig the controller is leaving (drive disabled). Idempotent.
    pub fn close(&mut self) {
        if self.closed {
            return;
        }
        self.closed = true;
        let seq = self.next_seq();
        let frame = CommandFrame { flags: command::BYE, seq, echo: self.last_sensor.map_or(0, |s| s.1), ..Default::default() };
        let _ = self.send(&frame);
    }
}

impl Drop for RigLink {
    fn drop(&mut self) {
        self.close();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_names_the_parameter_and_errors_are_std_errors() {
        assert!(RigConfig::PAPER.check().is_ok());
        let e = RigConfig { pulley_radius: 0.0, ..RigConfig::PAPER }.check().unwrap_err();
        assert_eq!(e.to_string(), "pulley_radius: must be a finite value > 0, got 0");
        let e = RigConfig { lateness_tolerance: f64::NAN, ..RigConfig::PAPER }.check().unwrap_err();
        assert_eq!(e.parameter, "io_lateness_tolerance");
        // The link's errors work with `?` into `Box<dyn Error>` and keep their messages.
        let errors: Vec<Box<dyn std::error::Error>> = vec![
            Box::new(FrameError::Length { got: 3, expected: 40 }),
            Box::new(OpenError::Busy("port in use".into())),
        ];
        let text: Vec<String> = errors.iter().map(|e| e.to_string()).collect();
        assert_eq!(text, ["wrong length: 3 bytes, expected 40", "port busy: port in use"]);
    }
}
