//! What the FMI 2.0 and FMI 3.0 fuzzers (`fuzz.rs`, `fuzz3.rs` beside this file) share: the
//! random numbers (SplitMix64 written out here: a seed gives the same sequence on every machine
//! and with every crate version, so a run that found something is replayed from its seed), the
//! random arguments drawn from them, the run settings from the environment, and the parts of the
//! oracle that do not depend on the version: the judging of every call's status with its
//! bookkeeping ([`Ledger`]) and the judging of the Model Exchange array getters
//! ([`Trajectory::judge_array`]), generic over the version's statuses ([`Version`]); and how a
//! run is driven ([`drive`]: fresh instances, initialisation, a master's integrator steps and
//! event iterations between the random calls), generic over the version's fuzzer ([`Master`]).
#![allow(dead_code)]

use fmi_export::variables::{Causality, Initial, ModelInfo, Start, Variability, Variable};
use std::collections::BTreeMap;
use std::ffi::{c_char, CStr};
use std::fmt::{Debug, Display};
use std::marker::PhantomData;

/// SplitMix64 (Steele, Lea, Flood 2014).
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed)
    }
    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in `0..n`.
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    pub fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
    pub fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Log-uniform magnitude in [10^lo, 10^hi].
    pub fn log_uniform(&mut self, lo: f64, hi: f64) -> f64 {
        10f64.powf(lo + (hi - lo) * self.unit())
    }
    /// A Real as a fuzzer picks it: ordinary, edge case or absurd.
    pub fn real(&mut self) -> f64 {
        const EDGES: [f64; 14] = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            f64::MAX,
            -f64::MAX,
            f64::MIN_POSITIVE,
            5e-324,
            -5e-324,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            1e94,
            -1e94,
        ];
        match self.below(4) {
            0 => EDGES[self.below(EDGES.len())],
            1 => {
                let m = self.log_uniform(-12.0, 12.0);
                if self.chance(0.5) {
                    -m
                } else {
                    m
                }
            }
            _ => 4.0 * self.unit() - 2.0,
        }
    }
    pub fn integer(&mut self) -> i32 {
        match self.below(4) {
            0 => [0, 1, 2, -1, i32::MAX, i32::MIN, 3][self.below(7)],
            1 => self.next() as i32,
            _ => self.below(5) as i32,
        }
    }
    /// An array length as a fuzzer picks it: mostly the declared `n`, sometimes one off, zero
    /// or absurd (the FMU must refuse those before it writes anything).
    pub fn array_len(&mut self, n: usize) -> usize {
        match self.below(20) {
            0 => 0,
            1 => n + 1,
            2 => n.saturating_sub(1),
            3 => n + 1000,
            _ => n,
        }
    }
    /// A kind of call out of the `n` that `kind_of` numbers: mostly (0.85) one the current state
    /// allows, tried up to 21 times (deep sequences), the rest anything.
    pub fn call<C: Copy>(&mut self, n: usize, kind_of: fn(usize) -> C, allowed: impl Fn(C) -> bool) -> C {
        let polite = self.chance(0.85);
        let mut r = self.below(n);
        for _ in 0..20 {
            if !polite || allowed(kind_of(r)) {
                break;
            }
            r = self.below(n);
        }
        kind_of(r)
    }

    /// The start time and step size of a fmi2DoStep or fmi3DoStep: mostly from `time` and
    /// below `max_h` seconds, now and then absurd. (t, h).
    pub fn communication_step(&mut self, time: f64, max_h: f64) -> (f64, f64) {
        let h = match self.below(40) {
            0 => self.real(),
            1 => [f64::MAX, 1e3, 1e6, 0.0, -1e-3][self.below(5)],
            _ => self.log_uniform(-6.0, max_h.log10()),
        };
        let t = if self.chance(0.97) { time } else { self.real() };
        (t, h)
    }

    /// A time a Model Exchange master sets after `time`: mostly a little later, now and then
    /// back inside a rejected step, or anything.
    pub fn time_after(&mut self, time: f64) -> f64 {
        match self.below(20) {
            0 => self.real(),
            1 => time - self.log_uniform(-9.0, 0.0),
            _ => time + self.log_uniform(-9.0, -1.0),
        }
    }

    /// The value references of one or two of `candidates`.
    pub fn one_or_two(&mut self, candidates: &[&Variable]) -> Vec<u32> {
        (0..1 + self.below(2)).map(|_| candidates[self.below(candidates.len())].vr).collect()
    }

    /// Reals to set the variables `vrs` of `info` to: if `polite`, mostly near a variable's
    /// start value (keeps runs going), else as [`Rng::real`] picks them.
    pub fn reals_for(&mut self, info: &ModelInfo, vrs: &[u32], polite: bool) -> Vec<f64> {
        vrs.iter()
            .map(|vr| match (polite, info.variable(*vr).and_then(|v| v.start)) {
                (true, Some(Start::Real(x))) if self.chance(0.8) => {
                    x * (1.0 + 0.2 * (self.unit() - 0.5)) + 0.01 * (self.unit() - 0.5)
                }
                _ => self.real(),
            })
            .collect()
    }

    pub fn string(&mut self) -> String {
        match self.below(5) {
            0 => "fmi".into(),
            1 => String::new(),
            2 => "x".repeat(self.below(200_000)),
            3 => "bogus://nowhere?%s%n".into(),
            _ => "\u{FFFD}ü%d".into(),
        }
    }
}

/// Number of calls and seed of a run: `IPC_FUZZ_CALLS` and `IPC_FUZZ_SEED` override the
/// in-suite defaults (the long run in the README).
pub fn settings(default_calls: u64, default_seed: u64) -> (u64, u64) {
    let var = |k: &str| std::env::var(k).ok().and_then(|v| v.parse().ok());
    (var("IPC_FUZZ_CALLS").unwrap_or(default_calls), var("IPC_FUZZ_SEED").unwrap_or(default_seed))
}

/// C string of a Rust string for messages.
pub fn text(p: *const c_char) -> String {
    unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
}

/// What the shared oracle needs of one FMI version: its status type and how its messages name
/// the statuses. Both versions number the statuses alike (OK 0, Warning 1, Discard 2, Error 3,
/// Fatal 4): the status type's order is the enumeration's.
pub trait Version {
    /// `fmi2Status`, `fmi3Status`.
    type Status: Copy + PartialOrd + Display;
    const WARNING: Self::Status;
    const ERROR: Self::Status;
    /// `fmi2`, `fmi3`: the statuses are `fmi2Error`, `fmi3Fatal` ...
    const PREFIX: &'static str;

    /// OK or Warning: the call did what it was asked.
    fn is_ok(s: Self::Status) -> bool {
        s <= Self::WARNING
    }
    fn is_error(s: Self::Status) -> bool {
        s == Self::ERROR
    }
}

/// The error messages the logger received from the instance under test: how many, those that
/// report a panic caught at the boundary, and the last one.
#[derive(Clone, Debug, Default)]
pub struct ErrorLog {
    pub errors: u64,
    pub panics: Vec<String>,
    pub last: String,
}

impl ErrorLog {
    pub fn record(&mut self, text: String) {
        self.errors += 1;
        if text.contains("panic caught") {
            self.panics.push(text.clone());
        }
        self.last = text;
    }

    /// The last error said that a value came out beyond what the model represents.
    pub fn not_finite(&self) -> bool {
        self.last.contains("is not finite")
    }
}

/// A run's bookkeeping: the calls made and the errors returned, by function, and the last calls,
/// which a breach's message shows with the seed to replay it.
pub struct Ledger<V> {
    /// The fuzzer's name at the head of a breach's message.
    fuzzer: &'static str,
    pub seed: u64,
    pub calls: u64,
    pub errors: u64,
    /// (calls, errors) by function.
    pub by_function: BTreeMap<String, (u64, u64)>,
    trace: Vec<String>,
    version: PhantomData<V>,
}

impl<V: Version> Ledger<V> {
    pub fn new(fuzzer: &'static str, seed: u64) -> Ledger<V> {
        Ledger {
            fuzzer,
            seed,
            calls: 0,
            errors: 0,
            by_function: BTreeMap::new(),
            trace: Vec::new(),
            version: PhantomData,
        }
    }

    pub fn fail(&self, what: String) -> ! {
        let tail: Vec<&String> = self.trace.iter().rev().take(12).collect();
        panic!(
            "{} seed {} call {}: {what}\nlast calls (newest first):\n  {}",
            self.fuzzer,
            self.seed,
            self.calls,
            tail.iter().map(|s| s.as_str()).collect::<Vec<_>>().join("\n  ")
        );
    }

    /// Count and trace the call `label`, made in `state` (where the standard's table says
    /// `allowed`), and judge its `status` by the rules for every call: no panic reported, no
    /// status beyond Error, Error where the table forbids the call, and no Error without an
    /// error message (`log` after the call, `errors_before` its count before). True if the call
    /// returned Error: the instance is then in the error state.
    pub fn judge(
        &mut self,
        label: &str,
        state: impl Debug,
        status: V::Status,
        allowed: Option<bool>,
        log: &ErrorLog,
        errors_before: u64,
    ) -> bool {
        self.calls += 1;
        let error = V::is_error(status);
        let f = self.by_function.entry(label.split('(').next().unwrap_or(label).to_string()).or_default();
        f.0 += 1;
        f.1 += error as u64;
        self.trace.push(format!("{label} in {state:?} -> {status}"));
        if self.trace.len() > 64 {
            self.trace.drain(..32);
        }
        if !log.panics.is_empty() {
            self.fail(format!("a panic was caught at the boundary: {}", log.panics[0]));
        }
        if status > V::ERROR {
            self.fail(format!("{label} returned status {status} (never {}Fatal or beyond)", V::PREFIX));
        }
        if allowed == Some(false) && !error {
            self.fail(format!("{label} is not allowed in {state:?} but returned {status}"));
        }
        if error {
            self.errors += 1;
            if log.errors == errors_before {
                self.fail(format!("{label} returned {}Error without an error message", V::PREFIX));
            }
        }
        error
    }
}

/// Where in the state machine a master sets which variables (the footnotes of FMI 2.0's
/// fmi2SetXXX row; FMI 3.0's setters say the same of each variable).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SetPhase {
    Instantiated,
    Initialization,
    /// Between communication steps (Co-Simulation) or in Event Mode (Model Exchange).
    BetweenSteps,
    ContinuousTime,
    /// Nothing is set here.
    Nowhere,
}

/// The variables of `info` with a start value and of the type `of_type` accepts that the
/// standard lets a master set in `phase`.
pub fn settable(
    info: &'static ModelInfo,
    of_type: impl Fn(&Variable) -> bool,
    phase: SetPhase,
) -> Vec<&'static Variable> {
    info.variables
        .iter()
        .filter(|v| of_type(v) && v.start.is_some())
        .filter(|v| match phase {
            SetPhase::Instantiated => v.variability != Variability::Constant,
            SetPhase::Initialization => {
                v.causality == Causality::Input || matches!(v.initial, None | Some(Initial::Exact))
            }
            SetPhase::BetweenSteps => {
                v.causality == Causality::Input
                    || (v.causality == Causality::Parameter && v.variability == Variability::Tunable)
            }
            SetPhase::ContinuousTime => v.causality == Causality::Input && v.variability == Variability::Continuous,
            SetPhase::Nowhere => false,
        })
        .collect()
}

/// What [`drive`] needs of one version's fuzzer: the states and kinds of call of its oracle
/// that the drive names, and the calls it makes.
pub trait Master {
    type State: Copy + PartialEq;
    type Call: Copy;
    const INSTANTIATED: Self::State;
    const EVENT: Self::State;
    const CONTINUOUS_TIME: Self::State;
    const ERROR: Self::State;
    /// A master's integrator step: the derivatives read, time and states set one explicit
    /// Euler step on, the event indicators read, the step completed; the states read first
    /// when the master does not know them.
    const GET_STATES: Self::Call;
    const INTEGRATOR_STEP: [Self::Call; 4];
    /// The event iteration: the discrete states updated, Continuous-Time Mode entered.
    const EVENT_ITERATION: [Self::Call; 2];

    fn state(&self) -> Self::State;
    /// Model Exchange instances (else Co-Simulation).
    fn model_exchange(&self) -> bool;
    fn rng(&mut self) -> &mut Rng;
    /// Calls judged so far.
    fn calls_made(&self) -> u64;
    /// The master knows the continuous states (has read or set them since they last changed).
    fn states_known(&self) -> bool;
    /// Within an integrator step or event iteration: declared array sizes and valid pointers
    /// only.
    fn set_careful(&mut self, careful: bool);
    fn instantiate(&mut self);
    /// Free the instance and its FMU states.
    fn free(&mut self);
    fn enter_initialization_mode(&mut self);
    /// One random call.
    fn random_call(&mut self);
    /// One call of the integrator step or event iteration, of kind `call`.
    fn master_call(&mut self, call: Self::Call);
}

/// Make `calls` calls on instances of `f`'s FMU: random calls, between which the run makes
/// fresh instances now and then (more often once in the error state), mostly initialises
/// them, and on Model Exchange instances integrates and iterates events as a master does.
pub fn drive<F: Master>(f: &mut F, calls: u64) {
    f.instantiate();
    while f.calls_made() < calls {
        let renewal = if f.state() == F::ERROR { 0.2 } else { 0.002 };
        if f.rng().chance(renewal) {
            f.free();
            f.instantiate();
        }
        // Drive towards stepping: most sequences initialise before they wander off.
        if f.state() == F::INSTANTIATED && f.rng().chance(0.3) {
            f.enter_initialization_mode();
        }
        if f.model_exchange() && f.state() == F::CONTINUOUS_TIME && f.rng().chance(0.5) {
            integrator_step(f);
        } else if f.model_exchange() && f.state() == F::EVENT && f.rng().chance(0.3) {
            event_iteration(f);
        }
        f.random_call();
    }
    f.free();
}

/// What a master's integrator does between events ([`Master::INTEGRATOR_STEP`]), as long as
/// the instance stays in Continuous-Time Mode.
fn integrator_step<F: Master>(f: &mut F) {
    f.set_careful(true);
    let mut calls = F::INTEGRATOR_STEP.to_vec();
    if !f.states_known() {
        calls.insert(0, F::GET_STATES);
    }
    for call in calls {
        if f.state() != F::CONTINUOUS_TIME {
            break;
        }
        f.master_call(call);
    }
    f.set_careful(false);
}

/// The event iteration a master runs in Event Mode, then back to Continuous-Time Mode.
fn event_iteration<F: Master>(f: &mut F) {
    f.set_careful(true);
    for call in F::EVENT_ITERATION {
        if f.state() != F::EVENT {
            break;
        }
        f.master_call(call);
    }
    f.set_careful(false);
}

/// The time events a Model Exchange master follows: the next one the FMU announced, and whether
/// the master has since set a time beyond it (the standard forbids that; the FMU's next
/// announcement is then not judged).
#[derive(Debug, Default)]
pub struct TimeEvents {
    pub next: Option<f64>,
    pub skipped: bool,
}

impl TimeEvents {
    /// The master set the time `t`: note whether that is beyond the announced event.
    pub fn time_set(&mut self, t: f64) {
        if self.next.is_some_and(|te| t > te) {
            self.skipped = true;
        }
    }

    /// A step of `h` from `time`, not beyond the announced event, as an integrator stops there.
    pub fn step_from(&self, time: f64, h: f64) -> f64 {
        self.next.map_or(h, |te| h.min((te - time).max(0.0)))
    }

    /// The announced event is due at `time`.
    pub fn due(&self, time: f64) -> bool {
        self.next.is_some_and(|te| time >= te)
    }

    /// Judge and keep what an event iteration at `time` announced (`defined`, the next event
    /// time `te`): a finite time not before `time`, unless the master skipped an event. Err:
    /// the breach.
    pub fn announced(&mut self, defined: bool, te: f64, time: f64) -> Result<(), String> {
        if defined && !(te.is_finite() && (te >= time || self.skipped)) {
            return Err(format!("next event time {te} is not a finite time from now on"));
        }
        self.next = defined.then_some(te);
        // After a skip the FMU may catch up one announcement at a time.
        self.skipped = self.skipped && defined && te < time;
        Ok(())
    }
}

/// Free the FMU states still held, then the instance.
///
/// # Safety
/// `c` is a live instance, each of `saved` one of its FMU states, the two functions its own.
pub unsafe fn free_instance<C: Copy, S, T, R>(
    c: C,
    saved: Vec<(S, T, f64)>,
    free_fmu_state: unsafe extern "C" fn(C, *mut S) -> R,
    free_instance: unsafe extern "C" fn(C),
) {
    for (mut s, _, _) in saved {
        unsafe { free_fmu_state(c, &mut s) };
    }
    unsafe { free_instance(c) };
}

/// The Model Exchange getters of a whole array.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Array {
    Derivatives,
    EventIndicators,
    ContinuousStates,
    Nominals,
}

/// A Model Exchange array getter of one instance `C`: its C function, what it gets and the
/// number of values declared.
pub struct ArrayGetter<C, S> {
    pub name: &'static str,
    pub array: Array,
    pub declared: usize,
    pub get: unsafe extern "C" fn(C, *mut f64, usize) -> S,
}

/// One call of a Model Exchange array getter: `n` values asked of the `declared` ones, into a
/// null pointer if `null`, returning `status` with `out` (NaN where nothing was written).
pub struct ArrayRead<S> {
    pub array: Array,
    pub label: String,
    pub status: S,
    pub n: usize,
    pub declared: usize,
    pub null: bool,
    pub out: Vec<f64>,
}

impl<S> ArrayRead<S> {
    /// Call `getter` on `c` at `time` as a fuzzer does: the declared number of values if
    /// `careful` (within an integrator step), else as [`Rng::array_len`] picks it, and now and
    /// then into a null pointer.
    ///
    /// # Safety
    /// `c` is a live instance of the FMU whose function `getter.get` is.
    pub unsafe fn call<C>(rng: &mut Rng, careful: bool, c: C, getter: ArrayGetter<C, S>, time: f64) -> ArrayRead<S> {
        let ArrayGetter { name, array, declared, get } = getter;
        let n = if careful { declared } else { rng.array_len(declared) };
        let mut out = vec![f64::NAN; n];
        let null = n > 0 && !careful && rng.chance(0.02);
        let ptr = if null { std::ptr::null_mut() } else { out.as_mut_ptr() };
        let status = unsafe { get(c, ptr, n) };
        ArrayRead { array, label: format!("{name}({n} of {declared}) at t = {time}"), status, n, declared, null, out }
    }
}

/// What follows from an array read for the master.
#[derive(Debug, PartialEq, Eq)]
pub enum ArrayOutcome {
    Nothing,
    /// Derivatives read (the next explicit Euler step uses them).
    Derivatives,
    /// An event indicator changed sign in Continuous-Time Mode: a state event, which the
    /// master handles in Event Mode.
    StateEvent,
}

/// What a Model Exchange master keeps between calls: the continuous states it integrates from
/// and the derivatives of its last evaluation (both read in Event or Continuous-Time Mode),
/// and the event indicators last read in Continuous-Time Mode (for their sign changes).
#[derive(Debug, Default)]
pub struct Trajectory {
    pub x: Vec<f64>,
    pub dx: Vec<f64>,
    pub z: Vec<f64>,
}

impl Trajectory {
    pub fn clear(&mut self) {
        self.x.clear();
        self.dx.clear();
        self.z.clear();
    }

    /// Judge an array read and keep what a master keeps of it. A read that succeeded must have
    /// had the declared size and a valid pointer, and gives finite numbers (nominals > 0); one
    /// that failed with both must not have been `required` (allowed in `state` and not the error
    /// state), or must have said that the values are beyond what the model represents
    /// (`not_finite_logged`). `between_events`: `state` is Event or Continuous-Time Mode;
    /// `continuous_time`: Continuous-Time Mode. Err: the breach.
    pub fn judge_array<V: Version>(
        &mut self,
        read: ArrayRead<V::Status>,
        state: impl Debug,
        between_events: bool,
        continuous_time: bool,
        required: bool,
        not_finite_logged: impl FnOnce() -> bool,
    ) -> Result<ArrayOutcome, String> {
        let ArrayRead { array, label, status, n, declared, null, out } = read;
        let valid = n == declared && !null;
        if !V::is_ok(status) {
            if valid && required && !not_finite_logged() {
                // Derivatives and indicators may fail for parameters, inputs or states beyond
                // what the model represents (logged, saying so); the others only read.
                return Err(format!("{label} with the declared size failed in {state:?}"));
            }
            return Ok(ArrayOutcome::Nothing);
        }
        if !valid {
            return Err(format!("{label} with a wrong size or a null pointer returned {status}"));
        }
        if let Some(v) = out.iter().find(|v| !v.is_finite()) {
            return Err(format!("{label} returned {v}, not finite (in {state:?})"));
        }
        Ok(match array {
            Array::Nominals if out.iter().any(|v| *v <= 0.0) => {
                return Err(format!("{label} returned a nominal <= 0: {out:?}"));
            }
            Array::Derivatives => {
                self.dx = out;
                ArrayOutcome::Derivatives
            }
            Array::ContinuousStates if between_events => {
                self.x = out;
                ArrayOutcome::Nothing
            }
            Array::EventIndicators if continuous_time => {
                let crossed =
                    self.z.len() == out.len() && self.z.iter().zip(&out).any(|(a, b)| (*a > 0.0) != (*b > 0.0));
                self.z = out;
                if crossed {
                    ArrayOutcome::StateEvent
                } else {
                    ArrayOutcome::Nothing
                }
            }
            _ => ArrayOutcome::Nothing,
        })
    }
}
