//! What the FMI 2.0 and FMI 3.0 fuzzers (`fuzz.rs`, `fuzz3.rs` beside this file) share: the
//! random numbers (SplitMix64 written out here: a seed gives the same sequence on every machine
//! and with every crate version, so a run that found something is replayed from its seed), the
//! random arguments drawn from them, the run settings from the environment, and the parts of the
//! oracle that do not depend on the version: the judging of every call's status with its
//! bookkeeping ([`Ledger`]) and the judging of the Model Exchange array getters
//! ([`Trajectory::judge_array`]), generic over the version's statuses ([`Version`]).
#![allow(dead_code)]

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
