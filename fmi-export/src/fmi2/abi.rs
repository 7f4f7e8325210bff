//! The FMI 2.0 C functions (Co-Simulation and Model Exchange), generic over the model. The FMI
//! 3.0 front-end ([`crate::fmi3::abi`]) calls the ones whose C signature is the same in both
//! versions, and this file's call guard ([`with_instance_of`]). [`export_fmi2!`] instantiates
//! them under the standard's symbol names in an FMU crate.
//!
//! Every function: rejects a null or foreign instance pointer, checks the state machine, checks
//! its pointer arguments, catches any panic (none may cross the C boundary), and reports a
//! failure through the master's logger. A call that returns fmi2Error puts the instance into the
//! Error state, as the standard says.
//!
//! [`export_fmi2!`]: crate::export_fmi2

#![allow(non_upper_case_globals)]

use crate::binding::*;
use crate::description::guid;
use crate::instance::{allowed, Failure, Instance, Interface, Model, Phase, Snapshot};
use crate::logger::Logger;
use crate::values::{Access, Value};
use crate::variables::Kind;
use std::cell::{Cell, RefCell};
use std::ffi::{c_char, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::Once;

const OK: fmi2Status = fmi2Status_fmi2OK;
const ERROR: fmi2Status = fmi2Status_fmi2Error;

use crate::core::status::name as status_name;

fn panic_text(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".into()
    }
}

thread_local! {
    /// Depth of FMI calls on this thread (a model may call back into the master, which may call
    /// another instance).
    static IN_FMI_CALL: Cell<u32> = const { Cell::new(0) };
    /// What the panic hook saw of the last panic inside an FMI call: message and location.
    static PANIC_REPORT: RefCell<Option<String>> = const { RefCell::new(None) };
}

/// Install, once per process (or per copy of this library), a panic hook that keeps panics
/// inside FMI calls off the host's stderr: it records message and location, which the call
/// then reports through the master's logger. Panics elsewhere (a Rust host linking this crate)
/// go to the hook that was installed before.
fn install_panic_hook() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if IN_FMI_CALL.with(|d| d.get()) > 0 {
                let location = info.location().map(|l| format!(" at {}:{}", l.file(), l.line())).unwrap_or_default();
                let report = format!("{}{location}", panic_text(info.payload()));
                PANIC_REPORT.with(|r| *r.borrow_mut() = Some(report));
            } else {
                previous(info)
            }
        }));
    });
}

/// What a panic inside an FMI call left: the hook's report (message, location), or the payload's
/// text; it goes into the master's log.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub(crate) struct PanicReport(String);

/// Run `body` as an FMI call: panics caught, their report (from the hook) returned.
pub(crate) fn guarded<T>(body: impl FnOnce() -> T) -> Result<T, PanicReport> {
    install_panic_hook();
    IN_FMI_CALL.with(|d| d.set(d.get() + 1));
    let result = catch_unwind(AssertUnwindSafe(body));
    IN_FMI_CALL.with(|d| d.set(d.get() - 1));
    result.map_err(|payload| {
        PanicReport(PANIC_REPORT.with(|r| r.borrow_mut().take()).unwrap_or_else(|| panic_text(&*payload)))
    })
}

/// Run `body` on the instance behind `c`: checks, panic guard, logging of failures.
///
/// # Safety
/// `c` must be null or a pointer returned by `instantiate::<M>` and not yet freed.
pub(crate) unsafe fn with_instance<M: Model>(
    c: fmi2Component,
    function: &'static str,
    allowed: u16,
    body: impl FnOnce(&mut Instance<M>) -> Result<fmi2Status, Failure>,
) -> fmi2Status {
    unsafe { with_instance_of::<M>(c, function, None, allowed, body) }
}

/// [`with_instance`] for a function of one interface only: refused, with a logged error, on an
/// instance of the other.
///
/// # Safety
/// As [`with_instance`].
pub(crate) unsafe fn with_instance_of<M: Model>(
    c: fmi2Component,
    function: &'static str,
    interface: Option<Interface>,
    allowed: u16,
    body: impl FnOnce(&mut Instance<M>) -> Result<fmi2Status, Failure>,
) -> fmi2Status {
    if c.is_null() {
        return ERROR;
    }
    let inst = c as *mut Instance<M>;
    // SAFETY: the master passes back the pointer we returned (checked by the magic number).
    let valid = unsafe { (*inst).is_valid() };
    if !valid {
        return ERROR;
    }
    let result = guarded(|| {
        let inst = unsafe { &mut *inst };
        inst.logger.begin_call();
        inst.logger.call(function);
        if let Some(interface) = interface {
            inst.check_interface(function, interface)?;
        }
        inst.check_phase(function, allowed)?;
        body(inst)
    });
    let inst = unsafe { &mut *inst };
    match result {
        // A warning logged during the call makes it return fmi2Warning (see Logger::warning).
        Ok(Ok(status)) if status == OK && inst.logger.warned() => fmi2Status_fmi2Warning,
        Ok(Ok(status)) => status,
        Ok(Err(failure)) => {
            let text = format!("{}: {}", status_name(failure.status), failure.message);
            match failure.status {
                fmi2Status_fmi2Discard => {
                    inst.logger.log(failure.status, crate::logger::Category::StatusDiscard, &text)
                }
                fmi2Status_fmi2Warning => inst.logger.warning(&text),
                _ => {
                    inst.logger.error(&text);
                    inst.phase = Phase::Error;
                }
            }
            failure.status
        }
        Err(panic) => {
            inst.logger.error(&format!(
                "{function}: internal error (panic caught at the FMI boundary): {panic}; the instance is now in state {}",
                inst.api().phase_name(Phase::Error)
            ));
            inst.phase = Phase::Error;
            ERROR
        }
    }
}

/// Slice from a C array, rejecting a null pointer with a message.
pub(crate) unsafe fn slice<'a, T>(p: *const T, n: usize, what: &str, function: &str) -> Result<&'a [T], Failure> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(Failure::error(format!("{function}: {what} is a null pointer with {n} elements")));
    }
    Ok(unsafe { std::slice::from_raw_parts(p, n) })
}

pub(crate) unsafe fn slice_mut<'a, T>(p: *mut T, n: usize, what: &str, function: &str) -> Result<&'a mut [T], Failure> {
    if n == 0 {
        return Ok(&mut []);
    }
    if p.is_null() {
        return Err(Failure::error(format!("{function}: {what} is a null pointer with {n} elements")));
    }
    Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
}

pub(crate) unsafe fn string_arg(p: fmi2String) -> Option<String> {
    if p.is_null() {
        None
    } else {
        Some(unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
    }
}

pub extern "C" fn get_types_platform() -> *const c_char {
    c"default".as_ptr()
}

pub extern "C" fn get_version() -> *const c_char {
    c"2.0".as_ptr()
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
pub unsafe fn instantiate<M: Model>(
    instance_name: fmi2String,
    fmu_type: fmi2Type,
    fmu_guid: fmi2String,
    resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    if functions.is_null() {
        return std::ptr::null_mut();
    }
    let result = guarded(|| {
        let f = unsafe { &*functions };
        let name = unsafe { string_arg(instance_name) };
        let logger = Logger::new(f.logger, f.componentEnvironment, name.as_deref().unwrap_or("?"), logging_on != 0);
        let info = M::info();
        let name = match name {
            Some(n) if !n.is_empty() => n,
            _ => {
                logger.error("fmi2Instantiate: instanceName is null or empty");
                return std::ptr::null_mut();
            }
        };
        let _ = name;
        let interface = match fmu_type {
            fmi2Type_fmi2CoSimulation => Interface::CoSimulation,
            fmi2Type_fmi2ModelExchange if info.model_exchange.is_some() => Interface::ModelExchange,
            fmi2Type_fmi2ModelExchange => {
                logger.error(&format!(
                    "fmi2Instantiate: {} supports only fmi2CoSimulation (fmi2ModelExchange requested)",
                    info.model_identifier
                ));
                return std::ptr::null_mut();
            }
            other => {
                logger.error(&format!(
                    "fmi2Instantiate: fmuType = {other} is neither fmi2ModelExchange (0) nor fmi2CoSimulation (1)"
                ));
                return std::ptr::null_mut();
            }
        };
        let expected = guid(info);
        match unsafe { string_arg(fmu_guid) } {
            Some(g) if g == expected => {}
            other => {
                logger.error(&format!(
                    "fmi2Instantiate: GUID {} does not match this binary's {expected}: modelDescription.xml and binary come from different builds",
                    other.unwrap_or_else(|| "(null)".into())
                ));
                return std::ptr::null_mut();
            }
        }
        let instance = Instance::<M>::new_for(logger, unsafe { string_arg(resource_location) }, interface);
        instance.logger.call("fmi2Instantiate");
        Box::into_raw(Box::new(instance)) as fmi2Component
    });
    result.unwrap_or(std::ptr::null_mut())
}

/// # Safety
/// `c` must be null or a live instance of `M`.
pub unsafe fn free_instance<M: Model>(c: fmi2Component) {
    if c.is_null() {
        return;
    }
    let inst = c as *mut Instance<M>;
    if !unsafe { (*inst).is_valid() } {
        return;
    }
    let _ = guarded(|| {
        let mut boxed = unsafe { Box::from_raw(inst) };
        boxed.logger.call("fmi2FreeInstance");
        // Leave a dead magic behind in case the master uses the pointer again.
        boxed.invalidate();
        drop(boxed);
    });
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn set_debug_logging<M: Model>(
    c: fmi2Component,
    logging_on: fmi2Boolean,
    n: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    unsafe {
        with_instance::<M>(c, "fmi2SetDebugLogging", allowed::SET_DEBUG_LOGGING, |inst| {
            let cats = slice(categories, n, "categories", "fmi2SetDebugLogging")?;
            let mut names = Vec::with_capacity(n);
            for p in cats {
                names.push(string_arg(*p).ok_or_else(|| Failure::error("fmi2SetDebugLogging: a category is null"))?);
            }
            inst.set_debug_logging(logging_on != 0, &names)?;
            Ok(OK)
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn setup_experiment<M: Model>(
    c: fmi2Component,
    tolerance_defined: fmi2Boolean,
    tolerance: f64,
    start: f64,
    stop_defined: fmi2Boolean,
    stop: f64,
) -> fmi2Status {
    unsafe {
        with_instance::<M>(c, "fmi2SetupExperiment", allowed::SETUP_EXPERIMENT, |inst| {
            inst.setup_experiment(
                (tolerance_defined != 0).then_some(tolerance),
                start,
                (stop_defined != 0).then_some(stop),
            )?;
            Ok(OK)
        })
    }
}

macro_rules! simple {
    ($(#[$m:meta])* $fn:ident, $name:literal, $mask:expr, $method:ident) => {
        $(#[$m])*
        /// # Safety
        /// `c` must be null or a live instance of `M`.
        pub unsafe fn $fn<M: Model>(c: fmi2Component) -> fmi2Status {
            unsafe { with_instance::<M>(c, $name, $mask, |inst| inst.$method().map(|_| OK)) }
        }
    };
}

simple!(
    enter_initialization_mode,
    "fmi2EnterInitializationMode",
    allowed::ENTER_INITIALIZATION_MODE,
    enter_initialization_mode
);
simple!(
    exit_initialization_mode,
    "fmi2ExitInitializationMode",
    allowed::EXIT_INITIALIZATION_MODE,
    exit_initialization_mode
);
simple!(terminate, "fmi2Terminate", allowed::TERMINATE, terminate);
simple!(reset, "fmi2Reset", allowed::RESET, reset);

/// FMI 2.0's Real, Integer and Boolean ([`get`], [`set`]); an enumeration is an Integer.
pub struct Real;
pub struct Integer;
pub struct Boolean;

impl Access for Real {
    type Out = f64;
    type In = f64;
    const GET: &'static str = "fmi2GetReal";
    const SET: &'static str = "fmi2SetReal";
    const SET_ALLOWED: u16 = allowed::SET_VALUES;
    const NAME: &'static str = "Real";
    const TYPE_OF: fn(Kind) -> &'static str = Kind::access_type;
    fn read(v: &Value) -> f64 {
        if let Value::Real(x) = v {
            *x
        } else {
            f64::NAN
        }
    }
    fn write(x: f64) -> Value {
        Value::Real(x)
    }
}

impl Access for Integer {
    type Out = i32;
    type In = i32;
    const GET: &'static str = "fmi2GetInteger";
    const SET: &'static str = "fmi2SetInteger";
    const SET_ALLOWED: u16 = allowed::SET_DISCRETE_VALUES;
    const NAME: &'static str = "Integer";
    const TYPE_OF: fn(Kind) -> &'static str = Kind::access_type;
    fn read(v: &Value) -> i32 {
        if let Value::Integer(x) = v {
            *x
        } else {
            0
        }
    }
    fn write(x: i32) -> Value {
        Value::Integer(x)
    }
}

impl Access for Boolean {
    type Out = fmi2Boolean;
    type In = fmi2Boolean;
    const GET: &'static str = "fmi2GetBoolean";
    const SET: &'static str = "fmi2SetBoolean";
    const SET_ALLOWED: u16 = allowed::SET_DISCRETE_VALUES;
    const NAME: &'static str = "Boolean";
    const TYPE_OF: fn(Kind) -> &'static str = Kind::access_type;
    fn read(v: &Value) -> fmi2Boolean {
        matches!(v, Value::Boolean(true)) as fmi2Boolean
    }
    fn write(x: fmi2Boolean) -> Value {
        Value::Boolean(x != 0)
    }
}

/// `fmi2GetReal`, `fmi2GetInteger` or `fmi2GetBoolean`, by `T`.
///
/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn get<M: Model, T: Access>(c: fmi2Component, vr: *const u32, n: usize, value: *mut T::Out) -> fmi2Status {
    unsafe {
        with_instance::<M>(c, T::GET, allowed::GET_VALUES, |inst| {
            let vrs = slice(vr, n, "vr", T::GET)?;
            let out = slice_mut(value, n, "value", T::GET)?;
            inst.get::<T>(vrs, out).map(|_| OK)
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn get_string<M: Model>(c: fmi2Component, vr: *const u32, n: usize, value: *mut fmi2String) -> fmi2Status {
    unsafe {
        with_instance::<M>(c, "fmi2GetString", allowed::GET_VALUES, |inst| {
            let vrs = slice(vr, n, "vr", "fmi2GetString")?;
            let out = slice_mut(value, n, "value", "fmi2GetString")?;
            inst.get_string(vrs, out).map(|_| OK)
        })
    }
}

/// `fmi2SetReal`, `fmi2SetInteger` or `fmi2SetBoolean`, by `T`.
///
/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn set<M: Model, T: Access>(c: fmi2Component, vr: *const u32, n: usize, value: *const T::In) -> fmi2Status {
    unsafe {
        with_instance::<M>(c, T::SET, T::SET_ALLOWED, |inst| {
            let vrs = slice(vr, n, "vr", T::SET)?;
            let v = slice(value, n, "value", T::SET)?;
            inst.set::<T>(vrs, v).map(|_| OK)
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn set_string<M: Model>(c: fmi2Component, vr: *const u32, n: usize, value: *const fmi2String) -> fmi2Status {
    unsafe {
        with_instance::<M>(c, "fmi2SetString", allowed::SET_DISCRETE_VALUES, |inst| {
            let vrs = slice(vr, n, "vr", "fmi2SetString")?;
            let v = slice(value, n, "value", "fmi2SetString")?;
            let mut strings = Vec::with_capacity(n);
            for (i, p) in v.iter().enumerate() {
                strings.push(
                    string_arg(*p)
                        .ok_or_else(|| Failure::error(format!("fmi2SetString: value[{i}] is a null pointer")))?,
                );
            }
            inst.set_string(vrs, strings).map(|_| OK)
        })
    }
}

/// Check an FMU state pointer handed back by the master.
pub(crate) unsafe fn state_ref<'a, M: Model>(
    state: fmi2FMUstate,
    function: &str,
) -> Result<&'a mut Snapshot<M>, Failure> {
    if state.is_null() {
        return Err(Failure::error(format!("{function}: FMUstate is a null pointer")));
    }
    let s = unsafe { &mut *(state as *mut Snapshot<M>) };
    if !s.is_valid() {
        return Err(Failure::error(format!("{function}: FMUstate was not created by this FMU or was freed")));
    }
    Ok(s)
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn get_fmu_state<M: Model>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    unsafe {
        with_instance::<M>(c, "fmi2GetFMUstate", allowed::FMU_STATE, |inst| {
            if state.is_null() {
                return Err(Failure::error("fmi2GetFMUstate: FMUstate* is a null pointer"));
            }
            inst.check_state_access("fmi2GetFMUstate")?;
            let snapshot = inst.get_state();
            if (*state).is_null() {
                *state = Box::into_raw(Box::new(snapshot)) as fmi2FMUstate;
            } else {
                *state_ref::<M>(*state, "fmi2GetFMUstate")? = snapshot;
            }
            Ok(OK)
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn set_fmu_state<M: Model>(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    unsafe {
        with_instance::<M>(c, "fmi2SetFMUstate", allowed::FMU_STATE, |inst| {
            let s = state_ref::<M>(state, "fmi2SetFMUstate")?;
            inst.set_state(s)?;
            Ok(OK)
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn free_fmu_state<M: Model>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    unsafe {
        with_instance::<M>(c, "fmi2FreeFMUstate", allowed::FMU_STATE, |_| {
            if state.is_null() || (*state).is_null() {
                return Ok(OK);
            }
            state_ref::<M>(*state, "fmi2FreeFMUstate")?;
            let mut boxed = Box::from_raw(*state as *mut Snapshot<M>);
            boxed.invalidate();
            drop(boxed);
            *state = std::ptr::null_mut();
            Ok(OK)
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn serialized_fmu_state_size<M: Model>(
    c: fmi2Component,
    state: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    unsafe {
        with_instance::<M>(c, "fmi2SerializedFMUstateSize", allowed::FMU_STATE, |_| {
            let s = state_ref::<M>(state, "fmi2SerializedFMUstateSize")?;
            if size.is_null() {
                return Err(Failure::error("fmi2SerializedFMUstateSize: size is a null pointer"));
            }
            *size = Instance::<M>::serialize(s).len();
            Ok(OK)
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn serialize_fmu_state<M: Model>(
    c: fmi2Component,
    state: fmi2FMUstate,
    out: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    unsafe {
        with_instance::<M>(c, "fmi2SerializeFMUstate", allowed::FMU_STATE, |_| {
            let s = state_ref::<M>(state, "fmi2SerializeFMUstate")?;
            let bytes = Instance::<M>::serialize(s);
            if bytes.len() > size {
                return Err(Failure::error(format!(
                    "fmi2SerializeFMUstate: buffer of {size} bytes is too small, {} needed (see fmi2SerializedFMUstateSize)",
                    bytes.len()
                )));
            }
            let dst = slice_mut(out as *mut u8, bytes.len(), "serializedState", "fmi2SerializeFMUstate")?;
            dst.copy_from_slice(&bytes);
            Ok(OK)
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn deserialize_fmu_state<M: Model>(
    c: fmi2Component,
    data: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    unsafe {
        with_instance::<M>(c, "fmi2DeSerializeFMUstate", allowed::FMU_STATE, |_| {
            if state.is_null() {
                return Err(Failure::error("fmi2DeSerializeFMUstate: FMUstate* is a null pointer"));
            }
            let bytes = slice(data as *const u8, size, "serializedState", "fmi2DeSerializeFMUstate")?;
            let snapshot = Instance::<M>::deserialize(bytes).map_err(|e| Failure::error(e.to_string()))?;
            if (*state).is_null() {
                *state = Box::into_raw(Box::new(snapshot)) as fmi2FMUstate;
            } else {
                *state_ref::<M>(*state, "fmi2DeSerializeFMUstate")? = snapshot;
            }
            Ok(OK)
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn do_step<M: Model>(c: fmi2Component, t: f64, h: f64, _no_set_prior: fmi2Boolean) -> fmi2Status {
    unsafe {
        with_instance_of::<M>(c, "fmi2DoStep", Some(Interface::CoSimulation), allowed::DO_STEP, |inst| {
            inst.do_step(t, h).map(|_| OK)
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn cancel_step<M: Model>(c: fmi2Component) -> fmi2Status {
    unsafe {
        with_instance_of::<M>(c, "fmi2CancelStep", Some(Interface::CoSimulation), allowed::CANCEL_STEP, |_| Ok(OK))
    }
}

/// Functions for capabilities the model description declares absent.
/// # Safety
/// `c` must be null or a live instance of `M`.
pub unsafe fn unsupported<M: Model>(
    c: fmi2Component,
    function: &'static str,
    mask: u16,
    why: &'static str,
) -> fmi2Status {
    unsafe {
        with_instance::<M>(c, function, mask, |_| Err(Failure::error(format!("{function} is not supported: {why}"))))
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn get_status<M: Model>(c: fmi2Component, kind: fmi2StatusKind, value: *mut fmi2Status) -> fmi2Status {
    unsafe {
        with_instance_of::<M>(c, "fmi2GetStatus", Some(Interface::CoSimulation), allowed::GET_STATUS, |_| {
            if value.is_null() {
                return Err(Failure::error("fmi2GetStatus: value is a null pointer"));
            }
            if kind == fmi2StatusKind_fmi2DoStepStatus {
                // fmi2DoStep is synchronous: the last step has completed.
                *value = OK;
                return Ok(OK);
            }
            Err(Failure::discard(format!("fmi2GetStatus: status kind {kind} is not provided")))
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn get_real_status<M: Model>(c: fmi2Component, kind: fmi2StatusKind, value: *mut f64) -> fmi2Status {
    unsafe {
        with_instance_of::<M>(c, "fmi2GetRealStatus", Some(Interface::CoSimulation), allowed::GET_STATUS, |inst| {
            if value.is_null() {
                return Err(Failure::error("fmi2GetRealStatus: value is a null pointer"));
            }
            if kind == fmi2StatusKind_fmi2LastSuccessfulTime {
                *value = inst.last_successful_time();
                return Ok(OK);
            }
            Err(Failure::discard(format!("fmi2GetRealStatus: status kind {kind} is not provided")))
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn get_integer_status<M: Model>(c: fmi2Component, kind: fmi2StatusKind, _value: *mut i32) -> fmi2Status {
    unsafe {
        with_instance_of::<M>(c, "fmi2GetIntegerStatus", Some(Interface::CoSimulation), allowed::GET_STATUS, |_| {
            Err(Failure::discard(format!("fmi2GetIntegerStatus: status kind {kind} is not provided")))
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn get_boolean_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    unsafe {
        with_instance_of::<M>(c, "fmi2GetBooleanStatus", Some(Interface::CoSimulation), allowed::GET_STATUS, |inst| {
            if value.is_null() {
                return Err(Failure::error("fmi2GetBooleanStatus: value is a null pointer"));
            }
            if kind == fmi2StatusKind_fmi2Terminated {
                *value = inst.terminated_by_model() as fmi2Boolean;
                return Ok(OK);
            }
            Err(Failure::discard(format!("fmi2GetBooleanStatus: status kind {kind} is not provided")))
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn get_string_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2String,
) -> fmi2Status {
    unsafe {
        with_instance_of::<M>(c, "fmi2GetStringStatus", Some(Interface::CoSimulation), allowed::GET_STATUS, |_| {
            if value.is_null() {
                return Err(Failure::error("fmi2GetStringStatus: value is a null pointer"));
            }
            if kind == fmi2StatusKind_fmi2PendingStatus {
                *value = c"no asynchronous step in progress".as_ptr();
                return Ok(OK);
            }
            Err(Failure::discard(format!("fmi2GetStringStatus: status kind {kind} is not provided")))
        })
    }
}

// ---- Model Exchange. Each is refused on a co-simulation instance.

const ME: Option<Interface> = Some(Interface::ModelExchange);

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn set_time<M: Model>(c: fmi2Component, time: f64) -> fmi2Status {
    unsafe { with_instance_of::<M>(c, "fmi2SetTime", ME, allowed::SET_TIME, |inst| inst.set_time(time).map(|_| OK)) }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn set_continuous_states<M: Model>(c: fmi2Component, x: *const f64, nx: usize) -> fmi2Status {
    unsafe {
        with_instance_of::<M>(c, "fmi2SetContinuousStates", ME, allowed::SET_CONTINUOUS_STATES, |inst| {
            let x = slice(x, nx, "x", "fmi2SetContinuousStates")?;
            inst.set_continuous_states(x).map(|_| OK)
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn enter_event_mode<M: Model>(c: fmi2Component) -> fmi2Status {
    unsafe {
        with_instance_of::<M>(c, "fmi2EnterEventMode", ME, allowed::ENTER_EVENT_MODE, |inst| {
            inst.enter_event_mode().map(|_| OK)
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn new_discrete_states<M: Model>(c: fmi2Component, info: *mut fmi2EventInfo) -> fmi2Status {
    unsafe {
        with_instance_of::<M>(c, "fmi2NewDiscreteStates", ME, allowed::NEW_DISCRETE_STATES, |inst| {
            if info.is_null() {
                return Err(Failure::error("fmi2NewDiscreteStates: fmi2EventInfo* is a null pointer"));
            }
            let e = inst.new_discrete_states()?;
            *info = fmi2EventInfo {
                newDiscreteStatesNeeded: e.new_discrete_states_needed as fmi2Boolean,
                terminateSimulation: e.terminate_simulation as fmi2Boolean,
                nominalsOfContinuousStatesChanged: e.nominals_changed as fmi2Boolean,
                valuesOfContinuousStatesChanged: e.values_of_continuous_states_changed as fmi2Boolean,
                nextEventTimeDefined: e.next_event_time.is_some() as fmi2Boolean,
                nextEventTime: e.next_event_time.unwrap_or(0.0),
            };
            Ok(OK)
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn enter_continuous_time_mode<M: Model>(c: fmi2Component) -> fmi2Status {
    unsafe {
        with_instance_of::<M>(c, "fmi2EnterContinuousTimeMode", ME, allowed::ENTER_CONTINUOUS_TIME_MODE, |inst| {
            inst.enter_continuous_time_mode().map(|_| OK)
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn completed_integrator_step<M: Model>(
    c: fmi2Component,
    _no_set_prior: fmi2Boolean,
    enter_event_mode: *mut fmi2Boolean,
    terminate_simulation: *mut fmi2Boolean,
) -> fmi2Status {
    unsafe {
        with_instance_of::<M>(c, "fmi2CompletedIntegratorStep", ME, allowed::COMPLETED_INTEGRATOR_STEP, |inst| {
            if enter_event_mode.is_null() || terminate_simulation.is_null() {
                return Err(Failure::error(
                    "fmi2CompletedIntegratorStep: enterEventMode or terminateSimulation is a null pointer",
                ));
            }
            let (enter, terminate) = inst.completed_integrator_step()?;
            *enter_event_mode = enter as fmi2Boolean;
            *terminate_simulation = terminate as fmi2Boolean;
            Ok(OK)
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn get_derivatives<M: Model>(c: fmi2Component, dx: *mut f64, nx: usize) -> fmi2Status {
    unsafe {
        with_instance_of::<M>(c, "fmi2GetDerivatives", ME, allowed::GET_DERIVATIVES, |inst| {
            let dx = slice_mut(dx, nx, "derivatives", "fmi2GetDerivatives")?;
            inst.get_derivatives(dx).map(|_| OK)
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn get_event_indicators<M: Model>(c: fmi2Component, z: *mut f64, ni: usize) -> fmi2Status {
    unsafe {
        with_instance_of::<M>(c, "fmi2GetEventIndicators", ME, allowed::GET_EVENT_INDICATORS, |inst| {
            let z = slice_mut(z, ni, "eventIndicators", "fmi2GetEventIndicators")?;
            inst.get_event_indicators(z).map(|_| OK)
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn get_continuous_states<M: Model>(c: fmi2Component, x: *mut f64, nx: usize) -> fmi2Status {
    unsafe {
        with_instance_of::<M>(c, "fmi2GetContinuousStates", ME, allowed::GET_CONTINUOUS_STATES, |inst| {
            let x = slice_mut(x, nx, "x", "fmi2GetContinuousStates")?;
            inst.get_continuous_states(x).map(|_| OK)
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn get_nominals_of_continuous_states<M: Model>(c: fmi2Component, x: *mut f64, nx: usize) -> fmi2Status {
    unsafe {
        with_instance_of::<M>(c, "fmi2GetNominalsOfContinuousStates", ME, allowed::GET_NOMINALS, |inst| {
            let x = slice_mut(x, nx, "x_nominal", "fmi2GetNominalsOfContinuousStates")?;
            inst.get_nominals(x).map(|_| OK)
        })
    }
}

/// Export the FMI 2.0 C functions for model type `$model`.
#[macro_export]
macro_rules! export_fmi2 {
    ($model:ty) => {
        pub mod fmi2_c_abi {
            #![allow(non_snake_case, clippy::missing_safety_doc)]
            use super::*;
            use $crate::abi;
            use $crate::binding::*;
            use $crate::instance::allowed;
            type M = $model;

            #[no_mangle]
            pub extern "C" fn fmi2GetTypesPlatform() -> *const ::std::ffi::c_char {
                abi::get_types_platform()
            }
            #[no_mangle]
            pub extern "C" fn fmi2GetVersion() -> *const ::std::ffi::c_char {
                abi::get_version()
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetDebugLogging(
                c: fmi2Component,
                on: fmi2Boolean,
                n: usize,
                cats: *const fmi2String,
            ) -> fmi2Status {
                unsafe { abi::set_debug_logging::<M>(c, on, n, cats) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Instantiate(
                name: fmi2String,
                ty: fmi2Type,
                guid: fmi2String,
                res: fmi2String,
                f: *const fmi2CallbackFunctions,
                visible: fmi2Boolean,
                on: fmi2Boolean,
            ) -> fmi2Component {
                unsafe { abi::instantiate::<M>(name, ty, guid, res, f, visible, on) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
                unsafe { abi::free_instance::<M>(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetupExperiment(
                c: fmi2Component,
                td: fmi2Boolean,
                tol: fmi2Real,
                start: fmi2Real,
                sd: fmi2Boolean,
                stop: fmi2Real,
            ) -> fmi2Status {
                unsafe { abi::setup_experiment::<M>(c, td, tol, start, sd, stop) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
                unsafe { abi::enter_initialization_mode::<M>(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
                unsafe { abi::exit_initialization_mode::<M>(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
                unsafe { abi::terminate::<M>(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
                unsafe { abi::reset::<M>(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetReal(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *mut fmi2Real,
            ) -> fmi2Status {
                unsafe { abi::get::<M, abi::Real>(c, vr, n, v) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetInteger(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *mut fmi2Integer,
            ) -> fmi2Status {
                unsafe { abi::get::<M, abi::Integer>(c, vr, n, v) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetBoolean(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *mut fmi2Boolean,
            ) -> fmi2Status {
                unsafe { abi::get::<M, abi::Boolean>(c, vr, n, v) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetString(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *mut fmi2String,
            ) -> fmi2Status {
                unsafe { abi::get_string::<M>(c, vr, n, v) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetReal(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *const fmi2Real,
            ) -> fmi2Status {
                unsafe { abi::set::<M, abi::Real>(c, vr, n, v) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetInteger(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *const fmi2Integer,
            ) -> fmi2Status {
                unsafe { abi::set::<M, abi::Integer>(c, vr, n, v) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetBoolean(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *const fmi2Boolean,
            ) -> fmi2Status {
                unsafe { abi::set::<M, abi::Boolean>(c, vr, n, v) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetString(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *const fmi2String,
            ) -> fmi2Status {
                unsafe { abi::set_string::<M>(c, vr, n, v) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetFMUstate(c: fmi2Component, s: *mut fmi2FMUstate) -> fmi2Status {
                unsafe { abi::get_fmu_state::<M>(c, s) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, s: fmi2FMUstate) -> fmi2Status {
                unsafe { abi::set_fmu_state::<M>(c, s) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeFMUstate(c: fmi2Component, s: *mut fmi2FMUstate) -> fmi2Status {
                unsafe { abi::free_fmu_state::<M>(c, s) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
                c: fmi2Component,
                s: fmi2FMUstate,
                size: *mut usize,
            ) -> fmi2Status {
                unsafe { abi::serialized_fmu_state_size::<M>(c, s, size) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SerializeFMUstate(
                c: fmi2Component,
                s: fmi2FMUstate,
                out: *mut fmi2Byte,
                size: usize,
            ) -> fmi2Status {
                unsafe { abi::serialize_fmu_state::<M>(c, s, out, size) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
                c: fmi2Component,
                data: *const fmi2Byte,
                size: usize,
                s: *mut fmi2FMUstate,
            ) -> fmi2Status {
                unsafe { abi::deserialize_fmu_state::<M>(c, data, size, s) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
                c: fmi2Component,
                _u: *const fmi2ValueReference,
                _nu: usize,
                _k: *const fmi2ValueReference,
                _nk: usize,
                _dk: *const fmi2Real,
                _du: *mut fmi2Real,
            ) -> fmi2Status {
                unsafe {
                    abi::unsupported::<M>(
                        c,
                        "fmi2GetDirectionalDerivative",
                        allowed::DIRECTIONAL_DERIVATIVE,
                        "providesDirectionalDerivative is false",
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
                c: fmi2Component,
                _vr: *const fmi2ValueReference,
                _n: usize,
                _o: *const fmi2Integer,
                _v: *const fmi2Real,
            ) -> fmi2Status {
                unsafe {
                    abi::unsupported::<M>(
                        c,
                        "fmi2SetRealInputDerivatives",
                        allowed::SET_INPUT_DERIVATIVES,
                        "canInterpolateInputs is false",
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
                c: fmi2Component,
                _vr: *const fmi2ValueReference,
                _n: usize,
                _o: *const fmi2Integer,
                _v: *mut fmi2Real,
            ) -> fmi2Status {
                unsafe {
                    abi::unsupported::<M>(
                        c,
                        "fmi2GetRealOutputDerivatives",
                        allowed::GET_OUTPUT_DERIVATIVES,
                        "maxOutputDerivativeOrder is 0",
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetTime(c: fmi2Component, t: fmi2Real) -> fmi2Status {
                unsafe { abi::set_time::<M>(c, t) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetContinuousStates(
                c: fmi2Component,
                x: *const fmi2Real,
                nx: usize,
            ) -> fmi2Status {
                unsafe { abi::set_continuous_states::<M>(c, x, nx) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2EnterEventMode(c: fmi2Component) -> fmi2Status {
                unsafe { abi::enter_event_mode::<M>(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2NewDiscreteStates(c: fmi2Component, info: *mut fmi2EventInfo) -> fmi2Status {
                unsafe { abi::new_discrete_states::<M>(c, info) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2EnterContinuousTimeMode(c: fmi2Component) -> fmi2Status {
                unsafe { abi::enter_continuous_time_mode::<M>(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2CompletedIntegratorStep(
                c: fmi2Component,
                no_prior: fmi2Boolean,
                enter: *mut fmi2Boolean,
                term: *mut fmi2Boolean,
            ) -> fmi2Status {
                unsafe { abi::completed_integrator_step::<M>(c, no_prior, enter, term) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetDerivatives(c: fmi2Component, dx: *mut fmi2Real, nx: usize) -> fmi2Status {
                unsafe { abi::get_derivatives::<M>(c, dx, nx) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetEventIndicators(
                c: fmi2Component,
                z: *mut fmi2Real,
                ni: usize,
            ) -> fmi2Status {
                unsafe { abi::get_event_indicators::<M>(c, z, ni) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetContinuousStates(
                c: fmi2Component,
                x: *mut fmi2Real,
                nx: usize,
            ) -> fmi2Status {
                unsafe { abi::get_continuous_states::<M>(c, x, nx) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetNominalsOfContinuousStates(
                c: fmi2Component,
                x: *mut fmi2Real,
                nx: usize,
            ) -> fmi2Status {
                unsafe { abi::get_nominals_of_continuous_states::<M>(c, x, nx) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2DoStep(
                c: fmi2Component,
                t: fmi2Real,
                h: fmi2Real,
                no_prior: fmi2Boolean,
            ) -> fmi2Status {
                unsafe { abi::do_step::<M>(c, t, h, no_prior) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
                unsafe { abi::cancel_step::<M>(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetStatus(
                c: fmi2Component,
                k: fmi2StatusKind,
                v: *mut fmi2Status,
            ) -> fmi2Status {
                unsafe { abi::get_status::<M>(c, k, v) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetRealStatus(
                c: fmi2Component,
                k: fmi2StatusKind,
                v: *mut fmi2Real,
            ) -> fmi2Status {
                unsafe { abi::get_real_status::<M>(c, k, v) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetIntegerStatus(
                c: fmi2Component,
                k: fmi2StatusKind,
                v: *mut fmi2Integer,
            ) -> fmi2Status {
                unsafe { abi::get_integer_status::<M>(c, k, v) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetBooleanStatus(
                c: fmi2Component,
                k: fmi2StatusKind,
                v: *mut fmi2Boolean,
            ) -> fmi2Status {
                unsafe { abi::get_boolean_status::<M>(c, k, v) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetStringStatus(
                c: fmi2Component,
                k: fmi2StatusKind,
                v: *mut fmi2String,
            ) -> fmi2Status {
                unsafe { abi::get_string_status::<M>(c, k, v) }
            }
        }
    };
}
