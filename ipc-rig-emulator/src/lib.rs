//! The rig emulator: the plant physics of `ipc-physics`, driven exactly as the plant FMU drives
//! it, behind the rig protocol, with encoders, the drive's current-to-force conversion, a
//! transport delay, a command watchdog, and fault injection.
//!
//! **Lockstep** (default): each command `(current, t, h)` is applied over exactly
//! `[t, t + h]` with `Actuator::drive(plant, t, h, F)` -- the call `IPC_Plant`'s `fmi2DoStep`
//! makes -- and the answer carries the encoders at `t + h`, quantised with the sensor model
//! `IPC_Plant` uses (`SensorModel::measure`, resolution `2 pi R_p / x_counts_per_rev` and
//! `2 pi / theta_counts_per_rev`). So a controller in lockstep with the emulator sees the
//! measurements a controller wired to `IPC_Plant` sees (docs/protocol.md, "Lockstep").
//!
//! **Real time**: the plant runs on the emulator's wall clock; a command takes effect when it
//! arrives (plus the transport delay) and the answer is sent `sample_after` later with the
//! encoders latched then. Without commands for `watchdog` seconds the drive is disabled.

use ipc_physics::{
    Actuator, ActuatorParams, EndStops, ParameterError, Plant, PlantParams, RailFriction, SensorModel, State,
};
use ipc_rig::backend::RigConfig;
use ipc_rig::protocol::{command, encode_raw_with_crc, status, CommandFrame, FrameError, SensorFrame};
use ipc_rig::RigKey;
use ipc_rig::transport::{sleep_until, Transport};
use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::Receiver;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// What went wrong setting up or running the emulator.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum EmulatorError {
    /// A name [`EmulatorConfig::set`] does not know.
    #[error("unknown parameter \"{name}\" (known: {known})")]
    UnknownParameter { name: String, known: String },
    /// A plant or drive parameter out of its range.
    #[error(transparent)]
    Parameter(#[from] ParameterError),
    /// An encoder or drive conversion setting out of its range.
    #[error(transparent)]
    Link(#[from] ipc_rig::ParameterError),
    /// A fault kind that does not exist.
    #[error("unknown fault \"{name}\" (known: {})", FaultKind::NAMES)]
    UnknownFault { name: String },
    /// A fault plan or control line that does not parse (the message says what is wrong).
    #[error("{0}")]
    Syntax(String),
    /// The plant integration failed.
    #[error("{0}")]
    Integration(String),
    /// A local rig's transport could not be set up.
    #[error("{0}")]
    Transport(String),
}

/// A fault the emulator can inject.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FaultKind {
    /// Do not answer (the controller times out).
    Timeout,
    /// Send a copy with a damaged byte (bad CRC) before the answer.
    Crc,
    /// Send a well-formed frame one byte too long before the answer.
    Length,
    /// Send a well-formed frame of protocol version 2 before the answer.
    Version,
    /// Send line noise before the answer.
    Garbage,
    /// Send a forged copy of the answer before it: well formed, but tagged with another key
    /// (a keyed rig) or, unkeyed, as a version-1 frame (what a forger without the key can send).
    Forge,
    /// Skip a sensor sequence number.
    Gap,
    /// Send the answer twice.
    Duplicate,
    /// Behave as if the rig firmware had rebooted: new session id, sequence from 0.
    Restart,
    /// Report the cart encoder beyond the rail (x = +/-1.25 m).
    Rail,
    /// Report the pendulum encoder beyond any safety angle (60 deg).
    Angle,
    /// Report the limit switch at the positive end pressed.
    LimitSwitch,
    /// Report a drive fault (and apply no force while it lasts).
    Drive,
    /// Report the emergency stop pressed (and apply no force).
    Estop,
    /// Freeze for this many seconds before answering.
    Stall(f64),
    /// Exit the emulator (a crash) instead of answering.
    Exit,
}

fn syntax(message: String) -> EmulatorError {
    EmulatorError::Syntax(message)
}

impl FaultKind {
    pub const NAMES: &'static str =
        "timeout, crc, length, version, garbage, forge, gap, duplicate, restart, rail, angle, limit, drive, estop, stall, exit";

    fn parse(name: &str, arg: Option<&str>) -> Result<FaultKind, EmulatorError> {
        Ok(match name {
            "timeout" => FaultKind::Timeout,
            "crc" => FaultKind::Crc,
            "length" => FaultKind::Length,
            "version" => FaultKind::Version,
            "garbage" => FaultKind::Garbage,
            "forge" => FaultKind::Forge,
            "gap" => FaultKind::Gap,
            "duplicate" => FaultKind::Duplicate,
            "restart" => FaultKind::Restart,
            "rail" => FaultKind::Rail,
            "angle" => FaultKind::Angle,
            "limit" => FaultKind::LimitSwitch,
            "drive" => FaultKind::Drive,
            "estop" => FaultKind::Estop,
            "stall" => FaultKind::Stall(match arg {
                None => 0.2,
                Some(a) => {
                    a.parse().map_err(|_| syntax(format!("stall duration \"{a}\" is not a number of seconds")))?
                }
            }),
            "exit" => FaultKind::Exit,
            other => return Err(EmulatorError::UnknownFault { name: other.to_string() }),
        })
    }
}

/// A fault on `count` consecutive answers from answer number `at` (0 = the SYNC answer).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FaultPlan {
    pub kind: FaultKind,
    pub at: u64,
    pub count: u64,
}

impl FaultPlan {
    /// `KIND:AT[:COUNT]` (for `stall`, `stall:AT[:SECONDS]`).
    pub fn parse(text: &str) -> Result<FaultPlan, EmulatorError> {
        let mut parts = text.split(':');
        let name = parts.next().unwrap_or("");
        let at = parts
            .next()
            .ok_or_else(|| syntax(format!("--fault {text}: write KIND:AT[:COUNT], e.g. crc:500 or timeout:500:3")))?;
        let at: u64 =
            at.parse().map_err(|_| syntax(format!("--fault {text}: AT = \"{at}\" is not an answer number")))?;
        let third = parts.next();
        if parts.next().is_some() {
            return Err(syntax(format!("--fault {text}: too many fields (KIND:AT[:COUNT])")));
        }
        let kind = FaultKind::parse(name, third)?;
        let count = match (kind, third) {
            (FaultKind::Stall(_), _) | (_, None) => 1,
            (_, Some(c)) => {
                c.parse().map_err(|_| syntax(format!("--fault {text}: COUNT = \"{c}\" is not a number")))?
            }
        };
        Ok(FaultPlan { kind, at, count })
    }
}

/// Run-time control of a running emulator (from its standard input).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Control {
    /// Inject a fault on the next `count` answers.
    Inject(FaultKind, u64),
    Quit,
}

impl Control {
    /// `fault KIND [COUNT|SECONDS]` or `quit`.
    pub fn parse(line: &str) -> Result<Control, EmulatorError> {
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            ["quit"] | ["exit"] => Ok(Control::Quit),
            ["fault", kind, rest @ ..] if rest.len() <= 1 => {
                let k = FaultKind::parse(kind, rest.first().copied())?;
                let count = match (k, rest.first()) {
                    (FaultKind::Stall(_), _) | (_, None) => 1,
                    (_, Some(c)) => c.parse().map_err(|_| syntax(format!("\"{c}\" is not a count")))?,
                };
                Ok(Control::Inject(k, count))
            }
            _ => Err(syntax(format!(
                "unknown command \"{line}\" (fault KIND [COUNT], quit; faults: {})",
                FaultKind::NAMES
            ))),
        }
    }
}

/// Everything the emulator is set up with. Plant parameters are named as the plant FMU's
/// variables ([`EmulatorConfig::set`]).
#[derive(Clone, Debug, PartialEq)]
pub struct EmulatorConfig {
    pub plant: PlantParams,
    pub end_stops: bool,
    pub rail_half_length: f64,
    pub end_stop_restitution: f64,
    pub tolerance: f64,
    pub initial: State,
    /// Sensor noise and offset (the resolutions come from the encoders).
    pub sensor: SensorModel,
    pub actuator: ActuatorParams,
    /// Encoders and drive (only the conversion fields are used).
    pub drive: RigConfig,
    pub realtime: bool,
    /// Real time: disable the drive after this long without a command, s (0 = never).
    pub watchdog: f64,
    pub faults: Vec<FaultPlan>,
}

impl Default for EmulatorConfig {
    fn default() -> Self {
        EmulatorConfig {
            plant: PlantParams { rail_friction: RailFriction::PAPER, ..PlantParams::PAPER },
            end_stops: false,
            rail_half_length: 1.0,
            end_stop_restitution: 0.0,
            tolerance: 1e-10,
            initial: State::default(),
            sensor: SensorModel { seed: 1, ..SensorModel::default() },
            actuator: ActuatorParams::IDEAL,
            drive: RigConfig::PAPER,
            realtime: false,
            watchdog: 0.05,
            faults: Vec::new(),
        }
    }
}

/// Sets one of the emulator's own (non-physical) parameters.
type Setter = fn(&mut EmulatorConfig, f64);

/// The parameters that are not in `ipc_physics::PARAMETERS`: start state, switches, end stops,
/// sensor, numerics (named as the plant FMU's variables), the rig's encoders and drive (named as
/// the controller FMU's), and the watchdog. Names and setting both come from this one list.
const OWN_PARAMETERS: &[(&str, Setter)] = &[
    ("x0", |c, v| c.initial.x = v),
    ("x_dot0", |c, v| c.initial.x_dot = v),
    ("theta0", |c, v| c.initial.theta = v),
    ("theta_dot0", |c, v| c.initial.theta_dot = v),
    ("friction_model", |c, v| c.plant.rail_friction.position_dependent = v != 0.0),
    ("cart_fixed", |c, v| c.plant.cart_fixed = v != 0.0),
    ("end_stops", |c, v| c.end_stops = v != 0.0),
    ("rail_half_length", |c, v| c.rail_half_length = v),
    ("end_stop_restitution", |c, v| c.end_stop_restitution = v),
    ("x_noise_amplitude", |c, v| c.sensor.x_noise_amplitude = v),
    ("x_noise_std", |c, v| c.sensor.x_noise_std = v),
    ("theta_noise_std", |c, v| c.sensor.theta_noise_std = v),
    ("noise_seed", |c, v| c.sensor.seed = v as i32 as u32 as u64),
    ("theta_sensor_offset", |c, v| c.sensor.theta_offset = v),
    ("integrator_tolerance", |c, v| c.tolerance = v),
    ("x_counts_per_rev", |c, v| c.drive.x_counts_per_rev = v),
    ("theta_counts_per_rev", |c, v| c.drive.theta_counts_per_rev = v),
    ("pulley_radius", |c, v| c.drive.pulley_radius = v),
    ("torque_constant", |c, v| c.drive.torque_constant = v),
    ("gear_ratio", |c, v| c.drive.gear_ratio = v),
    ("current_max", |c, v| c.drive.current_max = v),
    ("watchdog", |c, v| c.watchdog = v),
];

impl EmulatorConfig {
    /// Names accepted by [`EmulatorConfig::set`]: its own, then the physical parameters of
    /// `ipc_physics::PARAMETERS`.
    pub fn names() -> Vec<&'static str> {
        OWN_PARAMETERS.iter().map(|(n, _)| *n).chain(ipc_physics::parameters::names()).collect()
    }

    /// Set a parameter by the plant FMU's variable name (or a rig name), SI units.
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), EmulatorError> {
        if let Some((_, set)) = OWN_PARAMETERS.iter().find(|(n, _)| *n == name) {
            set(self, value);
            return Ok(());
        }
        // The physics and drive parameters, by the plant FMU's names.
        let field = self.plant.field_mut(name).or_else(|| self.actuator.field_mut(name));
        *field.ok_or_else(|| EmulatorError::UnknownParameter {
            name: name.to_string(),
            known: Self::names().join(", "),
        })? = value;
        Ok(())
    }

    fn sensor_model(&self) -> SensorModel {
        SensorModel {
            x_resolution: self.drive.x_resolution(),
            theta_resolution: self.drive.theta_resolution(),
            ..self.sensor
        }
    }

    /// Check that a plant can be built and the conversions make sense.
    pub fn validate(&self) -> Result<(), EmulatorError> {
        self.drive.check()?;
        self.actuator.check()?;
        self.start(0.0).map(|_| ())
    }

    fn start(&self, t: f64) -> Result<Running, EmulatorError> {
        let actuator = Actuator::new(self.actuator, t, 0.0);
        let stops = self
            .end_stops
            .then_some(EndStops { half_length: self.rail_half_length, restitution: self.end_stop_restitution });
        let plant = Plant::new(self.plant, stops, self.tolerance, self.initial, actuator.applied_force())
            .map_err(|e| ParameterError { parameter: e.parameter, message: e.message })?;
        Ok(Running { plant, actuator, time: t, force: 0.0 })
    }
}

/// The plant between answers.
struct Running {
    plant: Plant,
    actuator: Actuator,
    /// Time of the plant state (simulated time in lockstep, rig clock in real time), s.
    time: f64,
    /// Force command in effect since `time`, N.
    force: f64,
}

impl Running {
    /// Advance to `t` with the force in effect.
    fn advance_to(&mut self, t: f64) -> Result<(), EmulatorError> {
        let dt = t - self.time;
        if dt > 0.0 {
            self.actuator
                .drive(&mut self.plant, self.time, dt, self.force)
                .map_err(|e| EmulatorError::Integration(e.to_string()))?;
            self.time = t;
        }
        Ok(())
    }
}

/// An answer due in real time.
struct Pending {
    due: Instant,
    echo: u32,
    faults: Vec<FaultKind>,
}

/// Why [`Emulator::run`] returned.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RunEnd {
    Stopped,
    TimeLimit,
    Quit,
    /// An injected `exit` fault.
    Crashed,
}

/// The emulator on a transport.
pub struct Emulator {
    pub config: EmulatorConfig,
    transport: Transport,
    running: Option<Running>,
    session: u32,
    seq: u32,
    /// Answers produced (or suppressed by a fault), the index of fault plans.
    answers: u64,
    injected: Vec<(FaultKind, u64)>,
    enabled: bool,
    watchdog_tripped: bool,
    last_command: Instant,
    origin: Instant,
    pending: Option<Pending>,
    record: Option<std::io::BufWriter<std::fs::File>>,
    pub verbose: bool,
    /// Command frames that could not be decoded.
    pub bad_commands: u64,
    /// Keyed rig: the pre-shared key (every frame in protocol version 2).
    key: Option<RigKey>,
    /// Keyed rig: the controller session being served and its last accepted command.
    controller_nonce: u32,
    link_nonce: u32,
    last_command_seq: u32,
    /// Keyed rig: command frames whose tag did not verify (or without a tag), ignored.
    pub auth_failures: u64,
    /// Keyed rig: correctly tagged command frames of another session or with an old sequence
    /// number (replayed), ignored.
    pub replayed_commands: u64,
}

/// What a rig rejected over its run (from [`LocalRig::finish`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Rejections {
    pub bad_commands: u64,
    pub auth_failures: u64,
    pub replayed_commands: u64,
}

/// A session id from the clock and the process id (never 0).
pub fn new_session() -> u32 {
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos());
    let mut z = (nanos as u64) ^ ((std::process::id() as u64) << 32);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ((z ^ (z >> 31)) as u32).max(1)
}

impl Emulator {
    pub fn new(config: EmulatorConfig, transport: Transport) -> Result<Emulator, EmulatorError> {
        config.validate()?;
        let now = Instant::now();
        Ok(Emulator {
            config,
            transport,
            running: None,
            session: new_session(),
            seq: 0,
            answers: 0,
            injected: Vec::new(),
            enabled: false,
            watchdog_tripped: false,
            last_command: now,
            origin: now,
            pending: None,
            record: None,
            verbose: false,
            bad_commands: 0,
            key: None,
            controller_nonce: 0,
            link_nonce: 0,
            last_command_seq: 0,
            auth_failures: 0,
            replayed_commands: 0,
        })
    }

    /// Speak keyed frames only (protocol version 2) with this pre-shared key. On UDP, answers
    /// then go only to the sender of the last authenticated command.
    pub fn set_key(&mut self, key: RigKey) {
        self.key = Some(key);
        self.transport.lock_peer();
    }

    pub fn rejections(&self) -> Rejections {
        Rejections {
            bad_commands: self.bad_commands,
            auth_failures: self.auth_failures,
            replayed_commands: self.replayed_commands,
        }
    }

    /// Encode a sensor frame as this rig speaks them.
    fn encode(&self, frame: &SensorFrame, out: &mut Vec<u8>) {
        match &self.key {
            Some(k) => frame.encode_keyed(k, out),
            None => frame.encode(out),
        }
    }

    /// A keyed rig's answer to a SYNC it cannot authenticate: a keyed frame flagged
    /// AUTH_REJECTED, with no measurement, to the host that sent it (so that a controller with
    /// another key, or none, can say so instead of timing out).
    fn refuse_sync(&mut self, echo: u32, controller_nonce: u32) {
        let frame = SensorFrame {
            flags: status::EMULATED | status::AUTH_REJECTED,
            echo,
            session: self.session,
            controller_nonce,
            ..Default::default()
        };
        let mut w = Vec::new();
        self.encode(&frame, &mut w);
        self.say("SYNC without a valid tag refused (the controller has another key, or none)");
        if let Err(e) = self.transport.reply_to_sender(&w) {
            self.say(&format!("cannot send: {e}"));
        }
    }

    /// A received block on a keyed rig: authenticate, check freshness, then serve. Returns
    /// false for an injected crash.
    fn on_keyed_frame(&mut self, raw: &[u8]) -> bool {
        let Some(key) = &self.key else { return true };
        match CommandFrame::decode_keyed(raw, key) {
            Ok(cmd) => {
                let newer = cmd.seq.wrapping_sub(self.last_command_seq).wrapping_sub(1) < 0x8000_0000;
                let same_controller = self.link_nonce != 0 && cmd.controller_nonce == self.controller_nonce;
                if cmd.flags & command::SYNC != 0 && !same_controller {
                    // A new controller session: it gets a fresh link nonce, so commands
                    // captured in an earlier session are stale in this one.
                    self.controller_nonce = cmd.controller_nonce;
                    self.link_nonce = ipc_rig::backend::random_nonce();
                    self.last_command_seq = cmd.seq;
                    self.transport.accept_sender();
                    return self.on_command(cmd);
                }
                // A SYNC the same controller sent again (no answer in time) keeps the link
                // nonce, so that whichever answer the controller takes fits the rig's link.
                let fresh = same_controller
                    && newer
                    && (cmd.flags & command::SYNC != 0 || cmd.link_nonce == self.link_nonce);
                if !fresh {
                    self.replayed_commands += 1;
                    self.say(&format!("replayed or stale command {} ignored", cmd.seq));
                    return true;
                }
                self.last_command_seq = cmd.seq;
                self.transport.accept_sender();
                self.on_command(cmd)
            }
            Err(FrameError::Tag) => {
                self.auth_failures += 1;
                self.say("command with a wrong authentication tag ignored");
                if let Some(c) = CommandFrame::unverified_keyed(raw) {
                    if c.flags & command::SYNC != 0 {
                        self.refuse_sync(c.seq, c.controller_nonce);
                    }
                }
                true
            }
            Err(FrameError::Version(ipc_rig::protocol::VERSION)) => {
                self.auth_failures += 1;
                self.say("unkeyed command (protocol version 1) ignored by this keyed rig");
                if let Ok(c) = CommandFrame::decode(raw) {
                    if c.flags & command::SYNC != 0 {
                        self.refuse_sync(c.seq, 0);
                    }
                }
                true
            }
            Err(e) => {
                self.bad_commands += 1;
                self.say(&format!("bad command frame: {e}"));
                true
            }
        }
    }

    pub fn session(&self) -> u32 {
        self.session
    }

    /// Write one CSV line per answer: the true state at the sampling time.
    pub fn record_to(&mut self, path: &std::path::Path) -> std::io::Result<()> {
        let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
        writeln!(w, "t,x,x_dot,theta,theta_dot,force,cart_counts,pendulum_counts,seq")?;
        w.flush()?;
        self.record = Some(w);
        Ok(())
    }

    fn rig_time(&self) -> f64 {
        self.origin.elapsed().as_secs_f64()
    }

    fn say(&self, text: &str) {
        if self.verbose {
            eprintln!("ipc rig: {text}");
        }
    }

    /// Faults acting on the answer about to be produced.
    fn faults_now(&mut self) -> Vec<FaultKind> {
        let n = self.answers;
        let mut active: Vec<FaultKind> =
            self.config.faults.iter().filter(|f| n >= f.at && n < f.at + f.count).map(|f| f.kind).collect();
        for (kind, left) in &mut self.injected {
            if *left > 0 {
                active.push(*kind);
                *left -= 1;
            }
        }
        self.injected.retain(|(_, left)| *left > 0);
        active
    }

    /// Force of a command (zero with the drive disabled or faulted).
    fn force_of(&self, cmd: &CommandFrame, faults: &[FaultKind]) -> f64 {
        if cmd.flags & command::ENABLE == 0 || faults.iter().any(|f| matches!(f, FaultKind::Drive | FaultKind::Estop)) {
            return 0.0;
        }
        let i = cmd.current.clamp(-self.config.drive.current_max, self.config.drive.current_max);
        if i.is_finite() {
            self.config.drive.force_for(i)
        } else {
            0.0
        }
    }

    fn restart_plant(&mut self, t: f64) {
        match self.config.start(t) {
            Ok(r) => self.running = Some(r),
            Err(e) => eprintln!("ipc rig: cannot start the plant: {e}"),
        }
    }

    /// Handle one command frame. Returns false for an injected crash.
    fn on_command(&mut self, cmd: CommandFrame) -> bool {
        self.last_command = Instant::now();
        if cmd.flags & command::BYE != 0 {
            if !self.config.realtime {
                // nothing moves until the next command
            } else if let Some(r) = &mut self.running {
                let _ = r.advance_to(self.origin.elapsed().as_secs_f64());
                r.force = 0.0;
            }
            self.enabled = false;
            self.pending = None;
            self.say(&format!("controller left (command {})", cmd.seq));
            return true;
        }
        let faults = self.faults_now();
        if self.config.realtime {
            let now = self.rig_time();
            if cmd.flags & command::SYNC != 0 || self.running.is_none() {
                self.restart_plant(now);
                if cmd.flags & command::SYNC != 0 {
                    self.say(&format!("new controller session (sync at rig time {now:.6} s)"));
                }
            }
            let force = self.force_of(&cmd, &faults);
            if let Some(r) = &mut self.running {
                if let Err(e) = r.advance_to(now) {
                    eprintln!("ipc rig: plant integration failed: {e}");
                }
                r.force = force;
            }
            self.enabled = cmd.flags & command::ENABLE != 0;
            let hold = if cmd.flags & command::SYNC != 0 { 0 } else { cmd.sample_after_us };
            self.pending =
                Some(Pending { due: Instant::now() + Duration::from_micros(hold as u64), echo: cmd.seq, faults });
            true
        } else {
            if cmd.flags & command::SYNC != 0 {
                self.restart_plant(cmd.t);
                self.say(&format!("new controller session (sync at t = {} s)", cmd.t));
            } else {
                let restart = match &self.running {
                    None => true,
                    Some(r) => cmd.t < r.time - 1e-9 * (1.0 + r.time.abs()),
                };
                if restart {
                    self.restart_plant(cmd.t);
                }
                let force = self.force_of(&cmd, &faults);
                if let Some(r) = &mut self.running {
                    // A lost command leaves a hole in time: fill it with the force held.
                    if cmd.t > r.time + 1e-9 * (1.0 + r.time.abs()) {
                        if let Err(e) = r.advance_to(cmd.t) {
                            eprintln!("ipc rig: plant integration failed: {e}");
                        }
                    }
                    // Exactly what IPC_Plant's fmi2DoStep(t, h) does with F = force.
                    if cmd.h > 0.0 {
                        match r.actuator.drive(&mut r.plant, cmd.t, cmd.h, force) {
                            Ok(_) => r.time = cmd.t + cmd.h,
                            Err(e) => eprintln!("ipc rig: plant integration failed: {e}"),
                        }
                    }
                    r.force = force;
                }
                self.enabled = cmd.flags & command::ENABLE != 0;
            }
            self.answer(cmd.seq, &faults)
        }
    }

    /// Latch the encoders and send the answer to command `echo`, with the faults. Returns false
    /// for an injected crash.
    fn answer(&mut self, echo: u32, faults: &[FaultKind]) -> bool {
        self.answers += 1;
        if faults.contains(&FaultKind::Exit) {
            self.say("injected fault: exit");
            return false;
        }
        for f in faults {
            if let FaultKind::Stall(s) = f {
                self.say(&format!("injected fault: stall {s} s"));
                sleep_until(Instant::now() + Duration::from_secs_f64(s.max(0.0)));
            }
        }
        if self.config.realtime {
            let now = self.rig_time();
            if let Some(r) = &mut self.running {
                if let Err(e) = r.advance_to(now) {
                    eprintln!("ipc rig: plant integration failed: {e}");
                }
            }
        }
        if faults.contains(&FaultKind::Timeout) {
            return true;
        }
        if faults.contains(&FaultKind::Restart) {
            self.session = new_session();
            self.seq = 0;
            self.say("injected fault: restart (new session)");
        }
        if faults.contains(&FaultKind::Gap) {
            self.seq = self.seq.wrapping_add(1);
        }
        let (time, state, force) = match &self.running {
            Some(r) => (r.time, r.plant.state(), r.force),
            None => (0.0, self.config.initial, 0.0),
        };
        let sensor = self.config.sensor_model();
        let (xm, thm) = sensor.measure(time, state.x, state.theta);
        let mut cart_counts = (xm / sensor.x_resolution).round() as i32;
        let mut pendulum_counts = (thm / sensor.theta_resolution).round() as i32;
        let mut flags = status::EMULATED;
        if !self.config.realtime {
            flags |= status::LOCKSTEP;
        }
        if self.enabled {
            flags |= status::DRIVE_ENABLED;
        }
        if self.watchdog_tripped {
            flags |= status::WATCHDOG;
            self.watchdog_tripped = false;
        }
        for f in faults {
            match f {
                FaultKind::Rail => {
                    cart_counts = (1.25f64.copysign(state.x) / sensor.x_resolution).round() as i32;
                }
                FaultKind::Angle => {
                    pendulum_counts =
                        (60f64.to_radians().copysign(state.theta) / sensor.theta_resolution).round() as i32;
                }
                FaultKind::LimitSwitch => flags |= status::LIMIT_POS,
                FaultKind::Drive => flags |= status::DRIVE_FAULT,
                FaultKind::Estop => flags |= status::ESTOP,
                _ => {}
            }
        }
        let frame = SensorFrame {
            flags,
            seq: self.seq,
            echo,
            session: self.session,
            timestamp_us: (time * 1e6).round().max(0.0) as u64,
            cart_counts,
            pendulum_counts,
            controller_nonce: self.controller_nonce,
            link_nonce: self.link_nonce,
        };
        let mut wires: Vec<Vec<u8>> = Vec::new();
        // What the frame is before its CRC: for a keyed rig, the keyed fields and the tag.
        let body = match &self.key {
            Some(k) => {
                let mut b = frame.keyed_body();
                let tag = k.tag(&b);
                b.extend_from_slice(&tag);
                b
            }
            None => frame.body(),
        };
        for f in faults {
            let mut w = Vec::new();
            match f {
                FaultKind::Crc => {
                    self.encode(&frame, &mut w);
                    // damage one payload byte after encoding (the CRC no longer matches);
                    // keep it non-zero so that the framing stays intact
                    let i = 20.min(w.len() - 2);
                    w[i] = if w[i] == 0x5A { 0x3C } else { 0x5A };
                }
                FaultKind::Length => {
                    let mut long = body.clone();
                    long.push(0xA5);
                    encode_raw_with_crc(&long, &mut w);
                }
                FaultKind::Version => {
                    let mut v2 = body.clone();
                    v2[0] = body[0] + 1;
                    encode_raw_with_crc(&v2, &mut w);
                }
                FaultKind::Garbage => w.extend_from_slice(&[0x13, 0x37, 0xC0, 0xFF, 0xEE, 0x00]),
                FaultKind::Forge => {
                    let forged = SensorFrame { cart_counts: frame.cart_counts.wrapping_add(500), ..frame };
                    match &self.key {
                        Some(_) => forged.encode_keyed(&RigKey::from_bytes(&[0x5A; 32], "forger").expect("32 bytes"), &mut w),
                        None => forged.encode(&mut w),
                    }
                }
                _ => continue,
            }
            wires.push(w);
        }
        let mut good = Vec::new();
        self.encode(&frame, &mut good);
        wires.push(good.clone());
        if faults.contains(&FaultKind::Duplicate) {
            wires.push(good);
        }
        for w in &wires {
            if let Err(e) = self.transport.send(w) {
                self.say(&format!("cannot send: {e}"));
            }
        }
        self.seq = self.seq.wrapping_add(1);
        if let Some(rec) = &mut self.record {
            let _ = writeln!(
                rec,
                "{:?},{:?},{:?},{:?},{:?},{:?},{},{},{}",
                time,
                state.x,
                state.x_dot,
                state.theta,
                state.theta_dot,
                force,
                cart_counts,
                pendulum_counts,
                frame.seq
            );
            let _ = rec.flush();
        }
        true
    }

    /// Serve until stopped, `max_runtime` passes, a `quit` control, or an injected crash.
    pub fn run(
        &mut self,
        max_runtime: Option<Duration>,
        control: Option<&Receiver<Control>>,
        stop: Option<Arc<AtomicBool>>,
    ) -> std::io::Result<RunEnd> {
        let end = max_runtime.map(|d| Instant::now() + d);
        loop {
            if stop.as_ref().is_some_and(|s| s.load(Ordering::Relaxed)) {
                return Ok(RunEnd::Stopped);
            }
            if end.is_some_and(|e| Instant::now() >= e) {
                return Ok(RunEnd::TimeLimit);
            }
            if let Some(rx) = control {
                while let Ok(c) = rx.try_recv() {
                    match c {
                        Control::Quit => return Ok(RunEnd::Quit),
                        Control::Inject(kind, count) => {
                            self.say(&format!("fault {kind:?} on the next {count} answer(s)"));
                            self.injected.push((kind, count));
                        }
                    }
                }
            }
            // Wake for the next due answer, the watchdog, or to look at the controls.
            let mut wake = Instant::now() + Duration::from_millis(20);
            if let Some(p) = &self.pending {
                wake = wake.min(p.due);
            }
            if self.config.realtime && self.enabled && self.config.watchdog > 0.0 {
                wake = wake.min(self.last_command + Duration::from_secs_f64(self.config.watchdog));
            }
            match self.transport.recv(Some(wake)) {
                Ok(Some(Ok(raw))) if self.key.is_some() => {
                    if !self.on_keyed_frame(&raw) {
                        return Ok(RunEnd::Crashed);
                    }
                }
                Ok(Some(Ok(raw))) => match CommandFrame::decode(&raw) {
                    Ok(cmd) => {
                        if !self.on_command(cmd) {
                            return Ok(RunEnd::Crashed);
                        }
                    }
                    Err(e) => {
                        self.bad_commands += 1;
                        self.say(&format!("bad command frame: {e}"));
                    }
                },
                Ok(Some(Err(e))) => {
                    self.bad_commands += 1;
                    self.say(&format!("bad command frame: {e}"));
                }
                Ok(None) => {}
                Err(e) => {
                    self.say(&format!("receive error: {e}"));
                    std::thread::sleep(Duration::from_millis(10));
                }
            }
            if self.config.realtime {
                let now = Instant::now();
                if self.pending.as_ref().is_some_and(|p| p.due <= now) {
                    let p = self.pending.take().unwrap();
                    sleep_until(p.due);
                    if !self.answer(p.echo, &p.faults) {
                        return Ok(RunEnd::Crashed);
                    }
                }
                if self.enabled
                    && self.config.watchdog > 0.0
                    && now >= self.last_command + Duration::from_secs_f64(self.config.watchdog)
                {
                    let trip = self.last_command.duration_since(self.origin).as_secs_f64() + self.config.watchdog;
                    if let Some(r) = &mut self.running {
                        let _ = r.advance_to(trip);
                        r.force = 0.0;
                    }
                    self.enabled = false;
                    self.watchdog_tripped = true;
                    self.say("watchdog: no command for too long, drive disabled");
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fault_plans_parse() {
        assert_eq!(FaultPlan::parse("crc:500").unwrap(), FaultPlan { kind: FaultKind::Crc, at: 500, count: 1 });
        assert_eq!(FaultPlan::parse("timeout:10:3").unwrap(), FaultPlan { kind: FaultKind::Timeout, at: 10, count: 3 });
        assert_eq!(
            FaultPlan::parse("stall:7:0.5").unwrap(),
            FaultPlan { kind: FaultKind::Stall(0.5), at: 7, count: 1 }
        );
        assert!(FaultPlan::parse("bogus:1").is_err());
        assert!(FaultPlan::parse("crc").is_err());
        assert_eq!(Control::parse("fault drive 20").unwrap(), Control::Inject(FaultKind::Drive, 20));
        assert_eq!(Control::parse("quit").unwrap(), Control::Quit);
    }

    #[test]
    fn set_by_plant_fmu_names() {
        let mut c = EmulatorConfig::default();
        c.set("theta0", 0.1).unwrap();
        c.set("friction_model", 0.0).unwrap();
        c.set("input_delay", 0.01).unwrap();
        assert_eq!(c.initial.theta, 0.1);
        assert!(!c.plant.rail_friction.position_dependent);
        assert_eq!(c.actuator.delay, 0.01);
        let e = c.set("nonsense", 1.0).unwrap_err();
        assert!(matches!(&e, EmulatorError::UnknownParameter { name, .. } if name == "nonsense"));
        assert!(e.to_string().starts_with("unknown parameter \"nonsense\" (known: x0, "), "{e}");
        c.set("pendulum_length", -1.0).unwrap();
        match c.validate() {
            Err(EmulatorError::Parameter(p)) => assert_eq!(p.parameter, "pendulum_length"),
            other => panic!("{other:?}"),
        }
        c.set("pendulum_length", 0.5).unwrap();
        c.set("pulley_radius", 0.0).unwrap();
        assert!(matches!(c.validate(), Err(EmulatorError::Link(p)) if p.parameter == "pulley_radius"));
        let e = FaultPlan::parse("bogus:1").unwrap_err();
        assert!(matches!(&e, EmulatorError::UnknownFault { name } if name == "bogus"));
        assert!(e.to_string().contains("(known: timeout, crc,"), "{e}");
    }

    /// Every listed name is settable and reaches a distinct part of the configuration.
    #[test]
    fn every_name_sets_its_own_value() {
        let names = EmulatorConfig::names();
        for (i, a) in names.iter().enumerate() {
            assert!(!names[i + 1..].contains(a), "{a} listed twice");
        }
        assert!(ipc_physics::parameters::names().all(|n| names.contains(&n)));
        let base = EmulatorConfig::default();
        let mut changed: Vec<EmulatorConfig> = Vec::new();
        for name in &names {
            let mut c = base.clone();
            // 3 survives the integer and boolean conversions; a switch on by default is set off.
            c.set(name, 3.0).unwrap_or_else(|e| panic!("{name}: {e}"));
            if c == base {
                c.set(name, 0.0).unwrap();
            }
            assert_ne!(c, base, "{name} changes nothing");
            assert!(!changed.contains(&c), "{name} sets the same value as another name");
            changed.push(c);
        }
    }
}

/// Link to a [`LocalRig`]: UDP on the loopback interface or a pseudo-terminal pair.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LocalLink {
    Udp,
    Pty,
}

/// An emulator serving in a thread of this process (tests, benchmarks, a bench-top check of a
/// controller without a rig). Stopped and joined when dropped.
pub struct LocalRig {
    /// What to pass as the controller's `io_url`.
    pub url: String,
    stop: Arc<AtomicBool>,
    handle: Option<std::thread::JoinHandle<Rejections>>,
}

impl LocalRig {
    /// Start `config` behind `link`, serving for at most `max_runtime`; `precise_timers` asks
    /// the serving thread for the least timer slack (for real-time runs).
    pub fn spawn(
        config: EmulatorConfig,
        link: LocalLink,
        max_runtime: Duration,
        precise_timers: bool,
    ) -> Result<LocalRig, EmulatorError> {
        Self::spawn_keyed(config, link, max_runtime, precise_timers, None)
    }

    /// [`LocalRig::spawn`] of a keyed rig (with `Some(key)`: protocol version 2).
    pub fn spawn_keyed(
        config: EmulatorConfig,
        link: LocalLink,
        max_runtime: Duration,
        precise_timers: bool,
        key: Option<RigKey>,
    ) -> Result<LocalRig, EmulatorError> {
        let (transport, url, keep) = match link {
            LocalLink::Pty => {
                let pty = ipc_rig::transport::open_pty()
                    .map_err(|e| EmulatorError::Transport(format!("cannot open a pty pair: {e}")))?;
                let url = format!("serial://{}?baud=115200", pty.path);
                (Transport::stream(pty.master, "pty"), url, Some(pty.slave))
            }
            LocalLink::Udp => {
                let t = Transport::udp_server("127.0.0.1:0".parse().expect("a literal address"))
                    .map_err(|e| EmulatorError::Transport(format!("cannot bind a UDP port on the loopback: {e}")))?;
                let addr = t
                    .local_addr()
                    .ok_or_else(|| EmulatorError::Transport("the UDP transport has no local address".into()))?;
                let url = format!("udp://{addr}");
                (t, url, None)
            }
        };
        let mut emulator = Emulator::new(config, transport)?;
        if let Some(k) = key {
            emulator.set_key(k);
        }
        let stop = Arc::new(AtomicBool::new(false));
        let s = stop.clone();
        let handle = std::thread::spawn(move || {
            // The pty's slave side stays open as long as the emulator serves.
            let _keep = keep;
            if precise_timers {
                ipc_rig::transport::set_precise_timers();
            }
            let _ = emulator.run(Some(max_runtime), None, Some(s));
            emulator.rejections()
        });
        Ok(LocalRig { url, stop, handle: Some(handle) })
    }
}

impl LocalRig {
    /// Stop the rig; what it rejected over its run.
    pub fn finish(mut self) -> Rejections {
        self.stop.store(true, Ordering::Relaxed);
        self.handle.take().and_then(|h| h.join().ok()).unwrap_or_default()
    }
}

impl Drop for LocalRig {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}
