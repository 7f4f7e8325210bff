//! A fuzzer of FMI 2.0 co-simulation FMUs on their C functions: random call sequences with
//! random (valid, invalid and absurd) arguments, judged against the standard's state machine.
//! Shared by the FMU crates' `tests/fuzz.rs` (`#[path]`-included), which link the FMU's rlib
//! and hand its exported `extern "C"` functions over in an [`Api`].
//!
//! The oracle, written from the standard (FMI 2.0, section 4.2.4) independently of the export
//! layer's own tables:
//! * a function called in a state where the standard does not allow it returns fmi2Error;
//! * a call returns fmi2OK, fmi2Warning, fmi2Discard or fmi2Error, never fmi2Fatal or a
//!   value outside the enumeration; fmi2Error puts the instance in the Error state, from which
//!   only the functions allowed there succeed;
//! * the state follows the transitions (enter/exit initialisation, step complete or failed,
//!   terminated, reset, the state saved in an FMU state);
//! * fmi2GetXXX of valid, correctly typed value references in an allowed state succeeds, and
//!   every Real it returns is finite;
//! * after fmi2DoStep with fmi2OK/fmi2Warning the time has advanced by h, after fmi2Discard
//!   fmi2LastSuccessfulTime lies within the step;
//! * every fmi2Error is explained by an error message to the logger, and no call reports a
//!   panic caught at the boundary.
//!
//! The random numbers come from SplitMix64 written out here: a seed gives the same sequence
//! on every machine and with every crate version (a run that found something is replayed
//! from its seed).
#![allow(dead_code, non_upper_case_globals)]

use fmi_export::binding::*;
use fmi_export::variables::{Causality, Initial, ModelInfo, Start, Variability, Variable};
use std::collections::BTreeMap;
use std::ffi::{c_char, CStr, CString};
use std::ptr::{null, null_mut};
use std::sync::{Mutex, Once};

/// The exported C functions of one FMU.
pub struct Api {
    pub instantiate: unsafe extern "C" fn(
        fmi2String,
        fmi2Type,
        fmi2String,
        fmi2String,
        *const fmi2CallbackFunctions,
        fmi2Boolean,
        fmi2Boolean,
    ) -> fmi2Component,
    pub free_instance: unsafe extern "C" fn(fmi2Component),
    pub set_debug_logging: unsafe extern "C" fn(fmi2Component, fmi2Boolean, usize, *const fmi2String) -> fmi2Status,
    pub setup_experiment:
        unsafe extern "C" fn(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real) -> fmi2Status,
    pub enter_initialization_mode: unsafe extern "C" fn(fmi2Component) -> fmi2Status,
    pub exit_initialization_mode: unsafe extern "C" fn(fmi2Component) -> fmi2Status,
    pub terminate: unsafe extern "C" fn(fmi2Component) -> fmi2Status,
    pub reset: unsafe extern "C" fn(fmi2Component) -> fmi2Status,
    pub get_real: unsafe extern "C" fn(fmi2Component, *const u32, usize, *mut f64) -> fmi2Status,
    pub get_integer: unsafe extern "C" fn(fmi2Component, *const u32, usize, *mut i32) -> fmi2Status,
    pub get_boolean: unsafe extern "C" fn(fmi2Component, *const u32, usize, *mut i32) -> fmi2Status,
    pub get_string: unsafe extern "C" fn(fmi2Component, *const u32, usize, *mut fmi2String) -> fmi2Status,
    pub set_real: unsafe extern "C" fn(fmi2Component, *const u32, usize, *const f64) -> fmi2Status,
    pub set_integer: unsafe extern "C" fn(fmi2Component, *const u32, usize, *const i32) -> fmi2Status,
    pub set_boolean: unsafe extern "C" fn(fmi2Component, *const u32, usize, *const i32) -> fmi2Status,
    pub set_string: unsafe extern "C" fn(fmi2Component, *const u32, usize, *const fmi2String) -> fmi2Status,
    pub get_fmu_state: unsafe extern "C" fn(fmi2Component, *mut fmi2FMUstate) -> fmi2Status,
    pub set_fmu_state: unsafe extern "C" fn(fmi2Component, fmi2FMUstate) -> fmi2Status,
    pub free_fmu_state: unsafe extern "C" fn(fmi2Component, *mut fmi2FMUstate) -> fmi2Status,
    pub serialized_size: unsafe extern "C" fn(fmi2Component, fmi2FMUstate, *mut usize) -> fmi2Status,
    pub serialize: unsafe extern "C" fn(fmi2Component, fmi2FMUstate, *mut fmi2Byte, usize) -> fmi2Status,
    pub deserialize: unsafe extern "C" fn(fmi2Component, *const fmi2Byte, usize, *mut fmi2FMUstate) -> fmi2Status,
    pub do_step: unsafe extern "C" fn(fmi2Component, f64, f64, fmi2Boolean) -> fmi2Status,
    pub cancel_step: unsafe extern "C" fn(fmi2Component) -> fmi2Status,
    pub get_real_status: unsafe extern "C" fn(fmi2Component, fmi2StatusKind, *mut f64) -> fmi2Status,
    pub get_boolean_status: unsafe extern "C" fn(fmi2Component, fmi2StatusKind, *mut fmi2Boolean) -> fmi2Status,
    pub get_status: unsafe extern "C" fn(fmi2Component, fmi2StatusKind, *mut fmi2Status) -> fmi2Status,
}

/// An [`Api`] from the `c_abi` module `export_fmi2!` generates.
#[macro_export]
macro_rules! fmi2_api {
    ($m:path) => {{
        use $m as c;
        $crate::fuzz::Api {
            instantiate: c::fmi2Instantiate,
            free_instance: c::fmi2FreeInstance,
            set_debug_logging: c::fmi2SetDebugLogging,
            setup_experiment: c::fmi2SetupExperiment,
            enter_initialization_mode: c::fmi2EnterInitializationMode,
            exit_initialization_mode: c::fmi2ExitInitializationMode,
            terminate: c::fmi2Terminate,
            reset: c::fmi2Reset,
            get_real: c::fmi2GetReal,
            get_integer: c::fmi2GetInteger,
            get_boolean: c::fmi2GetBoolean,
            get_string: c::fmi2GetString,
            set_real: c::fmi2SetReal,
            set_integer: c::fmi2SetInteger,
            set_boolean: c::fmi2SetBoolean,
            set_string: c::fmi2SetString,
            get_fmu_state: c::fmi2GetFMUstate,
            set_fmu_state: c::fmi2SetFMUstate,
            free_fmu_state: c::fmi2FreeFMUstate,
            serialized_size: c::fmi2SerializedFMUstateSize,
            serialize: c::fmi2SerializeFMUstate,
            deserialize: c::fmi2DeSerializeFMUstate,
            do_step: c::fmi2DoStep,
            cancel_step: c::fmi2CancelStep,
            get_real_status: c::fmi2GetRealStatus,
            get_boolean_status: c::fmi2GetBooleanStatus,
            get_status: c::fmi2GetStatus,
        }
    }};
}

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

// ------------------------------------------------------------------------------------------
// Log capture (through fmi-sys's C helper and the `log` crate, as in fmi-export's tests)
// ------------------------------------------------------------------------------------------

struct Capture;
static CAPTURE: Capture = Capture;
/// (errors, panics reported) by instance name.
static COUNTS: Mutex<BTreeMap<String, (u64, Vec<String>)>> = Mutex::new(BTreeMap::new());

impl log::Log for Capture {
    fn enabled(&self, _: &log::Metadata) -> bool {
        true
    }
    fn log(&self, r: &log::Record) {
        if r.level() != log::Level::Error {
            return;
        }
        let mut c = COUNTS.lock().unwrap_or_else(|e| e.into_inner());
        let e = c.entry(r.target().to_string()).or_default();
        e.0 += 1;
        let text = r.args().to_string();
        if text.contains("panic caught") {
            e.1.push(text);
        }
    }
    fn flush(&self) {}
}

fn error_count(name: &str) -> (u64, Vec<String>) {
    COUNTS.lock().unwrap_or_else(|e| e.into_inner()).get(name).cloned().unwrap_or_default()
}

fn callbacks() -> fmi2CallbackFunctions {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        log::set_logger(&CAPTURE).expect("no other logger in the fuzz binary");
        log::set_max_level(log::LevelFilter::Trace);
    });
    fmi2CallbackFunctions {
        logger: Some(fmi_sys::fmi2::logger::callback_logger_handler),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: null_mut(),
    }
}

// ------------------------------------------------------------------------------------------
// The oracle's state machine
// ------------------------------------------------------------------------------------------

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum St {
    Instantiated,
    Init,
    Complete,
    Failed,
    Terminated,
    Error,
}
use St::*;

/// The standard's table: may a function of this kind be called in `s`?
fn allowed(call: Call, s: St) -> bool {
    match call {
        Call::SetDebugLogging | Call::Reset | Call::FmuState => true,
        Call::Setup | Call::Enter => s == Instantiated,
        Call::Exit => s == Init,
        Call::Terminate => matches!(s, Complete | Failed),
        Call::Get => s != Instantiated,
        Call::Set => matches!(s, Instantiated | Init | Complete),
        Call::DoStep => s == Complete,
        Call::CancelStep => false,
        Call::Status => matches!(s, Complete | Failed | Terminated),
    }
}

/// The kind of call `one_call` makes for its random number `r`.
fn kind_of(r: usize) -> Call {
    match r {
        0..=2 => Call::SetDebugLogging,
        3..=4 => Call::Setup,
        5..=7 => Call::Enter,
        8..=11 => Call::Exit,
        12 => Call::Terminate,
        13 => Call::Reset,
        14..=21 => Call::Get,
        22..=41 => Call::Set,
        42..=47 => Call::FmuState,
        48..=49 => Call::CancelStep,
        50..=52 => Call::Status,
        _ => Call::DoStep,
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Call {
    SetDebugLogging,
    Reset,
    FmuState,
    Setup,
    Enter,
    Exit,
    Terminate,
    Get,
    Set,
    DoStep,
    CancelStep,
    Status,
}

/// Figures of a run.
#[derive(Debug, Default)]
pub struct Report {
    pub calls: u64,
    pub steps_ok: u64,
    pub steps_discarded: u64,
    pub steps_failed: u64,
    pub errors: u64,
    pub instances: u64,
    /// (calls, errors) by function.
    pub by_function: BTreeMap<String, (u64, u64)>,
}

struct Fuzz<'a> {
    api: &'a Api,
    info: &'static ModelInfo,
    guid: CString,
    rng: Rng,
    cb: Box<fmi2CallbackFunctions>,
    c: fmi2Component,
    name: String,
    state: St,
    time: f64,
    /// FMU states held, with the oracle state and time they were taken in.
    saved: Vec<(fmi2FMUstate, St, f64)>,
    /// Largest h the run uses for ordinary steps (absurd ones come on top).
    max_h: f64,
    report: Report,
    trace: Vec<String>,
    seed: u64,
}

impl<'a> Fuzz<'a> {
    fn fail(&self, what: String) -> ! {
        let tail: Vec<&String> = self.trace.iter().rev().take(12).collect();
        panic!(
            "fuzz seed {} call {}: {what}\nlast calls (newest first):\n  {}",
            self.seed,
            self.report.calls,
            tail.iter().map(|s| s.as_str()).collect::<Vec<_>>().join("\n  ")
        );
    }

    fn instantiate(&mut self) {
        self.report.instances += 1;
        self.name = format!("fuzz-{}-{}", self.seed, self.report.instances);
        let n = CString::new(self.name.clone()).unwrap();
        let logging = self.rng.chance(0.5) as fmi2Boolean;
        let c = unsafe {
            (self.api.instantiate)(
                n.as_ptr(),
                fmi2Type_fmi2CoSimulation,
                self.guid.as_ptr(),
                null(),
                &*self.cb,
                0,
                logging,
            )
        };
        if c.is_null() {
            self.fail("fmi2Instantiate with valid arguments returned NULL".into());
        }
        self.c = c;
        self.state = Instantiated;
        self.time = 0.0;
    }

    fn free(&mut self) {
        for (mut s, _, _) in std::mem::take(&mut self.saved) {
            unsafe { (self.api.free_fmu_state)(self.c, &mut s) };
        }
        unsafe { (self.api.free_instance)(self.c) };
        self.c = null_mut();
    }

    /// Judge the status of a call of kind `call` (`valid`: its arguments were all valid).
    fn judge(&mut self, call: Call, label: &str, status: fmi2Status, errors_before: u64) -> fmi2Status {
        self.report.calls += 1;
        let f = self.report.by_function.entry(label.split('(').next().unwrap_or(label).to_string()).or_default();
        f.0 += 1;
        f.1 += (status == fmi2Status_fmi2Error) as u64;
        self.trace.push(format!("{label} in {:?} -> {status}", self.state));
        if self.trace.len() > 64 {
            self.trace.drain(..32);
        }
        let (errors, panics) = error_count(&self.name);
        if !panics.is_empty() {
            self.fail(format!("a panic was caught at the boundary: {}", panics[0]));
        }
        if status > fmi2Status_fmi2Error {
            self.fail(format!("{label} returned status {status} (never fmi2Fatal or beyond)"));
        }
        if !allowed(call, self.state) && status != fmi2Status_fmi2Error {
            self.fail(format!("{label} is not allowed in {:?} but returned {status}", self.state));
        }
        if status == fmi2Status_fmi2Error {
            self.report.errors += 1;
            if errors == errors_before {
                self.fail(format!("{label} returned fmi2Error without an error message"));
            }
            self.state = Error;
        }
        status
    }

    fn errors_now(&self) -> u64 {
        error_count(&self.name).0
    }

    fn pick_vrs(&mut self, want: Option<&'static str>) -> Vec<u32> {
        let n = self.rng.below(6);
        let nv = self.info.variables.len() as u32;
        (0..n)
            .map(|_| {
                if self.rng.chance(0.03) {
                    nv + self.rng.below(5) as u32 // unknown value reference
                } else if let Some(t) = want {
                    let of_type: Vec<u32> =
                        self.info.variables.iter().filter(|v| v.kind.access_type() == t).map(|v| v.vr).collect();
                    if of_type.is_empty() || self.rng.chance(0.05) {
                        self.rng.below(nv as usize) as u32
                    } else {
                        of_type[self.rng.below(of_type.len())]
                    }
                } else {
                    self.rng.below(nv as usize) as u32
                }
            })
            .collect()
    }

    fn all_of_type(&self, vrs: &[u32], t: &str) -> bool {
        vrs.iter().all(|vr| self.info.variable(*vr).is_some_and(|v| v.kind.access_type() == t))
    }

    fn one_call(&mut self) {
        let e0 = self.errors_now();
        let c = self.c;
        let api = self.api;
        // Mostly calls the current state allows (deep sequences), the rest anything.
        let polite = self.rng.chance(0.85);
        let mut r = self.rng.below(100);
        for _ in 0..20 {
            if !polite || allowed(kind_of(r), self.state) {
                break;
            }
            r = self.rng.below(100);
        }
        match r {
            0..=2 => {
                let cats = ["logEvents", "logStatusWarning", "logStatusDiscard", "logStatusError", "logAll", "bogus"];
                let chosen: Vec<&CStr> = (0..self.rng.below(3))
                    .map(|_| match cats[self.rng.below(cats.len())] {
                        "logEvents" => c"logEvents",
                        "logStatusWarning" => c"logStatusWarning",
                        "logStatusDiscard" => c"logStatusDiscard",
                        "logStatusError" => c"logStatusError",
                        "logAll" => c"logAll",
                        _ => c"bogus",
                    })
                    .collect();
                let on = self.rng.chance(0.5) as fmi2Boolean;
                // Errors stay on: the oracle wants every fmi2Error explained.
                let chosen: Vec<&CStr> = chosen.into_iter().filter(|c| on != 0 || *c != c"logStatusError").collect();
                let ptrs: Vec<fmi2String> = chosen.iter().map(|c| c.as_ptr()).collect();
                let s = unsafe { (api.set_debug_logging)(c, on, ptrs.len(), ptrs.as_ptr()) };
                self.judge(Call::SetDebugLogging, "fmi2SetDebugLogging", s, e0);
            }
            3..=4 => {
                let start = if self.rng.chance(0.9) { 0.0 } else { self.rng.real() };
                let (td, tol) = (self.rng.chance(0.5) as fmi2Boolean, self.rng.real());
                let (sd, stop) = (self.rng.chance(0.3) as fmi2Boolean, start + self.rng.log_uniform(-3.0, 3.0));
                let s = unsafe { (api.setup_experiment)(c, td, tol, start, sd, stop) };
                if self.judge(Call::Setup, &format!("fmi2SetupExperiment(start {start})"), s, e0) <= 1 {
                    self.time = start;
                }
            }
            5..=7 => {
                let s = unsafe { (api.enter_initialization_mode)(c) };
                if self.judge(Call::Enter, "fmi2EnterInitializationMode", s, e0) <= 1 {
                    self.state = Init;
                }
            }
            8..=11 => {
                let s = unsafe { (api.exit_initialization_mode)(c) };
                if self.judge(Call::Exit, "fmi2ExitInitializationMode", s, e0) <= 1 {
                    self.state = Complete;
                }
            }
            12 => {
                let s = unsafe { (api.terminate)(c) };
                if self.judge(Call::Terminate, "fmi2Terminate", s, e0) <= 1 {
                    self.state = Terminated;
                }
            }
            13 => {
                let s = unsafe { (api.reset)(c) };
                if self.judge(Call::Reset, "fmi2Reset", s, e0) <= 1 {
                    self.state = Instantiated;
                    self.time = 0.0;
                }
            }
            14..=21 => self.get_values(e0),
            22..=41 => self.set_values(e0),
            42..=47 => self.fmu_state(e0),
            48..=49 => {
                let s = unsafe { (api.cancel_step)(c) };
                self.judge(Call::CancelStep, "fmi2CancelStep", s, e0);
            }
            50..=52 => {
                let mut v = f64::NAN;
                let s = unsafe { (api.get_real_status)(c, fmi2StatusKind_fmi2LastSuccessfulTime, &mut v) };
                if self.judge(Call::Status, "fmi2GetRealStatus", s, e0) == 0 && !v.is_finite() {
                    self.fail(format!("fmi2LastSuccessfulTime = {v}"));
                }
                let mut b = -1;
                let e0 = self.errors_now();
                let s = unsafe { (api.get_boolean_status)(c, fmi2StatusKind_fmi2Terminated, &mut b) };
                self.judge(Call::Status, "fmi2GetBooleanStatus", s, e0);
                let mut st = 99;
                let e0 = self.errors_now();
                let s = unsafe { (api.get_status)(c, self.rng.below(5) as fmi2StatusKind, &mut st) };
                self.judge(Call::Status, "fmi2GetStatus", s, e0);
            }
            _ => self.do_step(e0),
        }
    }

    fn get_values(&mut self, e0: u64) {
        let (c, api) = (self.c, self.api);
        let kind = ["Real", "Integer", "Boolean", "String"][self.rng.below(4)];
        let vrs = self.pick_vrs(Some(kind));
        let valid = self.all_of_type(&vrs, kind);
        let n = vrs.len();
        let label = format!("fmi2Get{kind}({vrs:?})");
        let (s, reals) = match kind {
            "Real" => {
                let mut out = vec![0.0; n];
                let s = unsafe { (api.get_real)(c, vrs.as_ptr(), n, out.as_mut_ptr()) };
                (s, out)
            }
            "Integer" => {
                let mut out = vec![0; n];
                (unsafe { (api.get_integer)(c, vrs.as_ptr(), n, out.as_mut_ptr()) }, vec![])
            }
            "Boolean" => {
                let mut out = vec![0; n];
                (unsafe { (api.get_boolean)(c, vrs.as_ptr(), n, out.as_mut_ptr()) }, vec![])
            }
            _ => {
                let mut out: Vec<fmi2String> = vec![null(); n];
                let s = unsafe { (api.get_string)(c, vrs.as_ptr(), n, out.as_mut_ptr()) };
                if s <= 1 && out.iter().any(|p| p.is_null()) {
                    self.fail(format!("{label} returned a null string"));
                }
                (s, vec![])
            }
        };
        let state = self.state;
        let s = self.judge(Call::Get, &label, s, e0);
        if valid && allowed(Call::Get, state) && s > 1 {
            self.fail(format!("{label} of valid value references failed in {state:?}"));
        }
        if s <= 1 {
            if let Some((vr, x)) = vrs.iter().zip(&reals).find(|(_, x)| !x.is_finite()) {
                let name = self.info.variable(*vr).map_or("?", |v| v.name);
                self.fail(format!("{label}: {name} = {x} is not finite (in {state:?})"));
            }
        }
    }

    /// Variables the standard lets the master set in the current state (footnotes of the
    /// fmi2SetXXX row), of access type `t`.
    fn settable(&self, t: &str) -> Vec<&'static Variable> {
        self.info
            .variables
            .iter()
            .filter(|v| v.kind.access_type() == t && v.start.is_some())
            .filter(|v| match self.state {
                Instantiated => v.variability != Variability::Constant,
                Init => v.causality == Causality::Input || matches!(v.initial, None | Some(Initial::Exact)),
                Complete => {
                    v.causality == Causality::Input
                        || (v.causality == Causality::Parameter && v.variability == Variability::Tunable)
                }
                _ => false,
            })
            .collect()
    }

    fn set_values(&mut self, e0: u64) {
        let (c, api) = (self.c, self.api);
        let kind = ["Real", "Real", "Real", "Integer", "Boolean", "String"][self.rng.below(6)];
        // Polite calls (settable variables, values near their start) keep runs going long
        // enough to reach deep states; the others try anything.
        let polite = self.rng.chance(0.7);
        let candidates = self.settable(kind);
        let mut vrs = if polite && !candidates.is_empty() {
            (0..1 + self.rng.below(2)).map(|_| candidates[self.rng.below(candidates.len())].vr).collect()
        } else {
            self.pick_vrs(Some(kind))
        };
        if !polite && self.rng.chance(0.8) {
            vrs.retain(|vr| {
                self.info.variable(*vr).is_none_or(|v| matches!(v.causality, Causality::Parameter | Causality::Input))
            });
        }
        let n = vrs.len();
        let label;
        let s = match kind {
            "Real" => {
                let v: Vec<f64> = vrs
                    .iter()
                    .map(|vr| match (polite, self.info.variable(*vr).and_then(|v| v.start)) {
                        (true, Some(Start::Real(x))) if self.rng.chance(0.8) => {
                            x * (1.0 + 0.2 * (self.rng.unit() - 0.5)) + 0.01 * (self.rng.unit() - 0.5)
                        }
                        _ => self.rng.real(),
                    })
                    .collect();
                label = format!("fmi2SetReal({vrs:?}, {v:?})");
                unsafe { (api.set_real)(c, vrs.as_ptr(), n, v.as_ptr()) }
            }
            "Integer" => {
                let v: Vec<i32> = (0..n).map(|_| self.rng.integer()).collect();
                label = format!("fmi2SetInteger({vrs:?}, {v:?})");
                unsafe { (api.set_integer)(c, vrs.as_ptr(), n, v.as_ptr()) }
            }
            "Boolean" => {
                let v: Vec<i32> = (0..n).map(|_| [0, 1, 2, -1][self.rng.below(4)]).collect();
                label = format!("fmi2SetBoolean({vrs:?}, {v:?})");
                unsafe { (api.set_boolean)(c, vrs.as_ptr(), n, v.as_ptr()) }
            }
            _ => {
                let v: Vec<CString> = (0..n).map(|_| CString::new(self.rng.string()).unwrap()).collect();
                let p: Vec<fmi2String> = v.iter().map(|s| s.as_ptr()).collect();
                label = format!("fmi2SetString({vrs:?}, {} strings)", n);
                unsafe { (api.set_string)(c, vrs.as_ptr(), n, p.as_ptr()) }
            }
        };
        self.judge(Call::Set, &label, s, e0);
    }

    fn fmu_state(&mut self, e0: u64) {
        let (c, api) = (self.c, self.api);
        match self.rng.below(4) {
            0 if self.saved.len() < 4 => {
                let mut s: fmi2FMUstate = null_mut();
                let st = unsafe { (api.get_fmu_state)(c, &mut s) };
                let state = self.state;
                if self.judge(Call::FmuState, "fmi2GetFMUstate", st, e0) <= 1 {
                    self.saved.push((s, state, self.time));
                }
            }
            1 if !self.saved.is_empty() => {
                let (s, state, time) = self.saved[self.rng.below(self.saved.len())];
                let st = unsafe { (api.set_fmu_state)(c, s) };
                if self.judge(Call::FmuState, "fmi2SetFMUstate", st, e0) <= 1 {
                    self.state = state;
                    self.time = time;
                }
            }
            2 if !self.saved.is_empty() => {
                let i = self.rng.below(self.saved.len());
                let (mut s, _, _) = self.saved.remove(i);
                let st = unsafe { (api.free_fmu_state)(c, &mut s) };
                self.judge(Call::FmuState, "fmi2FreeFMUstate", st, e0);
            }
            _ if !self.saved.is_empty() => {
                // Serialize, maybe corrupt, deserialize.
                let (s, state, time) = self.saved[self.rng.below(self.saved.len())];
                let mut size = 0usize;
                let st = unsafe { (api.serialized_size)(c, s, &mut size) };
                if self.judge(Call::FmuState, "fmi2SerializedFMUstateSize", st, e0) > 1 {
                    return;
                }
                let mut buf = vec![0 as fmi2Byte; size];
                let e0 = self.errors_now();
                let st = unsafe { (api.serialize)(c, s, buf.as_mut_ptr(), size) };
                if self.judge(Call::FmuState, "fmi2SerializeFMUstate", st, e0) > 1 {
                    return;
                }
                let corrupt = self.rng.chance(0.5) && !buf.is_empty();
                if corrupt {
                    let i = self.rng.below(buf.len());
                    buf[i] ^= (1 + self.rng.below(255)) as fmi2Byte;
                }
                let mut out: fmi2FMUstate = null_mut();
                let e0 = self.errors_now();
                let st = unsafe { (api.deserialize)(c, buf.as_ptr(), buf.len(), &mut out) };
                let st = self.judge(Call::FmuState, "fmi2DeSerializeFMUstate", st, e0);
                if st <= 1 && self.saved.len() < 6 {
                    self.saved.push((out, state, time));
                } else if st <= 1 {
                    let e0 = self.errors_now();
                    let st = unsafe { (api.free_fmu_state)(c, &mut out) };
                    self.judge(Call::FmuState, "fmi2FreeFMUstate", st, e0);
                }
            }
            _ => {}
        }
    }

    fn do_step(&mut self, e0: u64) {
        let (c, api) = (self.c, self.api);
        let h = match self.rng.below(40) {
            0 => self.rng.real(),
            1 => [f64::MAX, 1e3, 1e6, 0.0, -1e-3][self.rng.below(5)],
            _ => self.rng.log_uniform(-6.0, self.max_h.log10()),
        };
        let t = if self.rng.chance(0.97) { self.time } else { self.rng.real() };
        let state = self.state;
        let s = unsafe { (api.do_step)(c, t, h, 1) };
        let s = self.judge(Call::DoStep, &format!("fmi2DoStep(t {t}, h {h})"), s, e0);
        if state != Complete {
            return;
        }
        match s {
            0 | 1 => {
                self.report.steps_ok += 1;
                self.time = t + h;
                let mut last = f64::NAN;
                let e0 = self.errors_now();
                let st = unsafe { (api.get_real_status)(c, fmi2StatusKind_fmi2LastSuccessfulTime, &mut last) };
                self.judge(Call::Status, "fmi2GetRealStatus", st, e0);
                if st == 0 && last != self.time {
                    self.fail(format!("after a complete step to {} s, fmi2LastSuccessfulTime = {last}", self.time));
                }
            }
            2 => {
                self.report.steps_discarded += 1;
                self.state = Failed;
                let mut last = f64::NAN;
                let e0 = self.errors_now();
                let st = unsafe { (api.get_real_status)(c, fmi2StatusKind_fmi2LastSuccessfulTime, &mut last) };
                self.judge(Call::Status, "fmi2GetRealStatus", st, e0);
                if st == 0 && !(last >= t && last <= t + h) {
                    self.fail(format!("after a discarded step [{t}, {}], fmi2LastSuccessfulTime = {last}", t + h));
                }
                self.time = last;
            }
            _ => self.report.steps_failed += 1,
        }
    }
}

/// Run `calls` random FMI calls on the FMU behind `api` from `seed`. Ordinary communication
/// steps stay below `max_h` seconds (absurd ones on top). Panics, with the seed and the last
/// calls, on the first breach of the oracle.
pub fn run(api: &Api, info: &'static ModelInfo, seed: u64, calls: u64, max_h: f64) -> Report {
    let mut f = Fuzz {
        api,
        info,
        guid: CString::new(fmi_export::description::guid(info)).unwrap(),
        rng: Rng::new(seed),
        cb: Box::new(callbacks()),
        c: null_mut(),
        name: String::new(),
        state: Instantiated,
        time: 0.0,
        saved: Vec::new(),
        max_h,
        report: Report::default(),
        trace: Vec::new(),
        seed,
    };
    f.instantiate();
    while f.report.calls < calls {
        // A fresh instance now and then, and more often once in the Error state.
        if f.rng.chance(if f.state == Error { 0.2 } else { 0.002 }) {
            f.free();
            f.instantiate();
        }
        // Drive towards stepping: most sequences initialise before they wander off.
        if f.state == Instantiated && f.rng.chance(0.3) {
            let e0 = f.errors_now();
            let s = unsafe { (api.enter_initialization_mode)(f.c) };
            if f.judge(Call::Enter, "fmi2EnterInitializationMode", s, e0) <= 1 {
                f.state = Init;
            }
        }
        f.one_call();
    }
    f.free();
    f.report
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
