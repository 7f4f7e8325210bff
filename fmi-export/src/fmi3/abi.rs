//! The FMI 3.0 C functions (Co-Simulation and Model Exchange), generic over the model.
//! [`export_fmi3!`] instantiates them under the standard's symbol names in an FMU crate.
//!
//! Each function does what its FMI 2.0 counterpart does (the same call guard, state machine,
//! argument checks and core): where the C signature is the same in both versions, the FMI 2.0
//! function is called as it is. What FMI 3.0 adds: instantiation per interface with the
//! instantiation token, the independent `time` and the event-indicator variables, typed
//! access (Float64, Int32, Int64 for enumerations, C `bool`), fmi3DoStep's out-arguments,
//! fmi3UpdateDiscreteStates, and a refusal with a logged error for every function of a
//! capability the description declares absent (clocks, Scheduled Execution, configuration
//! mode, derivatives, other numeric types).
//!
//! [`export_fmi3!`]: crate::export_fmi3

use super::binding::*;
use super::description::instantiation_token;
use super::{event_indicator_vr, time_vr};
use crate::abi::{self as fmi2, slice, slice_mut, string_arg, with_instance, with_instance_of};
use crate::core::Api;
use crate::instance::{allowed, Failure, Instance, Interface, Model};
use crate::logger::Logger;
use crate::state::StateError;
use crate::values::{Access, Value};
use crate::variables::Kind;
use std::ffi::c_char;

const OK: fmi3Status = fmi3OK;
const ME: Option<Interface> = Some(Interface::ModelExchange);
const CS: Option<Interface> = Some(Interface::CoSimulation);

pub extern "C" fn get_version() -> *const c_char {
    c"3.0".as_ptr()
}

/// What an FMI 3.0 instantiation needs beyond the interface: the checks of name and token.
#[allow(clippy::too_many_arguments)]
unsafe fn instantiate<M: Model>(
    function: &str,
    interface: Interface,
    instance_name: fmi3String,
    token: fmi3String,
    resource_path: fmi3String,
    logging_on: bool,
    environment: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
    more_checks: impl FnOnce(&Logger) -> bool,
) -> fmi3Instance {
    let result = crate::abi::guarded(|| {
        let name = unsafe { string_arg(instance_name) };
        let logger = Logger::new_fmi3(log_message, environment, name.as_deref().unwrap_or("?"), logging_on);
        let info = M::info();
        if matches!(name.as_deref(), None | Some("")) {
            logger.error(&format!("{function}: instanceName is null or empty"));
            return std::ptr::null_mut();
        }
        if interface == Interface::ModelExchange && info.model_exchange.is_none() {
            logger.error(&format!("{function}: {} provides no Model Exchange", info.model_identifier));
            return std::ptr::null_mut();
        }
        let expected = instantiation_token(info);
        match unsafe { string_arg(token) } {
            Some(t) if t == expected => {}
            other => {
                logger.error(&format!(
                    "{function}: instantiationToken {} does not match this binary's {expected}: modelDescription.xml \
                     and binary come from different builds",
                    other.unwrap_or_else(|| "(null)".into())
                ));
                return std::ptr::null_mut();
            }
        }
        if !more_checks(&logger) {
            return std::ptr::null_mut();
        }
        let instance = Instance::<M>::new_with(Api::Fmi3, logger, unsafe { string_arg(resource_path) }, interface);
        instance.logger.call(function);
        Box::into_raw(Box::new(instance)) as fmi3Instance
    });
    result.unwrap_or(std::ptr::null_mut())
}

/// # Safety
/// FMI 3.0 arguments.
#[allow(clippy::too_many_arguments)]
pub unsafe fn instantiate_model_exchange<M: Model>(
    instance_name: fmi3String,
    token: fmi3String,
    resource_path: fmi3String,
    _visible: fmi3Boolean,
    logging_on: fmi3Boolean,
    environment: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
) -> fmi3Instance {
    unsafe {
        instantiate::<M>(
            "fmi3InstantiateModelExchange",
            Interface::ModelExchange,
            instance_name,
            token,
            resource_path,
            logging_on,
            environment,
            log_message,
            |_| true,
        )
    }
}

/// # Safety
/// FMI 3.0 arguments.
#[allow(clippy::too_many_arguments)]
pub unsafe fn instantiate_co_simulation<M: Model>(
    instance_name: fmi3String,
    token: fmi3String,
    resource_path: fmi3String,
    _visible: fmi3Boolean,
    logging_on: fmi3Boolean,
    event_mode_used: fmi3Boolean,
    _early_return_allowed: fmi3Boolean,
    _required_intermediate_variables: *const fmi3ValueReference,
    n_required_intermediate_variables: usize,
    environment: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
    _intermediate_update: fmi3IntermediateUpdateCallback,
) -> fmi3Instance {
    const F: &str = "fmi3InstantiateCoSimulation";
    unsafe {
        instantiate::<M>(
            F,
            Interface::CoSimulation,
            instance_name,
            token,
            resource_path,
            logging_on,
            environment,
            log_message,
            |logger| {
                // hasEventMode is false: the internal events are handled inside fmi3DoStep.
                if event_mode_used {
                    logger.error(&format!("{F}: eventModeUsed is true, but this FMU declares hasEventMode=\"false\""));
                    return false;
                }
                // earlyReturnAllowed needs no refusal: the FMU never returns early.
                if n_required_intermediate_variables != 0 {
                    logger.error(&format!(
                        "{F}: {n_required_intermediate_variables} requiredIntermediateVariables given, but this FMU \
                         provides no intermediate update"
                    ));
                    return false;
                }
                true
            },
        )
    }
}

/// # Safety
/// FMI 3.0 arguments.
#[allow(clippy::too_many_arguments)]
pub unsafe fn instantiate_scheduled_execution<M: Model>(
    instance_name: fmi3String,
    _token: fmi3String,
    _resource_path: fmi3String,
    _visible: fmi3Boolean,
    _logging_on: fmi3Boolean,
    environment: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
) -> fmi3Instance {
    let _ = crate::abi::guarded(|| {
        let name = unsafe { string_arg(instance_name) }.unwrap_or_else(|| "?".into());
        Logger::new_fmi3(log_message, environment, &name, false).error(&format!(
            "fmi3InstantiateScheduledExecution: {} provides Co-Simulation and Model Exchange, not Scheduled Execution",
            M::info().model_identifier
        ));
    });
    std::ptr::null_mut()
}

/// # Safety
/// FMI 3.0 arguments.
pub unsafe fn set_debug_logging<M: Model>(
    c: fmi3Instance,
    logging_on: fmi3Boolean,
    n: usize,
    categories: *const fmi3String,
) -> fmi3Status {
    unsafe { fmi2::set_debug_logging::<M>(c, logging_on as i32, n, categories) }
}

/// # Safety
/// FMI 3.0 arguments.
pub unsafe fn enter_initialization_mode<M: Model>(
    c: fmi3Instance,
    tolerance_defined: fmi3Boolean,
    tolerance: f64,
    start: f64,
    stop_defined: fmi3Boolean,
    stop: f64,
) -> fmi3Status {
    unsafe {
        with_instance::<M>(c, "fmi3EnterInitializationMode", allowed::ENTER_INITIALIZATION_MODE, |inst| {
            inst.setup_experiment(tolerance_defined.then_some(tolerance), start, stop_defined.then_some(stop))?;
            inst.enter_initialization_mode()?;
            Ok(OK)
        })
    }
}

/// The FMU has no arrays: one value per value reference.
fn check_n_values(function: &str, n_vr: usize, n_values: usize) -> Result<(), Failure> {
    if n_vr == n_values {
        return Ok(());
    }
    Err(Failure::error(format!(
        "{function}: nValues = {n_values}, but the {n_vr} value references name scalars only (this FMU has no arrays)"
    )))
}

/// A getter or setter of a type the FMU declares no variable of.
///
/// # Safety
/// `c` must be null or a live instance of `M`; `vr` points to `n` value references.
pub unsafe fn no_variable_of_type<M: Model>(
    c: fmi3Instance,
    function: &'static str,
    mask: u16,
    type_name: &'static str,
    vr: *const fmi3ValueReference,
    n: usize,
) -> fmi3Status {
    unsafe {
        with_instance::<M>(c, function, mask, |_| {
            let vrs = slice(vr, n, "valueReferences", function)?;
            match vrs.first() {
                None => Ok(OK),
                Some(vr) => Err(Failure::error(format!(
                    "{function}: value reference {vr} is not a {type_name} variable (this FMU declares none of that type)"
                ))),
            }
        })
    }
}

/// FMI 3.0's Float64, Int32, Int64 and Boolean ([`get`], [`set`]): an Integer is an Int32, an
/// enumeration an Int64 (section 2.2.7).
pub struct Float64;
pub struct Int32;
pub struct Int64;
pub struct Boolean;

/// What an FMI 3.0 type adds to [`Access`]: variables after the declared ones (Float64's `time`
/// and event indicators) and values that no variable of the type can hold (Int64's).
pub trait Fmi3Access: Access {
    /// Read `vrs`, of which some lie after the declared variables: for a type with no such
    /// variables, the same refusal of an unknown value reference as for any other.
    fn get_after_declared<M: Model>(inst: &mut Instance<M>, vrs: &[u32], out: &mut [Self::Out]) -> Result<(), Failure> {
        inst.get::<Self>(vrs, out)
    }
    /// Refuse a value to be set that [`Access::write`] cannot store.
    fn check_value<M: Model>(_vr: u32, _x: Self::In) -> Result<(), Failure> {
        Ok(())
    }
}

impl Access for Float64 {
    type Out = f64;
    type In = f64;
    const GET: &'static str = "fmi3GetFloat64";
    const SET: &'static str = "fmi3SetFloat64";
    const SET_ALLOWED: u16 = allowed::SET_VALUES;
    const NAME: &'static str = "Float64";
    const TYPE_OF: fn(Kind) -> &'static str = Kind::fmi3_access_type;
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

impl Fmi3Access for Float64 {
    // time and the event indicators exist in FMI 3.0 only: one value reference at a time.
    fn get_after_declared<M: Model>(inst: &mut Instance<M>, vrs: &[u32], out: &mut [f64]) -> Result<(), Failure> {
        const F: &str = Float64::GET;
        let declared = M::info().variables.len() as u32;
        let mut indicators: Option<Vec<f64>> = None;
        for (vr, o) in vrs.iter().zip(out.iter_mut()) {
            if *vr < declared {
                inst.get::<Self>(&[*vr], std::slice::from_mut(o))?;
            } else if *vr == time_vr(M::info()) {
                *o = inst.time();
            } else if let Some(i) = (0..inst.event_indicator_count()).find(|i| event_indicator_vr(M::info(), *i) == *vr)
            {
                // Readable on a Co-Simulation instance too: "fmi3Get{VariableType} returns
                // values for all variables" (FMI 3.0 section 4.2; fmusim reads every one).
                if indicators.is_none() {
                    let mut z = vec![0.0; inst.event_indicator_count()];
                    inst.get_event_indicators(&mut z)?;
                    indicators = Some(z);
                }
                *o = indicators.as_ref().map_or(f64::NAN, |z| z[i]);
            } else {
                return Err(Failure::error(format!(
                    "{F}: unknown value reference {vr} (this FMU has value references 0 to {})",
                    event_indicator_vr(M::info(), inst.event_indicator_count()) - 1
                )));
            }
        }
        Ok(())
    }
}

impl Access for Int32 {
    type Out = i32;
    type In = i32;
    const GET: &'static str = "fmi3GetInt32";
    const SET: &'static str = "fmi3SetInt32";
    const SET_ALLOWED: u16 = allowed::SET_VALUES;
    const NAME: &'static str = "Int32";
    const TYPE_OF: fn(Kind) -> &'static str = Kind::fmi3_access_type;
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

impl Fmi3Access for Int32 {}

impl Access for Int64 {
    type Out = i64;
    type In = i64;
    const GET: &'static str = "fmi3GetInt64";
    const SET: &'static str = "fmi3SetInt64";
    const SET_ALLOWED: u16 = allowed::SET_VALUES;
    const NAME: &'static str = "Int64";
    const TYPE_OF: fn(Kind) -> &'static str = Kind::fmi3_access_type;
    fn read(v: &Value) -> i64 {
        if let Value::Integer(x) = v {
            *x as i64
        } else {
            0
        }
    }
    /// Only after [`Fmi3Access::check_value`]: the enumerations' items are 32-bit values.
    fn write(x: i64) -> Value {
        Value::Integer(x as i32)
    }
}

impl Fmi3Access for Int64 {
    fn check_value<M: Model>(vr: u32, x: i64) -> Result<(), Failure> {
        // Out of i32's range is no item of any enumeration here: say so with the value.
        if i32::try_from(x).is_ok() {
            return Ok(());
        }
        let name = M::info().variable(vr).map_or("?", |v| v.name);
        Err(Failure::error(format!("{}: {name} = {x} is no item of its enumeration (value reference {vr})", Self::SET)))
    }
}

impl Access for Boolean {
    type Out = fmi3Boolean;
    type In = u8;
    const GET: &'static str = "fmi3GetBoolean";
    const SET: &'static str = "fmi3SetBoolean";
    const SET_ALLOWED: u16 = allowed::SET_VALUES;
    const NAME: &'static str = "Boolean";
    const TYPE_OF: fn(Kind) -> &'static str = Kind::fmi3_access_type;
    fn read(v: &Value) -> bool {
        matches!(v, Value::Boolean(true))
    }
    fn write(x: u8) -> Value {
        Value::Boolean(x != 0)
    }
}

impl Fmi3Access for Boolean {}

/// `fmi3GetFloat64`, `fmi3GetInt32`, `fmi3GetInt64` or `fmi3GetBoolean`, by `T`.
///
/// # Safety
/// FMI 3.0 arguments.
pub unsafe fn get<M: Model, T: Fmi3Access>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    n_vr: usize,
    value: *mut T::Out,
    n_values: usize,
) -> fmi3Status {
    unsafe {
        with_instance::<M>(c, T::GET, allowed::GET_VALUES, |inst| {
            check_n_values(T::GET, n_vr, n_values)?;
            let vrs = slice(vr, n_vr, "valueReferences", T::GET)?;
            let out = slice_mut(value, n_vr, "values", T::GET)?;
            let declared = M::info().variables.len() as u32;
            if vrs.iter().all(|vr| *vr < declared) {
                inst.get::<T>(vrs, out)?;
            } else {
                T::get_after_declared(inst, vrs, out)?;
            }
            Ok(OK)
        })
    }
}

/// # Safety
/// FMI 3.0 arguments.
pub unsafe fn get_string<M: Model>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    n_vr: usize,
    value: *mut fmi3String,
    n_values: usize,
) -> fmi3Status {
    const F: &str = "fmi3GetString";
    unsafe {
        with_instance::<M>(c, F, allowed::GET_VALUES, |inst| {
            check_n_values(F, n_vr, n_values)?;
            let vrs = slice(vr, n_vr, "valueReferences", F)?;
            let out = slice_mut(value, n_vr, "values", F)?;
            inst.get_typed(F, "String", Kind::fmi3_access_type, vrs, out, |v| {
                if let Value::String(s) = v {
                    s.as_ptr()
                } else {
                    c"".as_ptr()
                }
            })?;
            Ok(OK)
        })
    }
}

/// `time` and the event indicators are computed, never set.
fn check_not_computed<M: Model>(function: &str, vrs: &[u32]) -> Result<(), Failure> {
    let info = M::info();
    match vrs.iter().find(|vr| **vr >= time_vr(info)) {
        Some(vr) if *vr == time_vr(info) => Err(Failure::error(format!(
            "{function}: time (value reference {vr}) is the independent variable: it advances through \
             fmi3EnterInitializationMode's startTime, fmi3DoStep and fmi3SetTime"
        ))),
        Some(vr) => Err(Failure::error(format!(
            "{function}: value reference {vr} is no settable variable (this FMU has value references 0 to {} to set)",
            time_vr(info) - 1
        ))),
        None => Ok(()),
    }
}

/// `fmi3SetFloat64`, `fmi3SetInt32`, `fmi3SetInt64` or `fmi3SetBoolean`, by `T`.
///
/// # Safety
/// FMI 3.0 arguments.
pub unsafe fn set<M: Model, T: Fmi3Access>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    n_vr: usize,
    value: *const T::Out,
    n_values: usize,
) -> fmi3Status {
    // The master's array is read as `In` (a byte for a C bool): the same size and alignment.
    const { assert!(size_of::<T::Out>() == size_of::<T::In>() && align_of::<T::Out>() == align_of::<T::In>()) };
    unsafe {
        with_instance::<M>(c, T::SET, T::SET_ALLOWED, |inst| {
            check_n_values(T::SET, n_vr, n_values)?;
            let vrs = slice(vr, n_vr, "valueReferences", T::SET)?;
            check_not_computed::<M>(T::SET, vrs)?;
            let v = slice(value.cast::<T::In>(), n_vr, "values", T::SET)?;
            for (vr, x) in vrs.iter().zip(v) {
                T::check_value::<M>(*vr, *x)?;
            }
            inst.set::<T>(vrs, v)?;
            Ok(OK)
        })
    }
}

/// # Safety
/// FMI 3.0 arguments.
pub unsafe fn set_string<M: Model>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    n_vr: usize,
    value: *const fmi3String,
    n_values: usize,
) -> fmi3Status {
    const F: &str = "fmi3SetString";
    unsafe {
        with_instance::<M>(c, F, allowed::SET_VALUES, |inst| {
            check_n_values(F, n_vr, n_values)?;
            let vrs = slice(vr, n_vr, "valueReferences", F)?;
            check_not_computed::<M>(F, vrs)?;
            let v = slice(value, n_vr, "values", F)?;
            let mut strings = Vec::with_capacity(n_vr);
            for (i, p) in v.iter().enumerate() {
                strings
                    .push(string_arg(*p).ok_or_else(|| Failure::error(format!("{F}: values[{i}] is a null pointer")))?);
            }
            inst.set_typed(F, "String", Kind::fmi3_access_type, vrs, &strings, |s: String| Value::string(&s))?;
            Ok(OK)
        })
    }
}

/// # Safety
/// FMI 3.0 arguments.
pub unsafe fn deserialize_fmu_state<M: Model>(
    c: fmi3Instance,
    data: *const fmi3Byte,
    size: usize,
    state: *mut fmi3FMUState,
) -> fmi3Status {
    const F: &str = "fmi3DeserializeFMUState";
    unsafe {
        with_instance::<M>(c, F, allowed::FMU_STATE, |_| {
            if state.is_null() {
                return Err(Failure::error(format!("{F}: FMUState* is a null pointer")));
            }
            let bytes = slice(data, size, "serializedState", F)?;
            let snapshot = Instance::<M>::deserialize_for(Api::Fmi3, bytes).map_err(|e| match e {
                // The core's message says GUID, FMI 2.0's word for the token.
                StateError::OtherFmu { theirs, model, ours } => Failure::error(format!(
                    "{F}: state was saved by an FMU with instantiationToken {theirs}, this is {model} {ours}"
                )),
                e => Failure::error(e.to_string()),
            })?;
            if (*state).is_null() {
                *state = Box::into_raw(Box::new(snapshot)) as fmi3FMUState;
            } else {
                *crate::abi::state_ref::<M>(*state, F)? = snapshot;
            }
            Ok(OK)
        })
    }
}

/// # Safety
/// FMI 3.0 arguments.
#[allow(clippy::too_many_arguments)]
pub unsafe fn do_step<M: Model>(
    c: fmi3Instance,
    t: f64,
    h: f64,
    _no_set_prior: fmi3Boolean,
    event_handling_needed: *mut fmi3Boolean,
    terminate_simulation: *mut fmi3Boolean,
    early_return: *mut fmi3Boolean,
    last_successful_time: *mut f64,
) -> fmi3Status {
    const F: &str = "fmi3DoStep";
    unsafe {
        with_instance_of::<M>(c, F, CS, allowed::DO_STEP, |inst| {
            if event_handling_needed.is_null()
                || terminate_simulation.is_null()
                || early_return.is_null()
                || last_successful_time.is_null()
            {
                return Err(Failure::error(format!(
                    "{F}: eventHandlingNeeded, terminateSimulation, earlyReturn or lastSuccessfulTime is a null pointer"
                )));
            }
            let result = inst.do_step(t, h);
            // The out-arguments are written on a discarded step too: the master reads where it ended.
            *event_handling_needed = false;
            *early_return = false;
            *terminate_simulation = inst.terminated_by_model();
            *last_successful_time = inst.last_successful_time();
            result.map(|_| OK)
        })
    }
}

/// # Safety
/// FMI 3.0 arguments.
#[allow(clippy::too_many_arguments)]
pub unsafe fn update_discrete_states<M: Model>(
    c: fmi3Instance,
    discrete_states_need_update: *mut fmi3Boolean,
    terminate_simulation: *mut fmi3Boolean,
    nominals_changed: *mut fmi3Boolean,
    values_changed: *mut fmi3Boolean,
    next_event_time_defined: *mut fmi3Boolean,
    next_event_time: *mut f64,
) -> fmi3Status {
    const F: &str = "fmi3UpdateDiscreteStates";
    unsafe {
        with_instance_of::<M>(c, F, ME, allowed::NEW_DISCRETE_STATES, |inst| {
            let outs = [
                discrete_states_need_update,
                terminate_simulation,
                nominals_changed,
                values_changed,
                next_event_time_defined,
            ];
            if outs.iter().any(|p| p.is_null()) || next_event_time.is_null() {
                return Err(Failure::error(format!("{F}: an out-argument is a null pointer")));
            }
            let e = inst.new_discrete_states()?;
            *discrete_states_need_update = e.new_discrete_states_needed;
            *terminate_simulation = e.terminate_simulation;
            *nominals_changed = e.nominals_changed;
            *values_changed = e.values_of_continuous_states_changed;
            *next_event_time_defined = e.next_event_time.is_some();
            *next_event_time = e.next_event_time.unwrap_or(0.0);
            Ok(OK)
        })
    }
}

/// # Safety
/// FMI 3.0 arguments.
pub unsafe fn completed_integrator_step<M: Model>(
    c: fmi3Instance,
    _no_set_prior: fmi3Boolean,
    enter_event_mode: *mut fmi3Boolean,
    terminate_simulation: *mut fmi3Boolean,
) -> fmi3Status {
    const F: &str = "fmi3CompletedIntegratorStep";
    unsafe {
        with_instance_of::<M>(c, F, ME, allowed::COMPLETED_INTEGRATOR_STEP, |inst| {
            if enter_event_mode.is_null() || terminate_simulation.is_null() {
                return Err(Failure::error(format!("{F}: enterEventMode or terminateSimulation is a null pointer")));
            }
            let (enter, terminate) = inst.completed_integrator_step()?;
            *enter_event_mode = enter;
            *terminate_simulation = terminate;
            Ok(OK)
        })
    }
}

/// `fmi3GetNumberOfContinuousStates` (`states = true`) or `fmi3GetNumberOfEventIndicators`.
///
/// # Safety
/// FMI 3.0 arguments.
pub unsafe fn get_number_of<M: Model>(c: fmi3Instance, states: bool, n: *mut usize) -> fmi3Status {
    let function = if states { "fmi3GetNumberOfContinuousStates" } else { "fmi3GetNumberOfEventIndicators" };
    unsafe {
        with_instance_of::<M>(c, function, ME, allowed::SET_DEBUG_LOGGING, |inst| {
            if n.is_null() {
                return Err(Failure::error(format!("{function}: the out-argument is a null pointer")));
            }
            *n = if states { inst.state_count() } else { inst.event_indicator_count() };
            Ok(OK)
        })
    }
}

/// Functions of capabilities the model description declares absent.
///
/// # Safety
/// `c` must be null or a live instance of `M`.
pub unsafe fn unsupported<M: Model>(c: fmi3Instance, function: &'static str, why: &'static str) -> fmi3Status {
    unsafe {
        with_instance::<M>(c, function, allowed::SET_DEBUG_LOGGING, |_| {
            Err(Failure::error(format!("{function} is not supported: {why}")))
        })
    }
}

/// Export the FMI 3.0 C functions (every function of the standard's headers, Co-Simulation and
/// Model Exchange; those of absent capabilities refuse with a logged error) for model type
/// `$model`. A library exports either these or [`export_fmi2!`](crate::export_fmi2), never both.
#[macro_export]
macro_rules! export_fmi3 {
    ($model:ty) => {
        pub mod fmi3_c_abi {
            #![allow(non_snake_case, clippy::missing_safety_doc, clippy::too_many_arguments)]
            use super::*;
            use $crate::abi as fmi2;
            use $crate::fmi3::abi;
            use $crate::fmi3::binding::*;
            use $crate::instance::allowed;
            type M = $model;
            #[no_mangle]
            pub extern "C" fn fmi3GetVersion() -> *const ::std::ffi::c_char {
                abi::get_version()
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetDebugLogging(
                c: fmi3Instance,
                on: fmi3Boolean,
                n: usize,
                cats: *const fmi3String,
            ) -> fmi3Status {
                unsafe { abi::set_debug_logging::<M>(c, on, n, cats) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateModelExchange(
                name: fmi3String,
                token: fmi3String,
                res: fmi3String,
                visible: fmi3Boolean,
                on: fmi3Boolean,
                env: fmi3InstanceEnvironment,
                log: fmi3LogMessageCallback,
            ) -> fmi3Instance {
                unsafe { abi::instantiate_model_exchange::<M>(name, token, res, visible, on, env, log) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
                name: fmi3String,
                token: fmi3String,
                res: fmi3String,
                visible: fmi3Boolean,
                on: fmi3Boolean,
                event_mode_used: fmi3Boolean,
                early_return_allowed: fmi3Boolean,
                required: *const fmi3ValueReference,
                n_required: usize,
                env: fmi3InstanceEnvironment,
                log: fmi3LogMessageCallback,
                intermediate: fmi3IntermediateUpdateCallback,
            ) -> fmi3Instance {
                unsafe {
                    abi::instantiate_co_simulation::<M>(
                        name,
                        token,
                        res,
                        visible,
                        on,
                        event_mode_used,
                        early_return_allowed,
                        required,
                        n_required,
                        env,
                        log,
                        intermediate,
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
                name: fmi3String,
                token: fmi3String,
                res: fmi3String,
                visible: fmi3Boolean,
                on: fmi3Boolean,
                env: fmi3InstanceEnvironment,
                log: fmi3LogMessageCallback,
                _clock_update: fmi3ClockUpdateCallback,
                _lock: fmi3LockPreemptionCallback,
                _unlock: fmi3UnlockPreemptionCallback,
            ) -> fmi3Instance {
                unsafe { abi::instantiate_scheduled_execution::<M>(name, token, res, visible, on, env, log) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3FreeInstance(c: fmi3Instance) {
                unsafe { fmi2::free_instance::<M>(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterInitializationMode(
                c: fmi3Instance,
                td: fmi3Boolean,
                tol: fmi3Float64,
                start: fmi3Float64,
                sd: fmi3Boolean,
                stop: fmi3Float64,
            ) -> fmi3Status {
                unsafe { abi::enter_initialization_mode::<M>(c, td, tol, start, sd, stop) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3ExitInitializationMode(c: fmi3Instance) -> fmi3Status {
                unsafe { fmi2::exit_initialization_mode::<M>(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterEventMode(c: fmi3Instance) -> fmi3Status {
                unsafe { fmi2::enter_event_mode::<M>(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3Terminate(c: fmi3Instance) -> fmi3Status {
                unsafe { fmi2::terminate::<M>(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3Reset(c: fmi3Instance) -> fmi3Status {
                unsafe { fmi2::reset::<M>(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetFloat64(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                v: *mut fmi3Float64,
                nv: usize,
            ) -> fmi3Status {
                unsafe { abi::get::<M, abi::Float64>(c, vr, n, v, nv) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetFloat64(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                v: *const fmi3Float64,
                nv: usize,
            ) -> fmi3Status {
                unsafe { abi::set::<M, abi::Float64>(c, vr, n, v, nv) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetInt32(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                v: *mut fmi3Int32,
                nv: usize,
            ) -> fmi3Status {
                unsafe { abi::get::<M, abi::Int32>(c, vr, n, v, nv) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetInt32(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                v: *const fmi3Int32,
                nv: usize,
            ) -> fmi3Status {
                unsafe { abi::set::<M, abi::Int32>(c, vr, n, v, nv) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetInt64(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                v: *mut fmi3Int64,
                nv: usize,
            ) -> fmi3Status {
                unsafe { abi::get::<M, abi::Int64>(c, vr, n, v, nv) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetInt64(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                v: *const fmi3Int64,
                nv: usize,
            ) -> fmi3Status {
                unsafe { abi::set::<M, abi::Int64>(c, vr, n, v, nv) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetBoolean(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                v: *mut fmi3Boolean,
                nv: usize,
            ) -> fmi3Status {
                unsafe { abi::get::<M, abi::Boolean>(c, vr, n, v, nv) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetBoolean(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                v: *const fmi3Boolean,
                nv: usize,
            ) -> fmi3Status {
                unsafe { abi::set::<M, abi::Boolean>(c, vr, n, v, nv) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetString(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                v: *mut fmi3String,
                nv: usize,
            ) -> fmi3Status {
                unsafe { abi::get_string::<M>(c, vr, n, v, nv) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetString(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                v: *const fmi3String,
                nv: usize,
            ) -> fmi3Status {
                unsafe { abi::set_string::<M>(c, vr, n, v, nv) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetFloat32(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *mut fmi3Float32,
                _nv: usize,
            ) -> fmi3Status {
                unsafe { abi::no_variable_of_type::<M>(c, "fmi3GetFloat32", allowed::GET_VALUES, "Float32", vr, n) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetFloat32(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *const fmi3Float32,
                _nv: usize,
            ) -> fmi3Status {
                unsafe { abi::no_variable_of_type::<M>(c, "fmi3SetFloat32", allowed::SET_VALUES, "Float32", vr, n) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetInt8(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *mut fmi3Int8,
                _nv: usize,
            ) -> fmi3Status {
                unsafe { abi::no_variable_of_type::<M>(c, "fmi3GetInt8", allowed::GET_VALUES, "Int8", vr, n) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetInt8(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *const fmi3Int8,
                _nv: usize,
            ) -> fmi3Status {
                unsafe { abi::no_variable_of_type::<M>(c, "fmi3SetInt8", allowed::SET_VALUES, "Int8", vr, n) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetUInt8(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *mut fmi3UInt8,
                _nv: usize,
            ) -> fmi3Status {
                unsafe { abi::no_variable_of_type::<M>(c, "fmi3GetUInt8", allowed::GET_VALUES, "UInt8", vr, n) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetUInt8(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *const fmi3UInt8,
                _nv: usize,
            ) -> fmi3Status {
                unsafe { abi::no_variable_of_type::<M>(c, "fmi3SetUInt8", allowed::SET_VALUES, "UInt8", vr, n) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetInt16(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *mut fmi3Int16,
                _nv: usize,
            ) -> fmi3Status {
                unsafe { abi::no_variable_of_type::<M>(c, "fmi3GetInt16", allowed::GET_VALUES, "Int16", vr, n) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetInt16(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *const fmi3Int16,
                _nv: usize,
            ) -> fmi3Status {
                unsafe { abi::no_variable_of_type::<M>(c, "fmi3SetInt16", allowed::SET_VALUES, "Int16", vr, n) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetUInt16(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *mut fmi3UInt16,
                _nv: usize,
            ) -> fmi3Status {
                unsafe { abi::no_variable_of_type::<M>(c, "fmi3GetUInt16", allowed::GET_VALUES, "UInt16", vr, n) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetUInt16(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *const fmi3UInt16,
                _nv: usize,
            ) -> fmi3Status {
                unsafe { abi::no_variable_of_type::<M>(c, "fmi3SetUInt16", allowed::SET_VALUES, "UInt16", vr, n) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetUInt32(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *mut fmi3UInt32,
                _nv: usize,
            ) -> fmi3Status {
                unsafe { abi::no_variable_of_type::<M>(c, "fmi3GetUInt32", allowed::GET_VALUES, "UInt32", vr, n) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetUInt32(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *const fmi3UInt32,
                _nv: usize,
            ) -> fmi3Status {
                unsafe { abi::no_variable_of_type::<M>(c, "fmi3SetUInt32", allowed::SET_VALUES, "UInt32", vr, n) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetUInt64(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *mut fmi3UInt64,
                _nv: usize,
            ) -> fmi3Status {
                unsafe { abi::no_variable_of_type::<M>(c, "fmi3GetUInt64", allowed::GET_VALUES, "UInt64", vr, n) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetUInt64(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *const fmi3UInt64,
                _nv: usize,
            ) -> fmi3Status {
                unsafe { abi::no_variable_of_type::<M>(c, "fmi3SetUInt64", allowed::SET_VALUES, "UInt64", vr, n) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetBinary(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _sizes: *mut usize,
                _v: *mut fmi3Binary,
                _nv: usize,
            ) -> fmi3Status {
                unsafe { abi::no_variable_of_type::<M>(c, "fmi3GetBinary", allowed::GET_VALUES, "Binary", vr, n) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetBinary(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _sizes: *const usize,
                _v: *const fmi3Binary,
                _nv: usize,
            ) -> fmi3Status {
                unsafe { abi::no_variable_of_type::<M>(c, "fmi3SetBinary", allowed::SET_VALUES, "Binary", vr, n) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetClock(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *mut fmi3Clock,
            ) -> fmi3Status {
                unsafe { abi::no_variable_of_type::<M>(c, "fmi3GetClock", allowed::GET_VALUES, "Clock", vr, n) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetClock(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *const fmi3Clock,
            ) -> fmi3Status {
                unsafe { abi::no_variable_of_type::<M>(c, "fmi3SetClock", allowed::SET_VALUES, "Clock", vr, n) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNumberOfVariableDependencies(
                c: fmi3Instance,
                _vr: fmi3ValueReference,
                _n: *mut usize,
            ) -> fmi3Status {
                unsafe {
                    abi::unsupported::<M>(
                        c,
                        "fmi3GetNumberOfVariableDependencies",
                        "the dependencies are declared in modelDescription.xml only",
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetVariableDependencies(
                c: fmi3Instance,
                _dependent: fmi3ValueReference,
                _ed: *mut usize,
                _independents: *mut fmi3ValueReference,
                _ei: *mut usize,
                _kinds: *mut fmi3DependencyKind,
                _n: usize,
            ) -> fmi3Status {
                unsafe {
                    abi::unsupported::<M>(
                        c,
                        "fmi3GetVariableDependencies",
                        "the dependencies are declared in modelDescription.xml only",
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetFMUState(c: fmi3Instance, s: *mut fmi3FMUState) -> fmi3Status {
                unsafe { fmi2::get_fmu_state::<M>(c, s) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetFMUState(c: fmi3Instance, s: fmi3FMUState) -> fmi3Status {
                unsafe { fmi2::set_fmu_state::<M>(c, s) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3FreeFMUState(c: fmi3Instance, s: *mut fmi3FMUState) -> fmi3Status {
                unsafe { fmi2::free_fmu_state::<M>(c, s) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SerializedFMUStateSize(
                c: fmi3Instance,
                s: fmi3FMUState,
                size: *mut usize,
            ) -> fmi3Status {
                unsafe { fmi2::serialized_fmu_state_size::<M>(c, s, size) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SerializeFMUState(
                c: fmi3Instance,
                s: fmi3FMUState,
                out: *mut fmi3Byte,
                size: usize,
            ) -> fmi3Status {
                unsafe { fmi2::serialize_fmu_state::<M>(c, s, out as *mut ::std::ffi::c_char, size) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3DeserializeFMUState(
                c: fmi3Instance,
                data: *const fmi3Byte,
                size: usize,
                s: *mut fmi3FMUState,
            ) -> fmi3Status {
                unsafe { abi::deserialize_fmu_state::<M>(c, data, size, s) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetDirectionalDerivative(
                c: fmi3Instance,
                _u: *const fmi3ValueReference,
                _nu: usize,
                _k: *const fmi3ValueReference,
                _nk: usize,
                _seed: *const fmi3Float64,
                _ns: usize,
                _sens: *mut fmi3Float64,
                _nsens: usize,
            ) -> fmi3Status {
                unsafe {
                    abi::unsupported::<M>(c, "fmi3GetDirectionalDerivative", "providesDirectionalDerivatives is false")
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetAdjointDerivative(
                c: fmi3Instance,
                _u: *const fmi3ValueReference,
                _nu: usize,
                _k: *const fmi3ValueReference,
                _nk: usize,
                _seed: *const fmi3Float64,
                _ns: usize,
                _sens: *mut fmi3Float64,
                _nsens: usize,
            ) -> fmi3Status {
                unsafe { abi::unsupported::<M>(c, "fmi3GetAdjointDerivative", "providesAdjointDerivatives is false") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterConfigurationMode(c: fmi3Instance) -> fmi3Status {
                unsafe {
                    abi::unsupported::<M>(c, "fmi3EnterConfigurationMode", "this FMU has no structural parameters")
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3ExitConfigurationMode(c: fmi3Instance) -> fmi3Status {
                unsafe {
                    abi::unsupported::<M>(c, "fmi3ExitConfigurationMode", "this FMU has no structural parameters")
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetIntervalDecimal(
                c: fmi3Instance,
                _vr: *const fmi3ValueReference,
                _n: usize,
                _i: *mut fmi3Float64,
                _q: *mut fmi3IntervalQualifier,
            ) -> fmi3Status {
                unsafe { abi::unsupported::<M>(c, "fmi3GetIntervalDecimal", "this FMU has no clocks") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetIntervalFraction(
                c: fmi3Instance,
                _vr: *const fmi3ValueReference,
                _n: usize,
                _counters: *mut fmi3UInt64,
                _r: *mut fmi3UInt64,
                _q: *mut fmi3IntervalQualifier,
            ) -> fmi3Status {
                unsafe { abi::unsupported::<M>(c, "fmi3GetIntervalFraction", "this FMU has no clocks") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetShiftDecimal(
                c: fmi3Instance,
                _vr: *const fmi3ValueReference,
                _n: usize,
                _s: *mut fmi3Float64,
            ) -> fmi3Status {
                unsafe { abi::unsupported::<M>(c, "fmi3GetShiftDecimal", "this FMU has no clocks") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetShiftFraction(
                c: fmi3Instance,
                _vr: *const fmi3ValueReference,
                _n: usize,
                _counters: *mut fmi3UInt64,
                _r: *mut fmi3UInt64,
            ) -> fmi3Status {
                unsafe { abi::unsupported::<M>(c, "fmi3GetShiftFraction", "this FMU has no clocks") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetIntervalDecimal(
                c: fmi3Instance,
                _vr: *const fmi3ValueReference,
                _n: usize,
                _i: *const fmi3Float64,
            ) -> fmi3Status {
                unsafe { abi::unsupported::<M>(c, "fmi3SetIntervalDecimal", "this FMU has no clocks") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetIntervalFraction(
                c: fmi3Instance,
                _vr: *const fmi3ValueReference,
                _n: usize,
                _counters: *const fmi3UInt64,
                _r: *const fmi3UInt64,
            ) -> fmi3Status {
                unsafe { abi::unsupported::<M>(c, "fmi3SetIntervalFraction", "this FMU has no clocks") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetShiftDecimal(
                c: fmi3Instance,
                _vr: *const fmi3ValueReference,
                _n: usize,
                _s: *const fmi3Float64,
            ) -> fmi3Status {
                unsafe { abi::unsupported::<M>(c, "fmi3SetShiftDecimal", "this FMU has no clocks") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetShiftFraction(
                c: fmi3Instance,
                _vr: *const fmi3ValueReference,
                _n: usize,
                _counters: *const fmi3UInt64,
                _r: *const fmi3UInt64,
            ) -> fmi3Status {
                unsafe { abi::unsupported::<M>(c, "fmi3SetShiftFraction", "this FMU has no clocks") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EvaluateDiscreteStates(c: fmi3Instance) -> fmi3Status {
                unsafe {
                    abi::unsupported::<M>(c, "fmi3EvaluateDiscreteStates", "providesEvaluateDiscreteStates is false")
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3UpdateDiscreteStates(
                c: fmi3Instance,
                need: *mut fmi3Boolean,
                term: *mut fmi3Boolean,
                nominals: *mut fmi3Boolean,
                values: *mut fmi3Boolean,
                defined: *mut fmi3Boolean,
                next: *mut fmi3Float64,
            ) -> fmi3Status {
                unsafe { abi::update_discrete_states::<M>(c, need, term, nominals, values, defined, next) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterContinuousTimeMode(c: fmi3Instance) -> fmi3Status {
                unsafe { fmi2::enter_continuous_time_mode::<M>(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3CompletedIntegratorStep(
                c: fmi3Instance,
                no_prior: fmi3Boolean,
                enter: *mut fmi3Boolean,
                term: *mut fmi3Boolean,
            ) -> fmi3Status {
                unsafe { abi::completed_integrator_step::<M>(c, no_prior, enter, term) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetTime(c: fmi3Instance, t: fmi3Float64) -> fmi3Status {
                unsafe { fmi2::set_time::<M>(c, t) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetContinuousStates(
                c: fmi3Instance,
                x: *const fmi3Float64,
                nx: usize,
            ) -> fmi3Status {
                unsafe { fmi2::set_continuous_states::<M>(c, x, nx) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetContinuousStateDerivatives(
                c: fmi3Instance,
                dx: *mut fmi3Float64,
                nx: usize,
            ) -> fmi3Status {
                unsafe { fmi2::get_derivatives::<M>(c, dx, nx) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetEventIndicators(
                c: fmi3Instance,
                z: *mut fmi3Float64,
                nz: usize,
            ) -> fmi3Status {
                unsafe { fmi2::get_event_indicators::<M>(c, z, nz) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetContinuousStates(
                c: fmi3Instance,
                x: *mut fmi3Float64,
                nx: usize,
            ) -> fmi3Status {
                unsafe { fmi2::get_continuous_states::<M>(c, x, nx) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNominalsOfContinuousStates(
                c: fmi3Instance,
                x: *mut fmi3Float64,
                nx: usize,
            ) -> fmi3Status {
                unsafe { fmi2::get_nominals_of_continuous_states::<M>(c, x, nx) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNumberOfEventIndicators(c: fmi3Instance, n: *mut usize) -> fmi3Status {
                unsafe { abi::get_number_of::<M>(c, false, n) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNumberOfContinuousStates(c: fmi3Instance, n: *mut usize) -> fmi3Status {
                unsafe { abi::get_number_of::<M>(c, true, n) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterStepMode(c: fmi3Instance) -> fmi3Status {
                unsafe {
                    abi::unsupported::<M>(
                        c,
                        "fmi3EnterStepMode",
                        "hasEventMode is false: the instance is in Step Mode after initialisation",
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetOutputDerivatives(
                c: fmi3Instance,
                _vr: *const fmi3ValueReference,
                _n: usize,
                _o: *const fmi3Int32,
                _v: *mut fmi3Float64,
                _nv: usize,
            ) -> fmi3Status {
                unsafe { abi::unsupported::<M>(c, "fmi3GetOutputDerivatives", "maxOutputDerivativeOrder is 0") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3DoStep(
                c: fmi3Instance,
                t: fmi3Float64,
                h: fmi3Float64,
                no_prior: fmi3Boolean,
                event: *mut fmi3Boolean,
                term: *mut fmi3Boolean,
                early: *mut fmi3Boolean,
                last: *mut fmi3Float64,
            ) -> fmi3Status {
                unsafe { abi::do_step::<M>(c, t, h, no_prior, event, term, early, last) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3ActivateModelPartition(
                c: fmi3Instance,
                _clock: fmi3ValueReference,
                _t: fmi3Float64,
            ) -> fmi3Status {
                unsafe { abi::unsupported::<M>(c, "fmi3ActivateModelPartition", "Scheduled Execution is not provided") }
            }
        }
    };
}
