//! A fuzzer of FMI 2.0 FMUs (Co-Simulation and Model Exchange instances) on their C functions:
//! random call sequences with random (valid, invalid and absurd) arguments, judged against the
//! standard's state machines.
//! Shared by the FMU crates' `tests/fuzz.rs` (`#[path]`-included), which link the FMU's rlib
//! and hand its exported `extern "C"` functions over in an [`Api`].
//!
//! The oracle, written from the standard's tables (FMI 2.0, section 4.2.4 for Co-Simulation,
//! 3.2.3 for Model Exchange) independently of the export layer's own tables:
//! * a function called in a state where the standard does not allow it returns fmi2Error;
//! * a call returns fmi2OK, fmi2Warning, fmi2Discard or fmi2Error, never fmi2Fatal or a
//!   value outside the enumeration; fmi2Error puts the instance in the Error state, from which
//!   only the functions allowed there succeed;
//! * the state follows the transitions (enter/exit initialisation, step complete or failed,
//!   Event Mode and Continuous-Time Mode, terminated, reset, the state saved in an FMU state);
//! * a function of the other interface (fmi2DoStep on a Model Exchange instance, fmi2SetTime
//!   on a Co-Simulation one) returns fmi2Error;
//! * fmi2GetXXX of valid, correctly typed value references in an allowed state succeeds, and
//!   every Real it returns is finite;
//! * after fmi2DoStep with fmi2OK/fmi2Warning the time has advanced by h, after fmi2Discard
//!   fmi2LastSuccessfulTime lies within the step;
//! * fmi2GetDerivatives, fmi2GetEventIndicators, fmi2GetContinuousStates and
//!   fmi2GetNominalsOfContinuousStates with the declared array size succeed where allowed and
//!   return finite numbers (nominals > 0); with another size they fail; fmi2NewDiscreteStates
//!   returns C booleans and a finite next event time not before the current time;
//! * every fmi2Error is explained by an error message to the logger, and no call reports a
//!   panic caught at the boundary.
//!
//! One cell of the Model Exchange table is read both ways: fmi2GetDerivatives in
//! Initialization Mode (the standard's table leaves it open, the Reference FMUs refuse it,
//! this FMU answers it), so the oracle accepts either answer there.
//!
//! The random numbers and arguments, the rules every call's status is judged by, the judging
//! of the array getters, the variables a master may set and the drive of a run (with its
//! integrator steps and event iterations) are `fuzz_common.rs`'s, shared with the FMI 3.0
//! fuzzer.
#![allow(dead_code, non_upper_case_globals)]

use fmi_export::binding::*;
use fmi_export::variables::{Causality, ModelInfo, Variable};
use std::collections::BTreeMap;
use std::ffi::{CStr, CString};
use std::ptr::{null, null_mut};
use std::sync::{Mutex, Once};

#[path = "fuzz_common.rs"]
mod common;
pub use common::{settings, Rng};
use common::{
    Array, ArrayGetter, ArrayOutcome, ArrayRead, ErrorLog, Ledger, Master, SetPhase, TimeEvents, Trajectory, Version,
};

/// FMI 2.0's statuses for the oracle's shared part.
pub struct Fmi2;

impl Version for Fmi2 {
    type Status = fmi2Status;
    const WARNING: fmi2Status = fmi2Status_fmi2Warning;
    const ERROR: fmi2Status = fmi2Status_fmi2Error;
    const PREFIX: &'static str = "fmi2";
}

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
    pub set_time: unsafe extern "C" fn(fmi2Component, f64) -> fmi2Status,
    pub set_continuous_states: unsafe extern "C" fn(fmi2Component, *const f64, usize) -> fmi2Status,
    pub enter_event_mode: unsafe extern "C" fn(fmi2Component) -> fmi2Status,
    pub new_discrete_states: unsafe extern "C" fn(fmi2Component, *mut fmi2EventInfo) -> fmi2Status,
    pub enter_continuous_time_mode: unsafe extern "C" fn(fmi2Component) -> fmi2Status,
    pub completed_integrator_step:
        unsafe extern "C" fn(fmi2Component, fmi2Boolean, *mut fmi2Boolean, *mut fmi2Boolean) -> fmi2Status,
    pub get_derivatives: unsafe extern "C" fn(fmi2Component, *mut f64, usize) -> fmi2Status,
    pub get_event_indicators: unsafe extern "C" fn(fmi2Component, *mut f64, usize) -> fmi2Status,
    pub get_continuous_states: unsafe extern "C" fn(fmi2Component, *mut f64, usize) -> fmi2Status,
    pub get_nominals: unsafe extern "C" fn(fmi2Component, *mut f64, usize) -> fmi2Status,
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
            set_time: c::fmi2SetTime,
            set_continuous_states: c::fmi2SetContinuousStates,
            enter_event_mode: c::fmi2EnterEventMode,
            new_discrete_states: c::fmi2NewDiscreteStates,
            enter_continuous_time_mode: c::fmi2EnterContinuousTimeMode,
            completed_integrator_step: c::fmi2CompletedIntegratorStep,
            get_derivatives: c::fmi2GetDerivatives,
            get_event_indicators: c::fmi2GetEventIndicators,
            get_continuous_states: c::fmi2GetContinuousStates,
            get_nominals: c::fmi2GetNominalsOfContinuousStates,
        }
    }};
}

// ------------------------------------------------------------------------------------------
// Log capture (through fmi-sys's C helper and the `log` crate, as in fmi-export's tests)
// ------------------------------------------------------------------------------------------

struct Capture;
static CAPTURE: Capture = Capture;
/// The error messages by instance name.
static COUNTS: Mutex<BTreeMap<String, ErrorLog>> = Mutex::new(BTreeMap::new());

impl log::Log for Capture {
    fn enabled(&self, _: &log::Metadata) -> bool {
        true
    }
    fn log(&self, r: &log::Record) {
        if r.level() != log::Level::Error {
            return;
        }
        let mut c = COUNTS.lock().unwrap_or_else(|e| e.into_inner());
        c.entry(r.target().to_string()).or_default().record(r.args().to_string());
    }
    fn flush(&self) {}
}

fn error_log(name: &str) -> ErrorLog {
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
    /// Co-Simulation: stepComplete, stepFailed.
    Complete,
    Failed,
    /// Model Exchange: Event Mode, Continuous-Time Mode.
    Event,
    ContinuousTime,
    Terminated,
    Error,
}
use St::*;

/// The standard's tables (CS: section 4.2.4, ME: section 3.2.3): may a function of this kind be
/// called in `s` on an instance of the interface `me` says? `None`: the table leaves it open.
fn allowed(call: Call, s: St, me: bool) -> Option<bool> {
    Some(match call {
        Call::SetDebugLogging | Call::Reset | Call::FmuState => true,
        Call::Setup | Call::Enter => s == Instantiated,
        Call::Exit => s == Init,
        Call::Terminate if me => matches!(s, Event | ContinuousTime),
        Call::Terminate => matches!(s, Complete | Failed),
        Call::Get => s != Instantiated,
        // Between events only continuous Real inputs (footnote of fmi2SetReal).
        Call::SetReal => matches!(s, Instantiated | Init | Complete | Event | ContinuousTime),
        Call::Set => matches!(s, Instantiated | Init | Complete | Event),
        Call::DoStep => !me && s == Complete,
        Call::CancelStep => false,
        Call::Status => !me && matches!(s, Complete | Failed | Terminated),
        Call::SetTime => me && matches!(s, Event | ContinuousTime),
        Call::SetStates | Call::Completed => me && s == ContinuousTime,
        Call::EnterEvent => me && matches!(s, Event | ContinuousTime),
        Call::NewDiscrete | Call::EnterCt => me && s == Event,
        Call::GetDerivatives if me && s == Init => return None,
        Call::GetDerivatives => me && matches!(s, Event | ContinuousTime | Terminated | Error),
        Call::GetIndicators | Call::GetStates => me && matches!(s, Init | Event | ContinuousTime | Terminated | Error),
        Call::GetNominals => me && matches!(s, Instantiated | Event | ContinuousTime | Terminated | Error),
    })
}

/// The kind of call `one_call` makes for its random number `r` (0..140).
fn kind_of(r: usize) -> Call {
    match r {
        0..=2 => Call::SetDebugLogging,
        3..=4 => Call::Setup,
        5..=7 => Call::Enter,
        8..=11 => Call::Exit,
        12 => Call::Terminate,
        13 => Call::Reset,
        14..=21 => Call::Get,
        22..=28 => Call::Set,
        29..=41 => Call::SetReal,
        42..=47 => Call::FmuState,
        48..=49 => Call::CancelStep,
        50..=52 => Call::Status,
        53..=99 => Call::DoStep,
        100..=107 => Call::SetTime,
        108..=113 => Call::SetStates,
        114..=116 => Call::EnterEvent,
        117..=120 => Call::NewDiscrete,
        121..=123 => Call::EnterCt,
        124..=127 => Call::Completed,
        128..=131 => Call::GetDerivatives,
        132..=135 => Call::GetIndicators,
        136..=137 => Call::GetStates,
        _ => Call::GetNominals,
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
    SetReal,
    DoStep,
    CancelStep,
    Status,
    SetTime,
    SetStates,
    EnterEvent,
    NewDiscrete,
    EnterCt,
    Completed,
    GetDerivatives,
    GetIndicators,
    GetStates,
    GetNominals,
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
    /// Model Exchange: event iterations (fmi2NewDiscreteStates OK), of them with changed
    /// states, announced time events, entries into Continuous-Time Mode, completed integrator
    /// steps, derivative evaluations, and sign changes of an event indicator seen between
    /// two evaluations in Continuous-Time Mode (a state event the master then handles).
    pub event_iterations: u64,
    pub events_with_new_states: u64,
    pub time_events: u64,
    pub continuous_time_entered: u64,
    pub integrator_steps: u64,
    pub derivatives_ok: u64,
    pub state_events: u64,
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
    ledger: Ledger<Fmi2>,
    /// Model Exchange instances (else Co-Simulation).
    me: bool,
    /// The states, derivatives (for the explicit Euler steps of the integrator step,
    /// `fuzz_common.rs`) and event indicators last read.
    seen: Trajectory,
    /// Within an integrator step or event iteration: declared array sizes and valid pointers
    /// only.
    careful: bool,
    events: TimeEvents,
}

impl<'a> Fuzz<'a> {
    fn fail(&self, what: String) -> ! {
        self.ledger.fail(what)
    }

    /// Judge the status of a call of kind `call` (the shared rules, [`Ledger::judge`]).
    fn judge(&mut self, call: Call, label: &str, status: fmi2Status, errors_before: u64) -> fmi2Status {
        let allowed = allowed(call, self.state, self.me);
        if self.ledger.judge(label, self.state, status, allowed, &error_log(&self.name), errors_before) {
            self.state = Error;
        }
        status
    }

    fn errors_now(&self) -> u64 {
        error_log(&self.name).errors
    }

    fn enter_event_mode(&mut self) {
        let e0 = self.errors_now();
        let s = unsafe { (self.api.enter_event_mode)(self.c) };
        if self.judge(Call::EnterEvent, "fmi2EnterEventMode", s, e0) <= 1 {
            self.state = Event;
        }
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
        let (state, me) = (self.state, self.me);
        let call = self.rng.call(140, kind_of, |call| allowed(call, state, me) == Some(true));
        match call {
            Call::SetDebugLogging => {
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
            Call::Setup => {
                let start = if self.rng.chance(0.9) { 0.0 } else { self.rng.real() };
                let (td, tol) = (self.rng.chance(0.5) as fmi2Boolean, self.rng.real());
                let (sd, stop) = (self.rng.chance(0.3) as fmi2Boolean, start + self.rng.log_uniform(-3.0, 3.0));
                let s = unsafe { (api.setup_experiment)(c, td, tol, start, sd, stop) };
                if self.judge(Call::Setup, &format!("fmi2SetupExperiment(start {start})"), s, e0) <= 1 {
                    self.time = start;
                }
            }
            Call::Enter => self.enter_initialization_mode(),
            Call::Exit => {
                let s = unsafe { (api.exit_initialization_mode)(c) };
                if self.judge(Call::Exit, "fmi2ExitInitializationMode", s, e0) <= 1 {
                    self.state = if self.me { Event } else { Complete };
                }
            }
            Call::Terminate => {
                let s = unsafe { (api.terminate)(c) };
                if self.judge(Call::Terminate, "fmi2Terminate", s, e0) <= 1 {
                    self.state = Terminated;
                }
            }
            Call::Reset => {
                let s = unsafe { (api.reset)(c) };
                if self.judge(Call::Reset, "fmi2Reset", s, e0) <= 1 {
                    self.state = Instantiated;
                    self.time = 0.0;
                    self.events = TimeEvents::default();
                }
            }
            Call::Get => self.get_values(e0),
            Call::Set => self.set_values(e0, false),
            Call::SetReal => self.set_values(e0, true),
            Call::FmuState => self.fmu_state(e0),
            Call::CancelStep => {
                let s = unsafe { (api.cancel_step)(c) };
                self.judge(Call::CancelStep, "fmi2CancelStep", s, e0);
            }
            Call::Status => {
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
            Call::DoStep => self.do_step(e0),
            _ => self.model_exchange_call(call, e0),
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
        // Model Exchange outputs follow what the master set and may be beyond what the
        // model represents: refused then, saying so.
        let beyond = self.me && kind == "Real" && error_log(&self.name).not_finite();
        if valid && allowed(Call::Get, state, self.me) == Some(true) && s > 1 && !beyond {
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
        let phase = match self.state {
            Instantiated => SetPhase::Instantiated,
            Init => SetPhase::Initialization,
            Complete | Event => SetPhase::BetweenSteps,
            ContinuousTime => SetPhase::ContinuousTime,
            _ => SetPhase::Nowhere,
        };
        common::settable(self.info, |v| v.kind.access_type() == t, phase)
    }

    fn set_values(&mut self, e0: u64, real: bool) {
        let (c, api) = (self.c, self.api);
        let kind = if real { "Real" } else { ["Integer", "Boolean", "String"][self.rng.below(3)] };
        let call = if real { Call::SetReal } else { Call::Set };
        // Polite calls (settable variables, values near their start) keep runs going long
        // enough to reach deep states; the others try anything.
        let polite = self.rng.chance(0.7);
        let candidates = self.settable(kind);
        let mut vrs =
            if polite && !candidates.is_empty() { self.rng.one_or_two(&candidates) } else { self.pick_vrs(Some(kind)) };
        if !polite && self.rng.chance(0.8) {
            vrs.retain(|vr| {
                self.info.variable(*vr).is_none_or(|v| matches!(v.causality, Causality::Parameter | Causality::Input))
            });
        }
        let n = vrs.len();
        let label;
        let s = match kind {
            "Real" => {
                let v = self.rng.reals_for(self.info, &vrs, polite);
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
        self.judge(call, &label, s, e0);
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
                    // The announcement that belongs to the restored state is not kept here.
                    self.events = TimeEvents { next: None, skipped: true };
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

    /// The declared `n` within an integrator step, else as [`Rng::array_len`] picks it.
    fn array_len(&mut self, n: usize) -> usize {
        if self.careful {
            n
        } else {
            self.rng.array_len(n)
        }
    }

    fn model_exchange_call(&mut self, call: Call, e0: u64) {
        let (c, api) = (self.c, self.api);
        let nx = self.info.continuous_states().len();
        let nz = self.info.model_exchange.map_or(0, |m| m.event_indicators);
        let state = self.state;
        // What the table says about this call here (None: open), before the call changes it.
        let allowed_here = allowed(call, state, self.me);
        match call {
            Call::SetTime => {
                let t = self.rng.time_after(self.time);
                let s = unsafe { (api.set_time)(c, t) };
                if self.judge(call, &format!("fmi2SetTime({t})"), s, e0) <= 1 {
                    self.time = t;
                    self.events.time_set(t);
                } else if allowed_here == Some(true) && t.is_finite() {
                    self.fail(format!("fmi2SetTime({t}) of a finite time failed in {state:?}"));
                }
            }
            Call::SetStates => {
                // An explicit Euler step from the last states read (time and states together,
                // as an integrator sets them), or anything.
                let polite = self.seen.x.len() == nx && (self.careful || self.rng.chance(0.8));
                let (x, h) = if polite {
                    let h = self.events.step_from(self.time, self.rng.log_uniform(-5.0, -2.0));
                    let x: Vec<f64> = if self.seen.dx.len() == nx {
                        self.seen.x.iter().zip(&self.seen.dx).map(|(x, dx)| x + h * dx).collect()
                    } else {
                        self.seen.x.iter().map(|x| x * (1.0 + 1e-4 * (self.rng.unit() - 0.5))).collect()
                    };
                    (x, h)
                } else {
                    let n = self.array_len(nx);
                    ((0..n).map(|_| self.rng.real()).collect(), 0.0)
                };
                if polite {
                    let t = self.time + h;
                    let e0 = self.errors_now();
                    let s = unsafe { (api.set_time)(c, t) };
                    if self.judge(Call::SetTime, &format!("fmi2SetTime({t})"), s, e0) > 1 {
                        return;
                    }
                    self.time = t;
                    self.events.time_set(t);
                }
                let e0 = if polite { self.errors_now() } else { e0 };
                let ptr = if !self.careful && self.rng.chance(0.02) { null() } else { x.as_ptr() };
                let s = unsafe { (api.set_continuous_states)(c, ptr, x.len()) };
                let label = format!("fmi2SetContinuousStates({x:?})");
                let s = self.judge(call, &label, s, e0);
                let valid = x.len() == nx && (!ptr.is_null() || nx == 0) && x.iter().all(|v| v.is_finite());
                if s <= 1 {
                    if !valid {
                        self.fail(format!(
                            "{label} with a wrong size, a null pointer or a non-finite value returned {s}"
                        ));
                    }
                    self.seen.x = x;
                } else if valid && polite && allowed_here == Some(true) {
                    self.fail(format!("{label} of finite states near the last ones failed in {state:?}"));
                }
            }
            Call::EnterEvent => {
                let s = unsafe { (api.enter_event_mode)(c) };
                if self.judge(call, "fmi2EnterEventMode", s, e0) <= 1 {
                    self.state = Event;
                }
            }
            Call::NewDiscrete => {
                let mut info = fmi2EventInfo {
                    newDiscreteStatesNeeded: 7,
                    terminateSimulation: 7,
                    nominalsOfContinuousStatesChanged: 7,
                    valuesOfContinuousStatesChanged: 7,
                    nextEventTimeDefined: 7,
                    nextEventTime: f64::NAN,
                };
                let ptr =
                    if !self.careful && self.rng.chance(0.02) { null_mut() } else { &mut info as *mut fmi2EventInfo };
                let s = unsafe { (api.new_discrete_states)(c, ptr) };
                let label = format!("fmi2NewDiscreteStates(t {})", self.time);
                if self.judge(call, &label, s, e0) <= 1 {
                    if ptr.is_null() {
                        self.fail(format!("{label} with a null fmi2EventInfo* returned {s}"));
                    }
                    let flags = [
                        info.newDiscreteStatesNeeded,
                        info.terminateSimulation,
                        info.nominalsOfContinuousStatesChanged,
                        info.valuesOfContinuousStatesChanged,
                        info.nextEventTimeDefined,
                    ];
                    if flags.iter().any(|b| *b != 0 && *b != 1) {
                        self.fail(format!(
                            "{label}: an fmi2EventInfo flag is neither fmi2True nor fmi2False: {flags:?}"
                        ));
                    }
                    let defined = info.nextEventTimeDefined == 1;
                    if let Err(breach) = self.events.announced(defined, info.nextEventTime, self.time) {
                        self.fail(format!("{label}: {breach}"));
                    }
                    self.report.event_iterations += 1;
                    self.report.events_with_new_states += (info.valuesOfContinuousStatesChanged == 1) as u64;
                    self.report.time_events += defined as u64;
                    // New states: the integrator restarts from the FMU's values.
                    self.seen.x.clear();
                }
            }
            Call::EnterCt => {
                let s = unsafe { (api.enter_continuous_time_mode)(c) };
                if self.judge(call, "fmi2EnterContinuousTimeMode", s, e0) <= 1 {
                    self.state = ContinuousTime;
                    self.report.continuous_time_entered += 1;
                    self.seen.z.clear();
                }
            }
            Call::Completed => {
                let (mut enter, mut terminate) = (7, 7);
                let null_arg = !self.careful && self.rng.chance(0.02);
                let p = if null_arg { null_mut() } else { &mut enter as *mut fmi2Boolean };
                let s = unsafe { (api.completed_integrator_step)(c, 1, p, &mut terminate) };
                if self.judge(call, "fmi2CompletedIntegratorStep", s, e0) <= 1 {
                    if null_arg {
                        self.fail(format!("fmi2CompletedIntegratorStep with a null enterEventMode returned {s}"));
                    }
                    if ![0, 1].contains(&enter) || ![0, 1].contains(&terminate) {
                        self.fail(format!(
                            "fmi2CompletedIntegratorStep: enterEventMode {enter}, terminateSimulation {terminate}"
                        ));
                    }
                    self.report.integrator_steps += 1;
                    // At the announced time event a master enters Event Mode.
                    if enter == 1 || (self.careful && self.events.due(self.time)) {
                        self.enter_event_mode();
                    }
                }
            }
            _ => self.model_exchange_array(call, nx, nz, e0),
        }
    }

    /// fmi2GetDerivatives, fmi2GetEventIndicators, fmi2GetContinuousStates,
    /// fmi2GetNominalsOfContinuousStates with a random array length.
    fn model_exchange_array(&mut self, call: Call, nx: usize, nz: usize, e0: u64) {
        let (c, api) = (self.c, self.api);
        let state = self.state;
        let (name, array, declared, get) = match call {
            Call::GetDerivatives => ("fmi2GetDerivatives", Array::Derivatives, nx, api.get_derivatives),
            Call::GetIndicators => ("fmi2GetEventIndicators", Array::EventIndicators, nz, api.get_event_indicators),
            Call::GetStates => ("fmi2GetContinuousStates", Array::ContinuousStates, nx, api.get_continuous_states),
            _ => ("fmi2GetNominalsOfContinuousStates", Array::Nominals, nx, api.get_nominals),
        };
        let getter = ArrayGetter { name, array, declared, get };
        let read = unsafe { ArrayRead::call(&mut self.rng, self.careful, c, getter, self.time) };
        self.judge(call, &read.label, read.status, e0);
        let required = allowed(call, state, self.me) == Some(true) && state != Error;
        let name = &self.name;
        let not_finite = || error_log(name).not_finite();
        match self.seen.judge_array::<Fmi2>(
            read,
            state,
            matches!(state, Event | ContinuousTime),
            state == ContinuousTime,
            required,
            not_finite,
        ) {
            Err(breach) => self.fail(breach),
            Ok(ArrayOutcome::Derivatives) => self.report.derivatives_ok += 1,
            Ok(ArrayOutcome::StateEvent) => {
                // A state event: handle it as a master does, in Event Mode.
                self.report.state_events += 1;
                self.enter_event_mode();
            }
            Ok(ArrayOutcome::Nothing) => {}
        }
    }

    fn do_step(&mut self, e0: u64) {
        let (c, api) = (self.c, self.api);
        let (t, h) = self.rng.communication_step(self.time, self.max_h);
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

impl Master for Fuzz<'_> {
    type State = St;
    type Call = Call;
    const INSTANTIATED: St = Instantiated;
    const EVENT: St = Event;
    const CONTINUOUS_TIME: St = ContinuousTime;
    const ERROR: St = Error;
    const GET_STATES: Call = Call::GetStates;
    const INTEGRATOR_STEP: [Call; 4] = [Call::GetDerivatives, Call::SetStates, Call::GetIndicators, Call::Completed];
    const EVENT_ITERATION: [Call; 2] = [Call::NewDiscrete, Call::EnterCt];

    fn state(&self) -> St {
        self.state
    }
    fn model_exchange(&self) -> bool {
        self.me
    }
    fn rng(&mut self) -> &mut Rng {
        &mut self.rng
    }
    fn calls_made(&self) -> u64 {
        self.ledger.calls
    }
    fn states_known(&self) -> bool {
        self.seen.x.len() == self.info.continuous_states().len()
    }
    fn set_careful(&mut self, careful: bool) {
        self.careful = careful;
    }
    fn instantiate(&mut self) {
        self.report.instances += 1;
        self.name = format!("fuzz-{}-{}", self.ledger.seed, self.report.instances);
        let n = CString::new(self.name.clone()).unwrap();
        let logging = self.rng.chance(0.5) as fmi2Boolean;
        let c = unsafe {
            (self.api.instantiate)(
                n.as_ptr(),
                if self.me { fmi2Type_fmi2ModelExchange } else { fmi2Type_fmi2CoSimulation },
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
        self.seen.clear();
        self.events = TimeEvents::default();
    }
    fn free(&mut self) {
        let saved = std::mem::take(&mut self.saved);
        unsafe { common::free_instance(self.c, saved, self.api.free_fmu_state, self.api.free_instance) };
        self.c = null_mut();
    }
    fn enter_initialization_mode(&mut self) {
        let e0 = self.errors_now();
        let s = unsafe { (self.api.enter_initialization_mode)(self.c) };
        if self.judge(Call::Enter, "fmi2EnterInitializationMode", s, e0) <= 1 {
            self.state = Init;
        }
    }
    fn random_call(&mut self) {
        self.one_call()
    }
    fn master_call(&mut self, call: Call) {
        let e0 = self.errors_now();
        self.model_exchange_call(call, e0);
    }
}

/// Run `calls` random FMI calls on Co-Simulation instances of the FMU behind `api` from `seed`.
/// Ordinary communication steps stay below `max_h` seconds (absurd ones on top). Panics, with
/// the seed and the last calls, on the first breach of the oracle.
pub fn run(api: &Api, info: &'static ModelInfo, seed: u64, calls: u64, max_h: f64) -> Report {
    run_on(api, info, seed, calls, max_h, false)
}

/// The same on Model Exchange instances.
pub fn run_model_exchange(api: &Api, info: &'static ModelInfo, seed: u64, calls: u64) -> Report {
    run_on(api, info, seed, calls, 10.0, true)
}

fn run_on(api: &Api, info: &'static ModelInfo, seed: u64, calls: u64, max_h: f64, me: bool) -> Report {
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
        ledger: Ledger::new("fuzz", seed),
        me,
        seen: Trajectory::default(),
        careful: false,
        events: TimeEvents::default(),
    };
    common::drive(&mut f, calls);
    f.report.calls = f.ledger.calls;
    f.report.errors = f.ledger.errors;
    f.report.by_function = std::mem::take(&mut f.ledger.by_function);
    f.report
}
