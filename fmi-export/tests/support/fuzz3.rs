//! A fuzzer of FMI 3.0 FMUs (Co-Simulation and Model Exchange instances) on their C functions:
//! random call sequences with random (valid, invalid and absurd) arguments, judged against the
//! standard's state machines. The sibling of the FMI 2.0 fuzzer (`fuzz.rs`), with which it
//! shares the random numbers and arguments, the rules every call's status is judged by, the
//! judging of the array getters, the variables a master may set and the drive of a run with its
//! integrator steps and event iterations (`fuzz_common.rs`); included by the FMI 3.0 FMU crates'
//! `tests/fuzz.rs`, which hand their exported functions over in an [`Api`].
//!
//! The oracle, written from the FMI 3.0 standard (section 2.3 common states, 3.x Model
//! Exchange, 4.x Co-Simulation; this FMU declares hasEventMode="false" for CS, so a CS instance
//! goes from Initialization Mode to Step Mode and refuses fmi3EnterEventMode):
//! * a function the table does not allow in the current state, or one of the other interface,
//!   returns fmi3Error (section 2.2.3: "When detecting ... a function call not allowed in the
//!   current state according to the respective state machine, the FMU must return fmi3Error");
//! * a call returns fmi3OK, fmi3Warning, fmi3Discard or fmi3Error, never fmi3Fatal; fmi3Error
//!   puts the instance in an error state, left by fmi3Reset, fmi3SetFMUState or a new instance;
//! * the state follows the transitions (initialisation, Event, Continuous-Time and Step Mode,
//!   terminated, reset, the state saved in an FMU state);
//! * the typed getters of valid value references (with nValues equal to their number) succeed
//!   where allowed and every Float64 they return is finite; so do fmi3GetContinuousStates,
//!   fmi3GetEventIndicators, fmi3GetNominalsOfContinuousStates (nominals > 0) with the
//!   declared size; a wrong size fails; fmi3GetNumberOf* give the declared numbers;
//! * fmi3DoStep with fmi3OK ends at t + h with lastSuccessfulTime = t + h; with fmi3Discard
//!   lastSuccessfulTime lies within the step; fmi3UpdateDiscreteStates gives a finite next
//!   event time not before the current time (unless the master set a time beyond the last one);
//! * every fmi3Error comes with an error message to the logger, and no call reports a panic
//!   caught at the boundary.
//!
//! Cells the standard leaves open, where either answer is accepted: calls in the error state
//! other than fmi3Reset, fmi3SetFMUState, fmi3FreeInstance and fmi3SetDebugLogging;
//! fmi3DoStep after a discarded step (fmi3Discard leaves the FMU "in the same state as
//! before"; this FMU keeps FMI 2.0's stepFailed and refuses it); fmi3EnterEventMode,
//! fmi3SetTime and fmi3SetContinuousStates in Event Mode; fmi3Terminate in Initialization Mode;
//! the derivatives, event indicators and nominals in Instantiated and Initialization Mode.
//! A setter of another type than Float64 with no value reference in Continuous-Time Mode is
//! accepted too: FMI 3.0 allows the setters there for continuous inputs, per variable (FMI 2.0
//! has no fmi2SetInteger, fmi2SetBoolean or fmi2SetString in that state at all).
#![allow(dead_code, non_upper_case_globals)]

#[path = "fuzz_common.rs"]
mod common;
pub use common::{settings, Rng};
use common::{
    Array, ArrayGetter, ArrayOutcome, ArrayRead, ErrorLog, Ledger, Master, SetPhase, TimeEvents, Trajectory, Version,
};

use fmi_export::fmi3::binding::*;
use fmi_export::variables::{ModelInfo, Variable};
use std::collections::BTreeMap;
use std::ffi::{CStr, CString};
use std::ptr::{null, null_mut};
use std::sync::Mutex;

type Get<T> = unsafe extern "C" fn(fmi3Instance, *const u32, usize, *mut T, usize) -> fmi3Status;
type Set<T> = unsafe extern "C" fn(fmi3Instance, *const u32, usize, *const T, usize) -> fmi3Status;
type GetArray = unsafe extern "C" fn(fmi3Instance, *mut f64, usize) -> fmi3Status;

/// The exported FMI 3.0 C functions of one FMU.
pub struct Api {
    pub instantiate_model_exchange: unsafe extern "C" fn(
        fmi3String,
        fmi3String,
        fmi3String,
        fmi3Boolean,
        fmi3Boolean,
        fmi3InstanceEnvironment,
        fmi3LogMessageCallback,
    ) -> fmi3Instance,
    pub instantiate_co_simulation: unsafe extern "C" fn(
        fmi3String,
        fmi3String,
        fmi3String,
        fmi3Boolean,
        fmi3Boolean,
        fmi3Boolean,
        fmi3Boolean,
        *const u32,
        usize,
        fmi3InstanceEnvironment,
        fmi3LogMessageCallback,
        fmi3IntermediateUpdateCallback,
    ) -> fmi3Instance,
    pub free_instance: unsafe extern "C" fn(fmi3Instance),
    pub set_debug_logging: unsafe extern "C" fn(fmi3Instance, fmi3Boolean, usize, *const fmi3String) -> fmi3Status,
    pub enter_initialization_mode:
        unsafe extern "C" fn(fmi3Instance, fmi3Boolean, f64, f64, fmi3Boolean, f64) -> fmi3Status,
    pub exit_initialization_mode: unsafe extern "C" fn(fmi3Instance) -> fmi3Status,
    pub enter_event_mode: unsafe extern "C" fn(fmi3Instance) -> fmi3Status,
    pub terminate: unsafe extern "C" fn(fmi3Instance) -> fmi3Status,
    pub reset: unsafe extern "C" fn(fmi3Instance) -> fmi3Status,
    pub get_float64: Get<f64>,
    pub get_int32: Get<i32>,
    pub get_int64: Get<i64>,
    pub get_boolean: Get<bool>,
    pub get_string: Get<fmi3String>,
    pub set_float64: Set<f64>,
    pub set_int32: Set<i32>,
    pub set_int64: Set<i64>,
    pub set_boolean: Set<bool>,
    pub set_string: Set<fmi3String>,
    pub get_fmu_state: unsafe extern "C" fn(fmi3Instance, *mut fmi3FMUState) -> fmi3Status,
    pub set_fmu_state: unsafe extern "C" fn(fmi3Instance, fmi3FMUState) -> fmi3Status,
    pub free_fmu_state: unsafe extern "C" fn(fmi3Instance, *mut fmi3FMUState) -> fmi3Status,
    pub serialized_size: unsafe extern "C" fn(fmi3Instance, fmi3FMUState, *mut usize) -> fmi3Status,
    pub serialize: unsafe extern "C" fn(fmi3Instance, fmi3FMUState, *mut u8, usize) -> fmi3Status,
    pub deserialize: unsafe extern "C" fn(fmi3Instance, *const u8, usize, *mut fmi3FMUState) -> fmi3Status,
    pub do_step: unsafe extern "C" fn(
        fmi3Instance,
        f64,
        f64,
        fmi3Boolean,
        *mut fmi3Boolean,
        *mut fmi3Boolean,
        *mut fmi3Boolean,
        *mut f64,
    ) -> fmi3Status,
    pub update_discrete_states: unsafe extern "C" fn(
        fmi3Instance,
        *mut fmi3Boolean,
        *mut fmi3Boolean,
        *mut fmi3Boolean,
        *mut fmi3Boolean,
        *mut fmi3Boolean,
        *mut f64,
    ) -> fmi3Status,
    pub enter_continuous_time_mode: unsafe extern "C" fn(fmi3Instance) -> fmi3Status,
    pub completed_integrator_step:
        unsafe extern "C" fn(fmi3Instance, fmi3Boolean, *mut fmi3Boolean, *mut fmi3Boolean) -> fmi3Status,
    pub set_time: unsafe extern "C" fn(fmi3Instance, f64) -> fmi3Status,
    pub set_continuous_states: unsafe extern "C" fn(fmi3Instance, *const f64, usize) -> fmi3Status,
    pub get_derivatives: GetArray,
    pub get_event_indicators: GetArray,
    pub get_continuous_states: GetArray,
    pub get_nominals: GetArray,
    pub get_number_of_event_indicators: unsafe extern "C" fn(fmi3Instance, *mut usize) -> fmi3Status,
    pub get_number_of_continuous_states: unsafe extern "C" fn(fmi3Instance, *mut usize) -> fmi3Status,
}

/// An [`Api`] from the `c_abi` module `export_fmi3!` generates.
#[macro_export]
macro_rules! fmi3_api {
    ($m:path) => {{
        use $m as c;
        $crate::fuzz3::Api {
            instantiate_model_exchange: c::fmi3InstantiateModelExchange,
            instantiate_co_simulation: c::fmi3InstantiateCoSimulation,
            free_instance: c::fmi3FreeInstance,
            set_debug_logging: c::fmi3SetDebugLogging,
            enter_initialization_mode: c::fmi3EnterInitializationMode,
            exit_initialization_mode: c::fmi3ExitInitializationMode,
            enter_event_mode: c::fmi3EnterEventMode,
            terminate: c::fmi3Terminate,
            reset: c::fmi3Reset,
            get_float64: c::fmi3GetFloat64,
            get_int32: c::fmi3GetInt32,
            get_int64: c::fmi3GetInt64,
            get_boolean: c::fmi3GetBoolean,
            get_string: c::fmi3GetString,
            set_float64: c::fmi3SetFloat64,
            set_int32: c::fmi3SetInt32,
            set_int64: c::fmi3SetInt64,
            set_boolean: c::fmi3SetBoolean,
            set_string: c::fmi3SetString,
            get_fmu_state: c::fmi3GetFMUState,
            set_fmu_state: c::fmi3SetFMUState,
            free_fmu_state: c::fmi3FreeFMUState,
            serialized_size: c::fmi3SerializedFMUStateSize,
            serialize: c::fmi3SerializeFMUState,
            deserialize: c::fmi3DeserializeFMUState,
            do_step: c::fmi3DoStep,
            update_discrete_states: c::fmi3UpdateDiscreteStates,
            enter_continuous_time_mode: c::fmi3EnterContinuousTimeMode,
            completed_integrator_step: c::fmi3CompletedIntegratorStep,
            set_time: c::fmi3SetTime,
            set_continuous_states: c::fmi3SetContinuousStates,
            get_derivatives: c::fmi3GetContinuousStateDerivatives,
            get_event_indicators: c::fmi3GetEventIndicators,
            get_continuous_states: c::fmi3GetContinuousStates,
            get_nominals: c::fmi3GetNominalsOfContinuousStates,
            get_number_of_event_indicators: c::fmi3GetNumberOfEventIndicators,
            get_number_of_continuous_states: c::fmi3GetNumberOfContinuousStates,
        }
    }};
}

/// FMI 3.0's statuses for the oracle's shared part.
pub struct Fmi3;

impl Version for Fmi3 {
    type Status = fmi3Status;
    const WARNING: fmi3Status = fmi3Warning;
    const ERROR: fmi3Status = fmi3Error;
    const PREFIX: &'static str = "fmi3";
}

// ------------------------------------------------------------------------------------------
// Log capture: FMI 3.0's logger is an ordinary C function (no varargs), so it is written here.
// ------------------------------------------------------------------------------------------

/// The error messages of one instance, behind its environment pointer.
type Log = Mutex<ErrorLog>;

unsafe extern "C" fn log_message(env: fmi3InstanceEnvironment, status: fmi3Status, _: fmi3String, message: fmi3String) {
    if env.is_null() || status < fmi3Error {
        return;
    }
    let log = unsafe { &*(env as *const Log) };
    let text = if message.is_null() {
        String::new()
    } else {
        unsafe { CStr::from_ptr(message) }.to_string_lossy().into_owned()
    };
    log.lock().unwrap_or_else(|e| e.into_inner()).record(text);
}

// ------------------------------------------------------------------------------------------
// The oracle's state machine
// ------------------------------------------------------------------------------------------

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum St {
    Instantiated,
    Init,
    /// Model Exchange.
    Event,
    ContinuousTime,
    /// Co-Simulation without event mode; `Discarded`: Step Mode after a discarded step.
    Step,
    Discarded,
    Terminated,
    Error,
}
use St::*;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Call {
    SetDebugLogging,
    Reset,
    GetFmuState,
    SetFmuState,
    OtherFmuState,
    Enter,
    Exit,
    Terminate,
    Get,
    /// A setter of Float64 (`SetFloat`) or of another type (`Set`, never continuous).
    SetFloat,
    Set,
    DoStep,
    EnterEvent,
    Update,
    EnterCt,
    Completed,
    SetTime,
    SetStates,
    GetDerivatives,
    GetIndicators,
    GetStates,
    GetNominals,
    GetNumbers,
}

/// The standard's tables: may `call` be made in `s` on an instance of the interface `me`
/// says? `None`: the standard leaves it open (see the module's documentation).
fn allowed(call: Call, s: St, me: bool) -> Option<bool> {
    use Call::*;
    if s == Error {
        return match call {
            Reset | SetDebugLogging | SetFmuState => Some(true),
            _ => None,
        };
    }
    if s == Discarded {
        return match call {
            SetDebugLogging | Reset | GetFmuState | SetFmuState | OtherFmuState | Get | Terminate => Some(true),
            _ => None,
        };
    }
    Some(match call {
        SetDebugLogging | Reset | GetFmuState | SetFmuState | OtherFmuState => true,
        Enter => s == Instantiated,
        Exit => s == Init,
        Terminate if s == Init => return None,
        Terminate => matches!(s, Event | ContinuousTime | Step | Discarded),
        Get => !matches!(s, Instantiated),
        SetFloat => matches!(s, Instantiated | Init | Event | ContinuousTime | Step),
        // FMI 3.0 allows the setters in Continuous-Time Mode for continuous inputs, which are
        // Float64 here: a call of another type is refused by its value references (set_values).
        Set if s == ContinuousTime => return None,
        Set => matches!(s, Instantiated | Init | Event | Step),
        DoStep if s == Discarded => return None,
        DoStep => !me && s == Step,
        // hasEventMode="false": a CS instance never enters Event Mode.
        EnterEvent if me && s == Event => return None,
        EnterEvent => me && s == ContinuousTime,
        Update | EnterCt => me && s == Event,
        Completed => me && s == ContinuousTime,
        SetTime | SetStates if me && s == Event => return None,
        SetTime | SetStates => me && s == ContinuousTime,
        GetDerivatives | GetIndicators | GetNominals if me && matches!(s, Instantiated | Init) => return None,
        GetDerivatives | GetIndicators | GetNominals => me && matches!(s, Event | ContinuousTime | Terminated),
        GetStates if me && s == Instantiated => return None,
        GetStates => me && matches!(s, Init | Event | ContinuousTime | Terminated),
        GetNumbers if me && matches!(s, Event | ContinuousTime) => true,
        GetNumbers if me => return None,
        GetNumbers => false,
    })
}

/// The kind of call for random number `r` (0..100).
fn kind_of(r: usize) -> Call {
    use Call::*;
    match r {
        0..=1 => SetDebugLogging,
        2..=5 => Enter,
        6..=9 => Exit,
        10 => Terminate,
        11 => Reset,
        12..=21 => Get,
        22..=33 => SetFloat,
        34..=39 => Set,
        40..=41 => GetFmuState,
        42..=43 => SetFmuState,
        44..=46 => OtherFmuState,
        47..=62 => DoStep,
        63..=64 => EnterEvent,
        65..=68 => Update,
        69..=71 => EnterCt,
        72..=75 => Completed,
        76..=80 => SetTime,
        81..=85 => SetStates,
        86..=88 => GetDerivatives,
        89..=92 => GetIndicators,
        93..=95 => GetStates,
        96..=97 => GetNominals,
        _ => GetNumbers,
    }
}

/// Figures of a run.
#[derive(Debug, Default)]
pub struct Report {
    pub calls: u64,
    pub errors: u64,
    pub instances: u64,
    /// Co-Simulation: steps ended with fmi3OK/fmi3Warning, fmi3Discard, fmi3Error.
    pub steps_ok: u64,
    pub steps_discarded: u64,
    pub steps_failed: u64,
    /// Model Exchange: as in the FMI 2.0 fuzzer's report.
    pub event_iterations: u64,
    pub time_events: u64,
    pub continuous_time_entered: u64,
    pub integrator_steps: u64,
    pub derivatives_ok: u64,
    pub state_events: u64,
    /// FMU states saved, restored and deserialised.
    pub fmu_states_restored: u64,
    /// (calls, errors) by function.
    pub by_function: BTreeMap<String, (u64, u64)>,
}

struct Fuzz<'a> {
    api: &'a Api,
    info: &'static ModelInfo,
    token: CString,
    rng: Rng,
    me: bool,
    c: fmi3Instance,
    log: Box<Log>,
    state: St,
    time: f64,
    saved: Vec<(fmi3FMUState, St, f64)>,
    report: Report,
    ledger: Ledger<Fmi3>,
    nx: usize,
    nz: usize,
    seen: Trajectory,
    careful: bool,
    events: TimeEvents,
}

impl<'a> Fuzz<'a> {
    fn fail(&self, what: String) -> ! {
        self.ledger.fail(what)
    }

    fn error_log(&self) -> ErrorLog {
        self.log.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }

    fn errors_now(&self) -> u64 {
        self.log.lock().unwrap_or_else(|e| e.into_inner()).errors
    }

    fn forget_trajectory(&mut self) {
        self.seen.clear();
        self.events = TimeEvents::default();
    }

    /// Judge the status of a call of kind `call` (the shared rules, [`Ledger::judge`]).
    fn judge(&mut self, call: Call, label: &str, status: fmi3Status, errors_before: u64) -> fmi3Status {
        let allowed = allowed(call, self.state, self.me);
        if self.ledger.judge(label, self.state, status, allowed, &self.error_log(), errors_before) {
            self.state = Error;
        }
        status
    }

    /// The declared `n` within an integrator step, else as [`Rng::array_len`] picks it.
    fn array_len(&mut self, n: usize) -> usize {
        if self.careful {
            n
        } else {
            self.rng.array_len(n)
        }
    }

    /// FMI 3.0 value references: the declared ones, `time`, the event indicators.
    fn vr_count(&self) -> u32 {
        self.info.variables.len() as u32 + 1 + self.nz as u32
    }

    fn pick_vrs(&mut self, t: &str) -> Vec<u32> {
        let n = self.rng.below(6);
        let nv = self.vr_count();
        let of_type: Vec<u32> =
            self.info.variables.iter().filter(|v| v.kind.fmi3_access_type() == t).map(|v| v.vr).collect();
        (0..n)
            .map(|_| {
                if self.rng.chance(0.03) {
                    nv + self.rng.below(5) as u32
                } else if t == "Float64" && self.rng.chance(0.1) {
                    self.info.variables.len() as u32 + self.rng.below(1 + self.nz) as u32
                } else if of_type.is_empty() || self.rng.chance(0.05) {
                    self.rng.below(nv as usize) as u32
                } else {
                    of_type[self.rng.below(of_type.len())]
                }
            })
            .collect()
    }

    /// Whether every value reference names a variable of FMI 3.0 type `t` that can be read
    /// on this instance (the event indicators on Model Exchange instances only).
    fn all_of_type(&self, vrs: &[u32], t: &str) -> bool {
        let declared = self.info.variables.len() as u32;
        vrs.iter().all(|vr| match self.info.variable(*vr) {
            Some(v) => v.kind.fmi3_access_type() == t,
            None => t == "Float64" && (*vr == declared || (self.me && *vr > declared && *vr < self.vr_count())),
        })
    }

    /// Variables the standard lets the master set in the current state, of FMI 3.0 type `t`.
    fn settable(&self, t: &str) -> Vec<&'static Variable> {
        let phase = match self.state {
            Instantiated => SetPhase::Instantiated,
            Init => SetPhase::Initialization,
            Event | Step => SetPhase::BetweenSteps,
            ContinuousTime => SetPhase::ContinuousTime,
            _ => SetPhase::Nowhere,
        };
        common::settable(self.info, |v| v.kind.fmi3_access_type() == t, phase)
    }

    fn one_call(&mut self) {
        let (state, me) = (self.state, self.me);
        let call = self.rng.call(100, kind_of, |call| allowed(call, state, me) == Some(true));
        let e0 = self.errors_now();
        let (c, api) = (self.c, self.api);
        match call {
            Call::SetDebugLogging => {
                let cats = [c"logEvents", c"logStatusWarning", c"logStatusError", c"logAll", c"bogus"];
                let on = self.rng.chance(0.5);
                let chosen: Vec<fmi3String> = (0..self.rng.below(3))
                    .map(|_| cats[self.rng.below(cats.len())])
                    .filter(|c| on || *c != c"logStatusError") // errors stay logged: the oracle counts them
                    .map(|c| c.as_ptr())
                    .collect();
                let s = unsafe { (api.set_debug_logging)(c, on, chosen.len(), chosen.as_ptr()) };
                self.judge(call, "fmi3SetDebugLogging", s, e0);
            }
            Call::Enter => {
                let start = if self.rng.chance(0.9) { 0.0 } else { self.rng.real() };
                let (td, tol) = (self.rng.chance(0.5), self.rng.real());
                let (sd, stop) = (self.rng.chance(0.3), start + self.rng.log_uniform(-3.0, 3.0));
                let s = unsafe { (api.enter_initialization_mode)(c, td, tol, start, sd, stop) };
                if self.judge(call, &format!("fmi3EnterInitializationMode(start {start})"), s, e0) <= 1 {
                    self.state = Init;
                    self.time = start;
                }
            }
            Call::Exit => {
                let s = unsafe { (api.exit_initialization_mode)(c) };
                if self.judge(call, "fmi3ExitInitializationMode", s, e0) <= 1 {
                    self.state = if self.me { Event } else { Step };
                }
            }
            Call::Terminate => {
                let s = unsafe { (api.terminate)(c) };
                if self.judge(call, "fmi3Terminate", s, e0) <= 1 {
                    self.state = Terminated;
                }
            }
            Call::Reset => {
                let s = unsafe { (api.reset)(c) };
                if self.judge(call, "fmi3Reset", s, e0) <= 1 {
                    self.state = Instantiated;
                    self.time = 0.0;
                    self.forget_trajectory();
                }
            }
            Call::Get => self.get_values(e0),
            Call::SetFloat | Call::Set => self.set_values(call, e0),
            Call::GetFmuState | Call::SetFmuState | Call::OtherFmuState => self.fmu_state(call, e0),
            Call::DoStep => self.do_step(e0),
            Call::GetNumbers => {
                for (events, f, declared) in [
                    (true, api.get_number_of_event_indicators, self.nz),
                    (false, api.get_number_of_continuous_states, self.nx),
                ] {
                    let mut n = usize::MAX;
                    let e0 = self.errors_now();
                    let s = unsafe { f(c, &mut n) };
                    let label =
                        if events { "fmi3GetNumberOfEventIndicators" } else { "fmi3GetNumberOfContinuousStates" };
                    if self.judge(call, label, s, e0) <= 1 && n != declared {
                        self.fail(format!("{label} = {n}, the description declares {declared}"));
                    }
                }
            }
            Call::GetDerivatives | Call::GetIndicators | Call::GetStates | Call::GetNominals => self.array(call, e0),
            _ => self.model_exchange_call(call, e0),
        }
    }

    fn get_values(&mut self, e0: u64) {
        let (c, api) = (self.c, self.api);
        let kind = ["Float64", "Float64", "Int32", "Int64", "Boolean", "String"][self.rng.below(6)];
        let vrs = self.pick_vrs(kind);
        let valid = self.all_of_type(&vrs, kind);
        let n = vrs.len();
        // nValues != nValueReferences now and then (this FMU has no arrays).
        let nv = if self.rng.chance(0.03) { n + 1 } else { n };
        let label = format!("fmi3Get{kind}({vrs:?}, nValues {nv})");
        let mut floats = vec![f64::NAN; nv];
        let s = unsafe {
            match kind {
                "Float64" => (api.get_float64)(c, vrs.as_ptr(), n, floats.as_mut_ptr(), nv),
                "Int32" => (api.get_int32)(c, vrs.as_ptr(), n, vec![0; nv].as_mut_ptr(), nv),
                "Int64" => (api.get_int64)(c, vrs.as_ptr(), n, vec![0; nv].as_mut_ptr(), nv),
                "Boolean" => (api.get_boolean)(c, vrs.as_ptr(), n, vec![false; nv].as_mut_ptr(), nv),
                _ => {
                    let mut out: Vec<fmi3String> = vec![null(); nv];
                    let s = (api.get_string)(c, vrs.as_ptr(), n, out.as_mut_ptr(), nv);
                    if s <= 1 && out.iter().take(n).any(|p| p.is_null()) {
                        self.fail(format!("{label} returned a null string"));
                    }
                    s
                }
            }
        };
        let state = self.state;
        let s = self.judge(Call::Get, &label, s, e0);
        if s <= 1 && nv != n {
            self.fail(format!("{label}: nValues differs from the number of scalars, but the call returned {s}"));
        }
        // Model Exchange outputs follow what the master set and may be beyond what the
        // model represents: refused then, saying so.
        let beyond = self.me && kind == "Float64" && self.error_log().not_finite();
        if valid && nv == n && allowed(Call::Get, state, self.me) == Some(true) && s > 1 && !beyond {
            self.fail(format!("{label} of valid value references failed in {state:?}"));
        }
        if s <= 1 && kind == "Float64" {
            if let Some((vr, x)) = vrs.iter().zip(&floats).find(|(_, x)| !x.is_finite()) {
                self.fail(format!("{label}: value reference {vr} = {x} is not finite (in {state:?})"));
            }
        }
    }

    fn set_values(&mut self, call: Call, e0: u64) {
        let (c, api) = (self.c, self.api);
        let kind =
            if call == Call::SetFloat { "Float64" } else { ["Int32", "Int64", "Boolean", "String"][self.rng.below(4)] };
        let polite = self.rng.chance(0.7);
        let candidates = self.settable(kind);
        let vrs: Vec<u32> =
            if polite && !candidates.is_empty() { self.rng.one_or_two(&candidates) } else { self.pick_vrs(kind) };
        let n = vrs.len();
        let label;
        let s = unsafe {
            match kind {
                "Float64" => {
                    let v = self.rng.reals_for(self.info, &vrs, polite);
                    label = format!("fmi3SetFloat64({vrs:?}, {v:?})");
                    (api.set_float64)(c, vrs.as_ptr(), n, v.as_ptr(), n)
                }
                "Int32" => {
                    let v: Vec<i32> = (0..n).map(|_| self.rng.integer()).collect();
                    label = format!("fmi3SetInt32({vrs:?}, {v:?})");
                    (api.set_int32)(c, vrs.as_ptr(), n, v.as_ptr(), n)
                }
                "Int64" => {
                    let v: Vec<i64> = (0..n)
                        .map(|_| {
                            if self.rng.chance(0.2) {
                                [i64::MAX, i64::MIN, 1 << 40][self.rng.below(3)]
                            } else {
                                self.rng.integer() as i64
                            }
                        })
                        .collect();
                    label = format!("fmi3SetInt64({vrs:?}, {v:?})");
                    (api.set_int64)(c, vrs.as_ptr(), n, v.as_ptr(), n)
                }
                "Boolean" => {
                    let v: Vec<bool> = (0..n).map(|_| self.rng.chance(0.5)).collect();
                    label = format!("fmi3SetBoolean({vrs:?}, {v:?})");
                    (api.set_boolean)(c, vrs.as_ptr(), n, v.as_ptr(), n)
                }
                _ => {
                    let v: Vec<CString> = (0..n).map(|_| CString::new(self.rng.string()).unwrap()).collect();
                    let mut p: Vec<fmi3String> = v.iter().map(|s| s.as_ptr()).collect();
                    if n > 0 && self.rng.chance(0.05) {
                        p[0] = null();
                    }
                    label = format!("fmi3SetString({vrs:?}, {n} strings)");
                    (api.set_string)(c, vrs.as_ptr(), n, p.as_ptr(), n)
                }
            }
        };
        let state = self.state;
        if self.judge(call, &label, s, e0) <= 1 && call == Call::Set && state == ContinuousTime && n > 0 {
            self.fail(format!("{label} of a variable that is not a continuous input returned {s} in {state:?}"));
        }
    }

    fn fmu_state(&mut self, call: Call, e0: u64) {
        let (c, api) = (self.c, self.api);
        match call {
            Call::GetFmuState if self.saved.len() < 4 => {
                let mut s: fmi3FMUState = null_mut();
                let st = unsafe { (api.get_fmu_state)(c, &mut s) };
                let state = self.state;
                if self.judge(call, "fmi3GetFMUState", st, e0) <= 1 {
                    if s.is_null() {
                        self.fail("fmi3GetFMUState returned OK and a null FMU state".into());
                    }
                    self.saved.push((s, state, self.time));
                }
            }
            Call::SetFmuState if !self.saved.is_empty() => {
                let (s, state, time) = self.saved[self.rng.below(self.saved.len())];
                let st = unsafe { (api.set_fmu_state)(c, s) };
                if self.judge(call, "fmi3SetFMUState", st, e0) <= 1 {
                    self.report.fmu_states_restored += 1;
                    self.state = state;
                    self.time = time;
                    self.forget_trajectory();
                    self.events.skipped = true;
                }
            }
            Call::OtherFmuState if !self.saved.is_empty() && self.rng.chance(0.3) => {
                let i = self.rng.below(self.saved.len());
                let (mut s, _, _) = self.saved.remove(i);
                let st = unsafe { (api.free_fmu_state)(c, &mut s) };
                self.judge(call, "fmi3FreeFMUState", st, e0);
            }
            Call::OtherFmuState if !self.saved.is_empty() => {
                let (s, state, time) = self.saved[self.rng.below(self.saved.len())];
                let mut size = 0usize;
                let st = unsafe { (api.serialized_size)(c, s, &mut size) };
                if self.judge(call, "fmi3SerializedFMUStateSize", st, e0) > 1 {
                    return;
                }
                // A buffer of the wrong size now and then: refused, nothing written beyond it.
                let short = self.rng.chance(0.05) && size > 0;
                let mut buf = vec![0u8; if short { size - 1 } else { size }];
                let e0 = self.errors_now();
                let st = unsafe { (api.serialize)(c, s, buf.as_mut_ptr(), buf.len()) };
                let st = self.judge(call, "fmi3SerializeFMUState", st, e0);
                if short && st <= 1 {
                    self.fail(format!("fmi3SerializeFMUState into {} of {size} bytes returned {st}", buf.len()));
                }
                if st > 1 {
                    return;
                }
                if self.rng.chance(0.5) && !buf.is_empty() {
                    let i = self.rng.below(buf.len());
                    buf[i] ^= (1 + self.rng.below(255)) as u8;
                }
                let mut out: fmi3FMUState = null_mut();
                let e0 = self.errors_now();
                let st = unsafe { (api.deserialize)(c, buf.as_ptr(), buf.len(), &mut out) };
                let st = self.judge(call, "fmi3DeserializeFMUState", st, e0);
                if st <= 1 && self.saved.len() < 6 {
                    self.saved.push((out, state, time));
                } else if st <= 1 {
                    let e0 = self.errors_now();
                    let st = unsafe { (api.free_fmu_state)(c, &mut out) };
                    self.judge(call, "fmi3FreeFMUState", st, e0);
                }
            }
            _ => {}
        }
    }

    fn do_step(&mut self, e0: u64) {
        let (c, api) = (self.c, self.api);
        // Ordinary steps up to 10 s (absurd ones on top).
        let (t, h) = self.rng.communication_step(self.time, 10.0);
        let state = self.state;
        let (mut event, mut terminate, mut early, mut last) = (true, true, true, f64::NAN);
        let null_arg = self.rng.chance(0.01);
        let lp = if null_arg { null_mut() } else { &mut last as *mut f64 };
        let s = unsafe { (api.do_step)(c, t, h, true, &mut event, &mut terminate, &mut early, lp) };
        let s = self.judge(Call::DoStep, &format!("fmi3DoStep(t {t}, h {h})"), s, e0);
        if s <= 2 && null_arg {
            self.fail(format!("fmi3DoStep with a null lastSuccessfulTime returned {s}"));
        }
        if !matches!(state, Step | Discarded) || self.me {
            return;
        }
        match s {
            0 | 1 => {
                self.report.steps_ok += 1;
                self.time = t + h;
                if last != self.time || early || event {
                    self.fail(format!(
                        "fmi3DoStep to {} s returned OK with lastSuccessfulTime {last}, earlyReturn {early}, eventHandlingNeeded {event}",
                        self.time
                    ));
                }
            }
            2 => {
                self.report.steps_discarded += 1;
                if !(last >= t && last <= t + h) {
                    self.fail(format!("after a discarded step [{t}, {}], lastSuccessfulTime = {last}", t + h));
                }
                self.state = Discarded;
                self.time = last;
            }
            _ => self.report.steps_failed += 1,
        }
    }

    fn enter_event_mode(&mut self) {
        let e0 = self.errors_now();
        let s = unsafe { (self.api.enter_event_mode)(self.c) };
        if self.judge(Call::EnterEvent, "fmi3EnterEventMode", s, e0) <= 1 {
            self.state = Event;
        }
    }

    fn model_exchange_call(&mut self, call: Call, e0: u64) {
        let (c, api) = (self.c, self.api);
        let state = self.state;
        let allowed_here = allowed(call, state, self.me);
        match call {
            Call::SetTime => {
                let t = self.rng.time_after(self.time);
                let s = unsafe { (api.set_time)(c, t) };
                if self.judge(call, &format!("fmi3SetTime({t})"), s, e0) <= 1 {
                    self.time = t;
                    self.events.time_set(t);
                } else if allowed_here == Some(true) && t.is_finite() {
                    self.fail(format!("fmi3SetTime({t}) of a finite time failed in {state:?}"));
                }
            }
            Call::SetStates => {
                let polite = self.seen.x.len() == self.nx && (self.careful || self.rng.chance(0.8));
                let x: Vec<f64> = if polite {
                    let h = self.events.step_from(self.time, self.rng.log_uniform(-5.0, -2.0));
                    let t = self.time + h;
                    let e0 = self.errors_now();
                    let s = unsafe { (api.set_time)(c, t) };
                    if self.judge(Call::SetTime, &format!("fmi3SetTime({t})"), s, e0) > 1 {
                        return;
                    }
                    self.time = t;
                    self.events.time_set(t);
                    if self.seen.dx.len() == self.nx {
                        self.seen.x.iter().zip(&self.seen.dx).map(|(x, dx)| x + h * dx).collect()
                    } else {
                        self.seen.x.clone()
                    }
                } else {
                    let n = self.array_len(self.nx);
                    (0..n).map(|_| self.rng.real()).collect()
                };
                let e0 = if polite { self.errors_now() } else { e0 };
                let label = format!("fmi3SetContinuousStates({x:?})");
                let s = unsafe { (api.set_continuous_states)(c, x.as_ptr(), x.len()) };
                let s = self.judge(call, &label, s, e0);
                let valid = x.len() == self.nx && x.iter().all(|v| v.is_finite());
                if s <= 1 {
                    if !valid {
                        self.fail(format!("{label} with a wrong size or a non-finite value returned {s}"));
                    }
                    self.seen.x = x;
                } else if valid && polite && allowed_here == Some(true) {
                    self.fail(format!("{label} of finite states near the last ones failed in {state:?}"));
                }
            }
            Call::EnterEvent => {
                let s = unsafe { (api.enter_event_mode)(c) };
                if self.judge(call, "fmi3EnterEventMode", s, e0) <= 1 {
                    self.state = Event;
                }
            }
            Call::Update => {
                let mut flags = [true; 5];
                let mut te = f64::NAN;
                let null_arg = !self.careful && self.rng.chance(0.02);
                let [a, b, cc, d, e] = &mut flags;
                let ap = if null_arg { null_mut() } else { a as *mut bool };
                let s = unsafe { (api.update_discrete_states)(c, ap, b, cc, d, e, &mut te) };
                let label = format!("fmi3UpdateDiscreteStates(t {})", self.time);
                if self.judge(call, &label, s, e0) <= 1 {
                    if null_arg {
                        self.fail(format!("{label} with a null out-argument returned {s}"));
                    }
                    let [_, _, _, values_changed, defined] = flags;
                    if let Err(breach) = self.events.announced(defined, te, self.time) {
                        self.fail(format!("{label}: {breach}"));
                    }
                    self.report.event_iterations += 1;
                    self.report.time_events += defined as u64;
                    if values_changed {
                        self.seen.x.clear();
                    }
                }
            }
            Call::EnterCt => {
                let s = unsafe { (api.enter_continuous_time_mode)(c) };
                if self.judge(call, "fmi3EnterContinuousTimeMode", s, e0) <= 1 {
                    self.state = ContinuousTime;
                    self.report.continuous_time_entered += 1;
                    self.seen.z.clear();
                }
            }
            Call::Completed => {
                let (mut enter, mut terminate) = (true, true);
                let null_arg = !self.careful && self.rng.chance(0.02);
                let p = if null_arg { null_mut() } else { &mut enter as *mut bool };
                let s = unsafe { (api.completed_integrator_step)(c, true, p, &mut terminate) };
                if self.judge(call, "fmi3CompletedIntegratorStep", s, e0) <= 1 {
                    if null_arg {
                        self.fail(format!("fmi3CompletedIntegratorStep with a null enterEventMode returned {s}"));
                    }
                    self.report.integrator_steps += 1;
                    if enter || (self.careful && self.events.due(self.time)) {
                        self.enter_event_mode();
                    }
                }
            }
            _ => unreachable!("{call:?} is no Model Exchange call"),
        }
    }

    fn array(&mut self, call: Call, e0: u64) {
        let (c, api) = (self.c, self.api);
        let state = self.state;
        let (name, array, declared, get) = match call {
            Call::GetDerivatives => {
                ("fmi3GetContinuousStateDerivatives", Array::Derivatives, self.nx, api.get_derivatives)
            }
            Call::GetIndicators => {
                ("fmi3GetEventIndicators", Array::EventIndicators, self.nz, api.get_event_indicators)
            }
            Call::GetStates => ("fmi3GetContinuousStates", Array::ContinuousStates, self.nx, api.get_continuous_states),
            _ => ("fmi3GetNominalsOfContinuousStates", Array::Nominals, self.nx, api.get_nominals),
        };
        let read = unsafe {
            ArrayRead::call(&mut self.rng, self.careful, c, ArrayGetter { name, array, declared, get }, self.time)
        };
        self.judge(call, &read.label, read.status, e0);
        // `allowed` leaves the error state open: nothing is required there.
        let required = allowed(call, state, self.me) == Some(true);
        let log = &self.log;
        let outcome = self.seen.judge_array::<Fmi3>(
            read,
            state,
            matches!(state, Event | ContinuousTime),
            state == ContinuousTime,
            required,
            || log.lock().unwrap_or_else(|e| e.into_inner()).not_finite(),
        );
        match outcome {
            Err(breach) => self.fail(breach),
            Ok(ArrayOutcome::Derivatives) => self.report.derivatives_ok += 1,
            Ok(ArrayOutcome::StateEvent) => {
                self.report.state_events += 1;
                self.enter_event_mode();
            }
            Ok(ArrayOutcome::Nothing) => {}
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
    const EVENT_ITERATION: [Call; 2] = [Call::Update, Call::EnterCt];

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
        self.seen.x.len() == self.nx
    }
    fn set_careful(&mut self, careful: bool) {
        self.careful = careful;
    }
    fn instantiate(&mut self) {
        self.report.instances += 1;
        *self.log.lock().unwrap() = ErrorLog::default();
        let name = CString::new(format!("fuzz3-{}-{}", self.ledger.seed, self.report.instances)).unwrap();
        let env = &*self.log as *const Log as fmi3InstanceEnvironment;
        let logging = self.rng.chance(0.5);
        let c = unsafe {
            if self.me {
                (self.api.instantiate_model_exchange)(
                    name.as_ptr(),
                    self.token.as_ptr(),
                    null(),
                    false,
                    logging,
                    env,
                    Some(log_message),
                )
            } else {
                (self.api.instantiate_co_simulation)(
                    name.as_ptr(),
                    self.token.as_ptr(),
                    null(),
                    false,
                    logging,
                    false,
                    self.rng.chance(0.5),
                    null(),
                    0,
                    env,
                    Some(log_message),
                    None,
                )
            }
        };
        if c.is_null() {
            self.fail("instantiation with valid arguments returned NULL".into());
        }
        self.c = c;
        self.state = Instantiated;
        self.time = 0.0;
        self.forget_trajectory();
    }
    fn free(&mut self) {
        let saved = std::mem::take(&mut self.saved);
        unsafe { common::free_instance(self.c, saved, self.api.free_fmu_state, self.api.free_instance) };
        self.c = null_mut();
    }
    fn enter_initialization_mode(&mut self) {
        let e0 = self.errors_now();
        let s = unsafe { (self.api.enter_initialization_mode)(self.c, false, 0.0, 0.0, false, 0.0) };
        if self.judge(Call::Enter, "fmi3EnterInitializationMode", s, e0) <= 1 {
            self.state = Init;
        }
    }
    fn random_call(&mut self) {
        self.one_call()
    }
    fn master_call(&mut self, call: Call) {
        let e0 = self.errors_now();
        match call {
            Call::GetDerivatives | Call::GetIndicators | Call::GetStates | Call::GetNominals => self.array(call, e0),
            _ => self.model_exchange_call(call, e0),
        }
    }
}

/// Run `calls` random FMI 3.0 calls on instances of the FMU behind `api` (Model Exchange if
/// `model_exchange`, else Co-Simulation) from `seed`. Panics, with the seed and the last calls,
/// on the first breach of the oracle.
pub fn run(api: &Api, info: &'static ModelInfo, seed: u64, calls: u64, model_exchange: bool) -> Report {
    let mut f = Fuzz {
        api,
        info,
        token: CString::new(fmi_export::fmi3::description::instantiation_token(info)).unwrap(),
        rng: Rng::new(seed),
        me: model_exchange,
        c: null_mut(),
        log: Box::default(),
        state: Instantiated,
        time: 0.0,
        saved: Vec::new(),
        report: Report::default(),
        ledger: Ledger::new("fuzz3", seed),
        nx: info.continuous_states().len(),
        nz: info.model_exchange.map_or(0, |m| m.event_indicators),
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
