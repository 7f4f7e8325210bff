//! Shared by the integration tests: a toy co-simulation model exported with `export_fmi2!`, a
//! capture of everything it logs, and a thin safe wrapper around one instance.
//!
//! The toy is a first-order lag `y' = (u - y) / tau` with a direct-feedthrough output
//! `yu = gain * u`, and parameters of every base type. Magic input values make `fmi2DoStep`
//! panic, fail, or stop half way (fmi2Discard), so that every state of the standard's state
//! machine can be reached.
//!
//! Log messages reach the tests through fmi-sys's C helper `callback_logger_handler` (Rust
//! cannot define the C-variadic `fmi2CallbackLogger` itself): it formats the message and
//! forwards it to the `log` crate with the instance name as the record's target and the status
//! as the level (OK → Info, Warning → Warn, Discard → Trace, Error and Fatal → Error). The
//! category is dropped by that helper, so the tests judge categories by level.
#![allow(dead_code, non_upper_case_globals)]

use fmi_export::binding::*;
use fmi_export::prelude::*;
use fmi_export::variables::EnumItem;
use std::collections::BTreeMap;
use std::ffi::{c_char, CStr, CString};
use std::ptr::null_mut;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{LazyLock, Mutex, Once};

pub const OK: fmi2Status = fmi2Status_fmi2OK;
pub const WARNING: fmi2Status = fmi2Status_fmi2Warning;
pub const DISCARD: fmi2Status = fmi2Status_fmi2Discard;
pub const ERROR: fmi2Status = fmi2Status_fmi2Error;

/// `fmi2DoStep` panics with this input.
pub const PANIC_U: f64 = -13.0;
/// `inputs_changed` (called by `fmi2SetReal` of an input in StepComplete) panics with this input.
pub const PANIC_SET_U: f64 = -14.0;
/// `fmi2DoStep` fails (StepFailure::Error) with this input.
pub const ERROR_U: f64 = -77.0;
/// `fmi2DoStep` stops half way (StepFailure::Discard) with this input.
pub const DISCARD_U: f64 = 99.0;
/// Above this input the model logs a warning from `do_step`.
pub const WARN_U: f64 = 1000.0;
/// `fmi2DoStep` returns Ok with a NaN output y (the export layer must refuse the step).
pub const NAN_U: f64 = -31.0;
/// `fmi2DoStep` asks for a shorter step (StepFailure::Retry) when h exceeds this.
pub const RETRY_H: f64 = 0.5;

const fn real(x: f64) -> Option<Start> {
    Some(Start::Real(x))
}

fmi_export::declare_variables! {
    u: Real { causality: Input, variability: Continuous, start: real(0.0),
        description: "Input u of the lag" },
    y: Real { causality: Output, variability: Continuous,
        description: "Lag output y, y' = (u - y)/tau (no direct feedthrough)" },
    yu: Real { causality: Output, variability: Continuous, depends_on: &["u"],
        description: "Feedthrough output yu = gain * u" },
    tau: Real { causality: Parameter, variability: Fixed, unit: Some("s"), start: real(1.0), min: Some(0.0),
        description: "Time constant tau (must be > 0)" },
    gain: Real { causality: Parameter, variability: Tunable, start: real(1.0), min: Some(-10.0), max: Some(10.0),
        description: "Gain k in \"yu = k*u\" & <feedthrough>, it's tunable" },
    y0: Real { causality: Parameter, variability: Fixed, start: real(0.0),
        description: "Initial output" },
    substeps: Integer { causality: Parameter, variability: Tunable, start: Some(Start::Integer(1)),
        min: Some(1.0), max: Some(100.0), description: "Euler substeps per communication step" },
    n_fixed: Integer { causality: Parameter, variability: Fixed, start: Some(Start::Integer(3)),
        min: Some(0.0), max: Some(5.0), description: "A fixed Integer parameter in [0, 5]" },
    hold: Boolean { causality: Input, variability: Discrete, start: Some(Start::Boolean(false)),
        description: "While true, y is frozen" },
    enabled: Boolean { causality: Parameter, variability: Fixed, start: Some(Start::Boolean(true)),
        description: "When false, y stays at y0" },
    label: String { causality: Parameter, variability: Tunable, start: Some(Start::String("toy")),
        description: "A tunable String parameter, echoed in last_event" },
    tag: String { causality: Parameter, variability: Fixed, start: Some(Start::String("fixed-tag")),
        description: "A fixed String parameter" },
    method: Enumeration("Method") { causality: Parameter, variability: Tunable, start: Some(Start::Integer(1)),
        description: "Integration method" },
    steps_taken: Integer { causality: Output, variability: Discrete,
        description: "Number of completed steps" },
    last_event: String { causality: Output, variability: Discrete,
        description: "Text about the last step" },
}

pub const METHOD_EULER: i32 = 1;
pub const METHOD_EXACT: i32 = 2;
pub const METHOD_HEUN: i32 = 4;

pub static METHOD: EnumType = EnumType {
    name: "Method",
    description: "How the lag is integrated over a communication step",
    items: &[
        EnumItem { name: "euler", value: METHOD_EULER, description: "Explicit Euler with `substeps` substeps" },
        EnumItem { name: "exact", value: METHOD_EXACT, description: "Exact solution for constant u" },
        EnumItem { name: "heun", value: METHOD_HEUN, description: "Heun's method, one step" },
    ],
};

pub static UNITS: &[Unit] = &[Unit { name: "s", base: [0, 0, 1, 0, 0, 0, 0, 0], display: &[] }];

pub static INFO: ModelInfo = ModelInfo {
    model_name: "Toy",
    model_identifier: "Toy",
    description: "First-order lag for the fmi-export tests",
    author: "tests",
    version: "1.0",
    copyright: "none",
    license: "MIT OR Apache-2.0",
    variables: VARIABLES,
    enumerations: std::slice::from_ref(&METHOD),
    units: UNITS,
    default_experiment: DefaultExperiment { start_time: 0.0, stop_time: 1.0, tolerance: 1e-6, step_size: 0.01 },
    model_exchange: None,
    needs_resources: false,
    guid_cache: std::sync::OnceLock::new(),
};

/// A field-by-field copy of a model info with an empty GUID cache, for variants.
pub fn copy_info(i: &ModelInfo) -> ModelInfo {
    ModelInfo {
        model_name: i.model_name,
        model_identifier: i.model_identifier,
        description: i.description,
        author: i.author,
        version: i.version,
        copyright: i.copyright,
        license: i.license,
        variables: i.variables,
        enumerations: i.enumerations,
        units: i.units,
        default_experiment: i.default_experiment,
        model_exchange: i.model_exchange,
        needs_resources: i.needs_resources,
        guid_cache: std::sync::OnceLock::new(),
    }
}

/// `INFO` with one variable declaration changed.
pub fn info_with_variable(vr: u32, change: impl FnOnce(&mut Variable)) -> ModelInfo {
    let mut vars = VARIABLES.to_vec();
    change(&mut vars[vr as usize]);
    let mut info = copy_info(&INFO);
    info.variables = Box::leak(vars.into_boxed_slice());
    info
}

/// The toy's internal state (deliberately not read back from the values, so that a broken
/// FMU-state save/restore shows in the continued outputs).
#[derive(Clone)]
pub struct Toy {
    y: f64,
    steps: i32,
    initialized: bool,
}

impl Toy {
    fn write_outputs(&self, v: &mut Values, time: f64) {
        v.set_real(var::y, self.y);
        v.set_real(var::yu, v.real(var::gain) * v.real(var::u));
        v.set_integer(var::steps_taken, self.steps);
        let text = format!("step {} at t = {time} ({})", self.steps, v.string(var::label));
        v.set_string(var::last_event, &text);
    }

    fn advance(&mut self, v: &Values, h: f64) {
        if !v.boolean(var::enabled) || v.boolean(var::hold) {
            return;
        }
        let (u, tau) = (v.real(var::u), v.real(var::tau));
        match v.integer(var::method) {
            METHOD_EXACT => self.y = u + (self.y - u) * (-h / tau).exp(),
            METHOD_HEUN => {
                let k1 = (u - self.y) / tau;
                let k2 = (u - (self.y + h * k1)) / tau;
                self.y += 0.5 * h * (k1 + k2);
            }
            _ => {
                let n = v.integer(var::substeps).max(1);
                let dt = h / n as f64;
                for _ in 0..n {
                    self.y += dt * (u - self.y) / tau;
                }
            }
        }
    }
}

impl Model for Toy {
    fn info() -> &'static ModelInfo {
        &INFO
    }

    fn new() -> Self {
        Toy { y: 0.0, steps: 0, initialized: false }
    }

    fn check_parameters(&self, v: &Values) -> Result<(), SetupError> {
        let tau = v.real(var::tau);
        if tau.is_nan() || tau <= 0.0 {
            return Err(SetupError::new("tau", format!("{tau} s: the time constant must be > 0")));
        }
        Ok(())
    }

    fn initial_outputs(&self, v: &mut Values) {
        v.set_real(var::y, v.real(var::y0));
        v.set_real(var::yu, v.real(var::gain) * v.real(var::u));
    }

    fn outputs_as_set(&self, v: &mut Values) {
        v.set_real(var::y, v.real(var::y0));
    }

    fn initialize(&mut self, v: &mut Values, start_time: f64, log: &Logger) -> Result<(), SetupError> {
        let tau = v.real(var::tau);
        if !(tau > 0.0) {
            return Err(SetupError::new("tau", format!("{tau} s: the time constant must be > 0")));
        }
        self.y = v.real(var::y0);
        self.steps = 0;
        self.initialized = true;
        self.write_outputs(v, start_time);
        log.event("toy initialised");
        Ok(())
    }

    fn inputs_changed(&mut self, v: &mut Values, _time: f64, _log: &Logger) {
        let u = v.real(var::u);
        if u == PANIC_SET_U {
            panic!("toy model: magic input u = {u} makes inputs_changed panic");
        }
        v.set_real(var::yu, v.real(var::gain) * u);
    }

    fn do_step(&mut self, v: &mut Values, time: f64, h: f64, log: &Logger) -> Result<(), StepFailure> {
        assert!(self.initialized, "do_step before initialize");
        let u = v.real(var::u);
        if u == PANIC_U {
            panic!("toy model: magic input u = {u} makes do_step panic");
        }
        if u == ERROR_U {
            return Err(StepFailure::Error(format!("toy model: input u = {u} is refused")));
        }
        if u > WARN_U {
            log.warning(&format!("toy model: input u = {u} is suspiciously large"));
        }
        if h > RETRY_H {
            return Err(StepFailure::Retry(format!("toy model: h = {h} s is longer than {RETRY_H} s")));
        }
        let discard = u == DISCARD_U;
        let h = if discard { 0.5 * h } else { h };
        self.advance(v, h);
        self.steps += 1;
        self.write_outputs(v, time + h);
        if u == NAN_U {
            v.set_real(var::y, f64::NAN);
        }
        if log.events_enabled() {
            log.event(&format!("toy step {} to t = {}", self.steps, time + h));
        }
        if discard {
            return Err(StepFailure::Discard {
                last_time: time + h,
                message: format!("toy model: u = {u} stops the step half way"),
            });
        }
        Ok(())
    }

    fn save(&self, w: &mut StateWriter) {
        w.f64(self.y);
        w.i32(self.steps);
        w.u8(self.initialized as u8);
    }

    fn load(&mut self, r: &mut StateReader, _values: &Values) -> Result<(), StateError> {
        self.y = r.f64()?;
        self.steps = r.i32()?;
        self.initialized = r.u8()? != 0;
        Ok(())
    }
}

fmi_export::export_fmi2!(Toy);

/// The same toy with a different model description (tau starts at 2 s): a different GUID.
/// Not exported (one set of C symbols per binary); used through the generic Rust API.
pub static INFO_V2: LazyLock<ModelInfo> =
    LazyLock::new(|| info_with_variable(vr::tau, |v| v.start = Some(Start::Real(2.0))));

#[derive(Clone)]
pub struct ToyV2(Toy);

impl Model for ToyV2 {
    fn info() -> &'static ModelInfo {
        &INFO_V2
    }
    fn new() -> Self {
        ToyV2(Toy::new())
    }
    fn initial_outputs(&self, v: &mut Values) {
        self.0.initial_outputs(v)
    }
    fn initialize(&mut self, v: &mut Values, t: f64, log: &Logger) -> Result<(), SetupError> {
        self.0.initialize(v, t, log)
    }
    fn inputs_changed(&mut self, v: &mut Values, t: f64, log: &Logger) {
        self.0.inputs_changed(v, t, log)
    }
    fn do_step(&mut self, v: &mut Values, t: f64, h: f64, log: &Logger) -> Result<(), StepFailure> {
        self.0.do_step(v, t, h, log)
    }
    fn save(&self, w: &mut StateWriter) {
        self.0.save(w)
    }
    fn load(&mut self, r: &mut StateReader, v: &Values) -> Result<(), StateError> {
        self.0.load(r, v)
    }
}

// ------------------------------------------------------------------------------------------
// Log capture
// ------------------------------------------------------------------------------------------

/// One message the FMU sent to the logger callback.
#[derive(Clone, Debug)]
pub struct Entry {
    pub level: log::Level,
    pub message: String,
}

struct Capture;
static CAPTURE: Capture = Capture;
/// Messages by instance name (the `log` record's target).
static LOGS: Mutex<BTreeMap<String, Vec<Entry>>> = Mutex::new(BTreeMap::new());

impl log::Log for Capture {
    fn enabled(&self, _: &log::Metadata) -> bool {
        true
    }
    fn log(&self, r: &log::Record) {
        // Called from C through fmi-sys: must not panic.
        let mut logs = LOGS.lock().unwrap_or_else(|e| e.into_inner());
        logs.entry(r.target().to_string()).or_default().push(Entry { level: r.level(), message: r.args().to_string() });
    }
    fn flush(&self) {}
}

pub fn install_capture() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        log::set_logger(&CAPTURE).expect("no other logger in the test binary");
        log::set_max_level(log::LevelFilter::Trace);
    });
}

/// Everything logged under an instance name so far.
pub fn logs_of(name: &str) -> Vec<Entry> {
    LOGS.lock().unwrap_or_else(|e| e.into_inner()).get(name).cloned().unwrap_or_default()
}

pub fn clear_logs_of(name: &str) {
    LOGS.lock().unwrap_or_else(|e| e.into_inner()).remove(name);
}

/// A fresh, unique instance name (tests run in parallel and share the capture).
pub fn unique_name(prefix: &str) -> String {
    static N: AtomicU64 = AtomicU64::new(0);
    format!("{prefix}-{}", N.fetch_add(1, Ordering::Relaxed))
}

/// Callback functions whose logger is fmi-sys's C helper.
pub fn callbacks() -> Box<fmi2CallbackFunctions> {
    install_capture();
    Box::new(fmi2CallbackFunctions {
        logger: Some(fmi_sys::fmi2::logger::callback_logger_handler),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: null_mut(),
    })
}

pub fn toy_guid() -> String {
    fmi_export::description::guid(&INFO)
}

// ------------------------------------------------------------------------------------------
// One instance
// ------------------------------------------------------------------------------------------

/// One instance of the toy behind the exported C functions. Freed on drop.
pub struct Fmu {
    pub c: fmi2Component,
    pub name: String,
    _callbacks: Box<fmi2CallbackFunctions>,
}

impl Fmu {
    pub fn new(prefix: &str, logging_on: bool) -> Fmu {
        let name = unique_name(prefix);
        let cb = callbacks();
        let n = CString::new(name.clone()).unwrap();
        let g = CString::new(toy_guid()).unwrap();
        let c = unsafe {
            fmi2_c_abi::fmi2Instantiate(
                n.as_ptr(),
                fmi2Type_fmi2CoSimulation,
                g.as_ptr(),
                c"file:///nowhere".as_ptr(),
                &*cb,
                0,
                logging_on as fmi2Boolean,
            )
        };
        assert!(!c.is_null(), "fmi2Instantiate failed: {:?}", logs_of(&name));
        Fmu { c, name, _callbacks: cb }
    }

    pub fn logs(&self) -> Vec<Entry> {
        logs_of(&self.name)
    }
    pub fn clear_logs(&self) {
        clear_logs_of(&self.name)
    }
    pub fn errors(&self) -> Vec<String> {
        self.logs().into_iter().filter(|e| e.level == log::Level::Error).map(|e| e.message).collect()
    }
    /// All logged text, one message a line, for assertion messages.
    pub fn log_text(&self) -> String {
        self.logs().iter().map(|e| format!("[{}] {}\n", e.level, e.message)).collect()
    }
    /// Some error message contains all of `parts`.
    pub fn has_error_with(&self, parts: &[&str]) -> bool {
        self.errors().iter().any(|m| parts.iter().all(|p| m.contains(p)))
    }

    pub fn setup(&self, start: f64) -> fmi2Status {
        unsafe { fmi2_c_abi::fmi2SetupExperiment(self.c, 0, 0.0, start, 0, 0.0) }
    }
    pub fn enter(&self) -> fmi2Status {
        unsafe { fmi2_c_abi::fmi2EnterInitializationMode(self.c) }
    }
    pub fn exit(&self) -> fmi2Status {
        unsafe { fmi2_c_abi::fmi2ExitInitializationMode(self.c) }
    }
    /// SetupExperiment(start 0), Enter and ExitInitializationMode, all asserted OK.
    pub fn init(&self) {
        assert_eq!(self.setup(0.0), OK, "{}", self.log_text());
        assert_eq!(self.enter(), OK, "{}", self.log_text());
        assert_eq!(self.exit(), OK, "{}", self.log_text());
    }
    pub fn step(&self, t: f64, h: f64) -> fmi2Status {
        unsafe { fmi2_c_abi::fmi2DoStep(self.c, t, h, 1) }
    }
    pub fn terminate(&self) -> fmi2Status {
        unsafe { fmi2_c_abi::fmi2Terminate(self.c) }
    }
    pub fn reset(&self) -> fmi2Status {
        unsafe { fmi2_c_abi::fmi2Reset(self.c) }
    }

    pub fn set_real(&self, vrs: &[u32], v: &[f64]) -> fmi2Status {
        assert_eq!(vrs.len(), v.len());
        unsafe { fmi2_c_abi::fmi2SetReal(self.c, vrs.as_ptr(), vrs.len(), v.as_ptr()) }
    }
    pub fn set_integer(&self, vrs: &[u32], v: &[i32]) -> fmi2Status {
        assert_eq!(vrs.len(), v.len());
        unsafe { fmi2_c_abi::fmi2SetInteger(self.c, vrs.as_ptr(), vrs.len(), v.as_ptr()) }
    }
    pub fn set_boolean(&self, vrs: &[u32], v: &[bool]) -> fmi2Status {
        assert_eq!(vrs.len(), v.len());
        let v: Vec<fmi2Boolean> = v.iter().map(|b| *b as fmi2Boolean).collect();
        unsafe { fmi2_c_abi::fmi2SetBoolean(self.c, vrs.as_ptr(), vrs.len(), v.as_ptr()) }
    }
    pub fn set_string(&self, vrs: &[u32], v: &[&str]) -> fmi2Status {
        assert_eq!(vrs.len(), v.len());
        let owned: Vec<CString> = v.iter().map(|s| CString::new(*s).unwrap()).collect();
        let ptrs: Vec<fmi2String> = owned.iter().map(|s| s.as_ptr()).collect();
        unsafe { fmi2_c_abi::fmi2SetString(self.c, vrs.as_ptr(), vrs.len(), ptrs.as_ptr()) }
    }

    pub fn get_real(&self, vrs: &[u32]) -> (fmi2Status, Vec<f64>) {
        let mut out = vec![f64::NAN; vrs.len()];
        let s = unsafe { fmi2_c_abi::fmi2GetReal(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) };
        (s, out)
    }
    pub fn get_integer(&self, vrs: &[u32]) -> (fmi2Status, Vec<i32>) {
        let mut out = vec![i32::MIN; vrs.len()];
        let s = unsafe { fmi2_c_abi::fmi2GetInteger(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) };
        (s, out)
    }
    pub fn get_boolean(&self, vrs: &[u32]) -> (fmi2Status, Vec<fmi2Boolean>) {
        let mut out = vec![-1; vrs.len()];
        let s = unsafe { fmi2_c_abi::fmi2GetBoolean(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) };
        (s, out)
    }
    /// The strings, copied out right after the call.
    pub fn get_string(&self, vrs: &[u32]) -> (fmi2Status, Vec<String>) {
        let mut out: Vec<fmi2String> = vec![std::ptr::null(); vrs.len()];
        let s = unsafe { fmi2_c_abi::fmi2GetString(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) };
        let strings = out.iter().map(|p| if p.is_null() { "<null>".to_string() } else { cstr(*p) }).collect();
        (s, strings)
    }

    /// Real value, asserting the call succeeds.
    pub fn real(&self, vr: u32) -> f64 {
        let (s, v) = self.get_real(&[vr]);
        assert_eq!(s, OK, "fmi2GetReal({vr}): {}", self.log_text());
        v[0]
    }
    pub fn integer(&self, vr: u32) -> i32 {
        let (s, v) = self.get_integer(&[vr]);
        assert_eq!(s, OK, "fmi2GetInteger({vr}): {}", self.log_text());
        v[0]
    }
    pub fn boolean(&self, vr: u32) -> bool {
        let (s, v) = self.get_boolean(&[vr]);
        assert_eq!(s, OK, "fmi2GetBoolean({vr}): {}", self.log_text());
        v[0] != 0
    }
    pub fn string(&self, vr: u32) -> String {
        let (s, v) = self.get_string(&[vr]);
        assert_eq!(s, OK, "fmi2GetString({vr}): {}", self.log_text());
        v[0].clone()
    }

    pub fn get_state(&self) -> (fmi2Status, fmi2FMUstate) {
        let mut s: fmi2FMUstate = null_mut();
        let st = unsafe { fmi2_c_abi::fmi2GetFMUstate(self.c, &mut s) };
        (st, s)
    }
    pub fn set_state(&self, s: fmi2FMUstate) -> fmi2Status {
        unsafe { fmi2_c_abi::fmi2SetFMUstate(self.c, s) }
    }
    pub fn free_state(&self, s: &mut fmi2FMUstate) -> fmi2Status {
        unsafe { fmi2_c_abi::fmi2FreeFMUstate(self.c, s) }
    }
    /// Serialize `s` through SerializedFMUstateSize and SerializeFMUstate, asserting success.
    pub fn serialize(&self, s: fmi2FMUstate) -> Vec<u8> {
        let mut n = 0usize;
        let st = unsafe { fmi2_c_abi::fmi2SerializedFMUstateSize(self.c, s, &mut n) };
        assert_eq!(st, OK, "{}", self.log_text());
        let mut buf = vec![0u8; n];
        let st = unsafe { fmi2_c_abi::fmi2SerializeFMUstate(self.c, s, buf.as_mut_ptr() as *mut fmi2Byte, n) };
        assert_eq!(st, OK, "{}", self.log_text());
        buf
    }
    /// DeSerializeFMUstate into a new state.
    pub fn deserialize(&self, bytes: &[u8]) -> (fmi2Status, fmi2FMUstate) {
        let mut s: fmi2FMUstate = null_mut();
        let st = unsafe {
            fmi2_c_abi::fmi2DeSerializeFMUstate(self.c, bytes.as_ptr() as *const fmi2Byte, bytes.len(), &mut s)
        };
        (st, s)
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        unsafe { fmi2_c_abi::fmi2FreeInstance(self.c) }
    }
}

pub fn cstr(p: *const c_char) -> String {
    unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
}

/// `needle` occurs in `hay` as a whole word (not inside a longer identifier), ASCII case-insensitive.
pub fn has_word(hay: &str, needle: &str) -> bool {
    let h = hay.to_ascii_lowercase();
    let n = needle.to_ascii_lowercase();
    let is_ident = |c: char| c.is_ascii_alphanumeric() || c == '_';
    let mut from = 0;
    while let Some(i) = h[from..].find(&n) {
        let start = from + i;
        let end = start + n.len();
        let before_ok = h[..start].chars().next_back().map_or(true, |c| !is_ident(c));
        let after_ok = h[end..].chars().next().map_or(true, |c| !is_ident(c));
        if before_ok && after_ok {
            return true;
        }
        from = start + 1;
    }
    false
}
