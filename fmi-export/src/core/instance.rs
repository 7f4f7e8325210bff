//! One FMU instance: the state machines (co-simulation here, Model Exchange in
//! [`crate::model_exchange`]) around a [`Model`], in safe Rust. Both front-ends (FMI 2.0's
//! [`crate::abi`], FMI 3.0's [`crate::fmi3::abi`]) only convert pointers and delegate here; the
//! messages name the FMI 2.0 functions, which the FMI 3.0 logger renames.

use super::state::fnv1a;
use super::{status, Api, Status};
use crate::logger::Logger;
use crate::state::{StateError, StateReader, StateWriter};
use crate::values::{Access, Value, Values};
use crate::variables::{Causality, Kind, ModelInfo, Variable};
use std::ffi::c_char;

/// States of the FMI 2.0 state machines: co-simulation (section 4.2.4; `StepInProgress` never
/// occurs: `fmi2DoStep` completes before it returns) and Model Exchange (section 3.2.3:
/// `EventMode`, `ContinuousTimeMode`). An instance only ever enters the states of its interface.
/// FMI 3.0's state machines have the same states under other names (`StepComplete` is Step Mode,
/// `StepFailed` Step Discarded): messages name them through [`Api::phase_name`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    Instantiated = 1 << 0,
    InitializationMode = 1 << 1,
    StepComplete = 1 << 2,
    StepFailed = 1 << 3,
    StepCanceled = 1 << 4,
    Terminated = 1 << 5,
    Error = 1 << 6,
    Fatal = 1 << 7,
    EventMode = 1 << 8,
    ContinuousTimeMode = 1 << 9,
}

/// The interface an instance was instantiated for (`fmuType` of `fmi2Instantiate`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Interface {
    CoSimulation,
    ModelExchange,
}

impl Interface {
    pub fn name(self) -> &'static str {
        match self {
            Interface::CoSimulation => "CoSimulation",
            Interface::ModelExchange => "ModelExchange",
        }
    }
}

impl Phase {
    /// The state's FMI 2.0 name (FMI 3.0's: [`crate::fmi3::names::phase`]).
    pub fn name(self) -> &'static str {
        match self {
            Phase::Instantiated => "Instantiated",
            Phase::InitializationMode => "InitializationMode",
            Phase::StepComplete => "StepComplete",
            Phase::StepFailed => "StepFailed",
            Phase::StepCanceled => "StepCanceled",
            Phase::Terminated => "Terminated",
            Phase::Error => "Error",
            Phase::Fatal => "Fatal",
            Phase::EventMode => "EventMode",
            Phase::ContinuousTimeMode => "ContinuousTimeMode",
        }
    }
    /// The states an instance can be saved in (all but Fatal).
    const RECOVERABLE: [Phase; 9] = [
        Phase::Instantiated,
        Phase::InitializationMode,
        Phase::StepComplete,
        Phase::StepFailed,
        Phase::StepCanceled,
        Phase::Terminated,
        Phase::Error,
        Phase::EventMode,
        Phase::ContinuousTimeMode,
    ];

    fn from_bits(b: u32) -> Option<Phase> {
        Self::RECOVERABLE.into_iter().find(|p| *p as u32 == b)
    }

    /// Whether an instance of `interface` can be in this state.
    pub fn belongs_to(self, interface: Interface) -> bool {
        match self {
            Phase::StepComplete | Phase::StepFailed | Phase::StepCanceled => interface == Interface::CoSimulation,
            Phase::EventMode | Phase::ContinuousTimeMode => interface == Interface::ModelExchange,
            _ => true,
        }
    }
}

/// Sets of states in which each FMI function may be called: the standard's tables for CS
/// (section 4.2.4) and ME (section 3.2.3). A function of both interfaces has the union of its
/// two sets (an instance is only ever in the states of its own interface); a function of one
/// interface is refused on an instance of the other before these sets are looked at.
pub mod allowed {
    use super::Phase::*;
    const fn m(p: super::Phase) -> u16 {
        p as u16
    }
    pub const SET_DEBUG_LOGGING: u16 = m(Instantiated)
        | m(InitializationMode)
        | m(StepComplete)
        | m(StepFailed)
        | m(StepCanceled)
        | m(Terminated)
        | m(Error)
        | m(EventMode)
        | m(ContinuousTimeMode);
    pub const FREE_INSTANCE: u16 = SET_DEBUG_LOGGING;
    pub const SETUP_EXPERIMENT: u16 = m(Instantiated);
    pub const ENTER_INITIALIZATION_MODE: u16 = m(Instantiated);
    pub const EXIT_INITIALIZATION_MODE: u16 = m(InitializationMode);
    pub const TERMINATE: u16 = m(StepComplete) | m(StepFailed) | m(EventMode) | m(ContinuousTimeMode);
    pub const RESET: u16 = SET_DEBUG_LOGGING;
    pub const GET_VALUES: u16 = m(InitializationMode)
        | m(StepComplete)
        | m(StepFailed)
        | m(StepCanceled)
        | m(Terminated)
        | m(Error)
        | m(EventMode)
        | m(ContinuousTimeMode);
    /// Which variables may be set in which of these states is `Variable::settable_in`'s.
    pub const SET_VALUES: u16 =
        m(Instantiated) | m(InitializationMode) | m(StepComplete) | m(EventMode) | m(ContinuousTimeMode);
    /// Integer, Boolean and String variables are never continuous, so their setters are
    /// refused in Continuous-Time Mode even with no value reference (FMI 2.0 section 3.2.3).
    pub const SET_DISCRETE_VALUES: u16 = m(Instantiated) | m(InitializationMode) | m(StepComplete) | m(EventMode);
    pub const FMU_STATE: u16 = SET_DEBUG_LOGGING;
    pub const DIRECTIONAL_DERIVATIVE: u16 = GET_VALUES;
    pub const SET_INPUT_DERIVATIVES: u16 = m(Instantiated) | m(InitializationMode) | m(StepComplete);
    pub const GET_OUTPUT_DERIVATIVES: u16 =
        m(StepComplete) | m(StepFailed) | m(StepCanceled) | m(Terminated) | m(Error);
    pub const DO_STEP: u16 = m(StepComplete);
    pub const CANCEL_STEP: u16 = 0; // only in StepInProgress, which never occurs
    pub const GET_STATUS: u16 = m(StepComplete) | m(StepFailed) | m(StepCanceled) | m(Terminated);

    // Model Exchange only.
    pub const SET_TIME: u16 = m(EventMode) | m(ContinuousTimeMode);
    pub const SET_CONTINUOUS_STATES: u16 = m(ContinuousTimeMode);
    pub const ENTER_EVENT_MODE: u16 = m(EventMode) | m(ContinuousTimeMode);
    pub const NEW_DISCRETE_STATES: u16 = m(EventMode);
    pub const ENTER_CONTINUOUS_TIME_MODE: u16 = m(EventMode);
    pub const COMPLETED_INTEGRATOR_STEP: u16 = m(ContinuousTimeMode);
    pub const GET_DERIVATIVES: u16 =
        m(InitializationMode) | m(EventMode) | m(ContinuousTimeMode) | m(Terminated) | m(Error);
    pub const GET_EVENT_INDICATORS: u16 = GET_DERIVATIVES;
    pub const GET_CONTINUOUS_STATES: u16 = GET_DERIVATIVES;
    pub const GET_NOMINALS: u16 = m(Instantiated) | m(EventMode) | m(ContinuousTimeMode) | m(Terminated) | m(Error);
}

/// Why a model refuses `fmi2GetFMUstate` now (see [`Model::check_state_access`]).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct StateAccessRefused(pub String);

/// A failed call: the status to return and what to tell the master.
#[derive(Debug)]
pub struct Failure {
    pub status: Status,
    pub message: String,
}

impl Failure {
    pub fn error(message: impl Into<String>) -> Failure {
        Failure { status: status::ERROR, message: message.into() }
    }
    pub fn discard(message: impl Into<String>) -> Failure {
        Failure { status: status::DISCARD, message: message.into() }
    }
}

impl From<String> for Failure {
    fn from(message: String) -> Failure {
        Failure::error(message)
    }
}

/// How a model step ended when it did not succeed.
#[derive(Debug)]
pub enum StepFailure {
    /// The step could not be completed; the instance cannot continue (fmi2Error).
    Error(String),
    /// The model stopped early at `last_time` (fmi2Discard) and cannot go on (fmi2Terminated
    /// is then true); outputs are valid there.
    Discard { last_time: f64, message: String },
    /// The step was not taken, a shorter one would be (fmi2Discard): the state stays at the
    /// start of the step, which is the last successful time; the master may restore a saved
    /// FMU state and retry with a smaller communication step.
    Retry(String),
}

/// Why a model cannot start with the values set: the variable at fault, as the model description
/// names it, and what is wrong with it ("cart_mass: must be a finite value > 0 kg, got -1").
/// `fmi2ExitInitializationMode` refuses with it as the log message.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{variable}: {message}")]
pub struct SetupError {
    pub variable: &'static str,
    pub message: String,
}

impl SetupError {
    pub fn new(variable: &'static str, message: impl Into<String>) -> SetupError {
        SetupError { variable, message: message.into() }
    }
}

/// A model that the export layer can expose: its variables, initialisation, step and state.
/// Implementations know nothing of pointers or of the state machine.
pub trait Model: Clone + Send + 'static {
    /// Static description (variables, units, enumerations, experiment).
    fn info() -> &'static ModelInfo;
    /// A fresh model, before initialisation.
    fn new() -> Self;
    /// Check the parameters and start values beyond their declared ranges (which the export
    /// layer checks first); the message names the parameter at fault. No side effects: it runs
    /// before any output is computed in Initialization Mode, and in
    /// `fmi2ExitInitializationMode` before [`Model::initialize`].
    fn check_parameters(&self, _values: &Values) -> Result<(), SetupError> {
        Ok(())
    }
    /// Outputs in initialisation mode, from the current parameters and start values. Called only
    /// with parameters that passed the checks; an output that comes out non-finite is replaced
    /// as for an invalid set-up ([`Model::outputs_as_set`]).
    fn initial_outputs(&self, _values: &mut Values) {}
    /// Outputs in initialisation mode while the set-up is invalid (it will be refused at
    /// `fmi2ExitInitializationMode`): show the values as set, e.g. the initial state as the
    /// state. The export layer has put every output back to its start value (0, false or ""
    /// without one) before the call.
    fn outputs_as_set(&self, _values: &mut Values) {}
    /// Leave initialisation mode: set up the state, compute the outputs (the parameters have
    /// passed [`Model::check_parameters`]). The error names the variable at fault.
    fn initialize(&mut self, values: &mut Values, start_time: f64, log: &Logger) -> Result<(), SetupError>;
    /// Inputs were set at a communication point: recompute outputs with direct feedthrough.
    fn inputs_changed(&mut self, _values: &mut Values, _time: f64, _log: &Logger) {}
    /// Advance from `time` by `h` with the inputs in `values`, then write the outputs (only
    /// outputs: inputs and parameters are the master's). The export layer checks afterwards
    /// that every Real output is finite; otherwise, and on any failure, it puts the model and
    /// the outputs back to where they were before the step (when [`Model::check_state_access`]
    /// allows a copy of the state).
    fn do_step(&mut self, values: &mut Values, time: f64, h: f64, log: &Logger) -> Result<(), StepFailure>;
    /// Internal state that is not in `values`, for FMU state save and restore.
    fn save(&self, w: &mut StateWriter);
    /// Restore what `save` wrote; `values` are the restored variable values (parameters included).
    fn load(&mut self, r: &mut StateReader, values: &Values) -> Result<(), StateError>;
    /// May the current state be taken (`fmi2GetFMUstate`)? A model coupled to the world
    /// outside the process (hardware I/O) cannot be rewound to it and refuses, saying why.
    fn check_state_access(&self, _values: &Values) -> Result<(), StateAccessRefused> {
        Ok(())
    }
    /// `fmi2Terminate`: release what the model holds outside the process (connections,
    /// devices). Dropping the model (`fmi2Reset`, `fmi2FreeInstance`) must release them too.
    fn terminate(&mut self, _values: &mut Values, _log: &Logger) {}

    // ---- Model Exchange. Used only when `ModelInfo::model_exchange` is declared; the export
    // layer checks the calls (state machine, array sizes) and the model computes.

    /// Refuse, naming the parameter, what Model Exchange cannot compute exactly with these
    /// values (an option that is not piecewise continuous in time, say). Runs with
    /// [`Model::check_parameters`] on an ME instance.
    fn check_model_exchange(&self, _values: &Values) -> Result<(), SetupError> {
        Ok(())
    }
    /// The continuous states, in the order of `ModelInfo::continuous_states`. Before
    /// initialisation (Initialization Mode) from the values as set.
    fn continuous_states(&self, _values: &Values, _x: &mut [f64]) {}
    /// Take the master's continuous states (Continuous-Time Mode).
    fn set_continuous_states(&mut self, _x: &[f64]) {}
    /// Nominal magnitudes of the continuous states.
    fn nominals(&self, x: &mut [f64]) {
        x.fill(1.0);
    }
    /// State derivatives at `time` with the inputs in `values`, in the discrete state (mode) of
    /// the last event: never re-derive it here (relations are frozen between events).
    fn derivatives(&self, _values: &Values, _time: f64, _dx: &mut [f64]) {}
    /// Event indicators at `time`: an event happens where one changes sign.
    fn event_indicators(&self, _values: &Values, _time: f64, _z: &mut [f64]) {}
    /// Event Mode (`fmi2NewDiscreteStates`): update the discrete states to the current
    /// continuous states, inputs and time, reset continuous states where the physics jumps, and
    /// write the outputs. Must be idempotent: a second call at the same point changes nothing.
    /// The error is the model's reason as text on purpose: the layer only logs it with
    /// fmi2Error and ends the instance, and acts on no variant.
    fn event_update(&mut self, _values: &mut Values, _time: f64, _log: &Logger) -> Result<EventUpdate, String> {
        Ok(EventUpdate::default())
    }
    /// Outputs from the current continuous states, time and inputs, in the frozen discrete
    /// state (after `fmi2SetTime`, `fmi2SetContinuousStates` or an input changed).
    fn continuous_outputs(&mut self, _values: &mut Values, _time: f64) {}
}

/// What an event update did, for the master's `fmi2EventInfo`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EventUpdate {
    /// A continuous state was reset: the master must re-read them.
    pub states_changed: bool,
    /// The next time event, if one is scheduled.
    pub next_time_event: Option<f64>,
    /// The model asks the master to end the simulation.
    pub terminate: bool,
}

const INSTANCE_MAGIC: u64 = 0x4950_435f_464d_4932; // "IPC_FMI2"
const STATE_MAGIC: u64 = 0x4950_435f_5354_4154; // "IPC_STAT"
/// Leading bytes and format version of a serialized FMU state.
const SERIAL_MAGIC: &[u8; 8] = b"IPCFMUS\0";
/// Version 2: the phase is a u32 (Model Exchange's states are beyond a byte's bits).
const SERIAL_VERSION: u32 = 2;

/// Everything that makes up an FMU state (`fmi2GetFMUstate`).
#[derive(Clone)]
pub struct Snapshot<M: Model> {
    magic: u64,
    /// The version whose instantiation token a serialized copy carries.
    api: Api,
    pub(crate) phase: Phase,
    pub(crate) values: Values,
    pub(crate) model: M,
    pub(crate) time: f64,
    start_time: f64,
    stop_time: Option<f64>,
    last_successful_time: f64,
    terminated: bool,
}

impl<M: Model> Snapshot<M> {
    pub fn is_valid(&self) -> bool {
        self.magic == STATE_MAGIC
    }
    pub fn invalidate(&mut self) {
        self.magic = 0;
    }
}

/// One instance of model `M`.
pub struct Instance<M: Model> {
    magic: u64,
    pub phase: Phase,
    pub logger: Logger,
    /// The interface of `fmi2Instantiate`'s `fmuType`.
    pub interface: Interface,
    pub(crate) snapshot: Snapshot<M>,
    /// Model Exchange: time, states or inputs changed since the outputs were last computed.
    pub(crate) outputs_stale: bool,
    /// Model Exchange: the declared numbers of continuous states and event indicators (what
    /// every array size is checked against, kept here off the declarations' hot path).
    pub(crate) states: usize,
    pub(crate) event_indicators: usize,
    resource_location: Option<String>,
    /// Outputs and model before the current step or input change (kept allocated between calls).
    backup: Option<Backup<M>>,
    /// Value references of the Real outputs (and locals): what is checked finite.
    real_outputs: Vec<u32>,
    /// Value references of all outputs (and locals): what a step may change in the values.
    outputs: Vec<u32>,
    /// Whether some output depends directly on an input (then an input change recomputes it).
    feedthrough: bool,
}

/// What a failed step or input change puts back: the output slots (plus the inputs being set)
/// and the model.
struct Backup<M> {
    slots: Vec<(u32, Value)>,
    model: M,
}

impl<M: Model> Instance<M> {
    /// A co-simulation instance.
    pub fn new(logger: Logger, resource_location: Option<String>) -> Instance<M> {
        Self::new_for(logger, resource_location, Interface::CoSimulation)
    }

    /// An instance of `interface` (the caller has checked that the model provides it).
    pub fn new_for(logger: Logger, resource_location: Option<String>, interface: Interface) -> Instance<M> {
        Self::new_with(Api::Fmi2, logger, resource_location, interface)
    }

    /// An instance of `interface` created through the C functions of `api`.
    pub fn new_with(api: Api, logger: Logger, resource_location: Option<String>, interface: Interface) -> Instance<M> {
        Instance {
            magic: INSTANCE_MAGIC,
            phase: Phase::Instantiated,
            logger,
            interface,
            outputs_stale: false,
            states: M::info().variables.iter().filter(|v| v.derivative_of.is_some()).count(),
            event_indicators: M::info().model_exchange.map_or(0, |m| m.event_indicators),
            snapshot: Self::fresh(api),
            resource_location,
            backup: None,
            real_outputs: M::info()
                .variables
                .iter()
                .filter(|v| v.kind == Kind::Real && matches!(v.causality, Causality::Output | Causality::Local))
                .map(|v| v.vr)
                .collect(),
            outputs: M::info()
                .variables
                .iter()
                .filter(|v| matches!(v.causality, Causality::Output | Causality::Local))
                .map(|v| v.vr)
                .collect(),
            feedthrough: M::info().variables.iter().any(|v| !v.depends_on.is_empty()),
        }
    }

    fn fresh(api: Api) -> Snapshot<M> {
        Snapshot {
            magic: STATE_MAGIC,
            api,
            phase: Phase::Instantiated,
            values: Values::from_start(M::info()),
            model: M::new(),
            time: 0.0,
            start_time: 0.0,
            stop_time: None,
            last_successful_time: 0.0,
            terminated: false,
        }
    }

    pub fn is_valid(&self) -> bool {
        self.magic == INSTANCE_MAGIC
    }
    /// The FMI version whose C functions created this instance (and name things in its messages).
    pub fn api(&self) -> Api {
        self.snapshot.api
    }
    pub fn values(&self) -> &Values {
        &self.snapshot.values
    }
    pub fn time(&self) -> f64 {
        self.snapshot.time
    }
    pub fn resource_location(&self) -> Option<&str> {
        self.resource_location.as_deref()
    }
    /// Mark the instance unusable (after an error or a caught panic).
    pub fn invalidate(&mut self) {
        self.magic = 0;
    }

    /// Check that `function`, a function of `interface` only, is called on such an instance.
    pub fn check_interface(&self, function: &str, interface: Interface) -> Result<(), Failure> {
        if self.interface == interface {
            return Ok(());
        }
        let api = self.api();
        Err(Failure::error(format!(
            "{function} is a {} function; this instance was instantiated for {} ({})",
            api.interface_name(interface),
            api.interface_name(self.interface),
            api.interface_choice()
        )))
    }

    /// Check that `function` may be called now.
    pub fn check_phase(&self, function: &str, allowed: u16) -> Result<(), Failure> {
        if self.phase as u16 & allowed != 0 {
            return Ok(());
        }
        let api = self.api();
        let mut names: Vec<&str> = Vec::new();
        for p in Phase::RECOVERABLE.into_iter().filter(|p| *p as u16 & allowed != 0 && p.belongs_to(self.interface)) {
            // Two FMI 2.0 states may have one FMI 3.0 name.
            if !names.contains(&api.phase_name(p)) {
                names.push(api.phase_name(p));
            }
        }
        Err(Failure::error(format!(
            "{function} is not allowed in state {} (allowed in: {})",
            api.phase_name(self.phase),
            if names.is_empty() { "no state of a synchronous co-simulation FMU".to_string() } else { names.join(", ") }
        )))
    }

    pub fn set_debug_logging(&mut self, on: bool, categories: &[String]) -> Result<(), Failure> {
        self.logger.set_debug_logging(on, categories).map_err(|e| Failure::error(e.to_string()))
    }

    pub fn setup_experiment(&mut self, tolerance: Option<f64>, start: f64, stop: Option<f64>) -> Result<(), Failure> {
        if !start.is_finite() {
            return Err(Failure::error(format!("fmi2SetupExperiment: startTime {start} is not finite")));
        }
        if let Some(stop) = stop {
            if !(stop.is_finite() && stop >= start) {
                return Err(Failure::error(format!(
                    "fmi2SetupExperiment: stopTime {stop} must be finite and >= startTime {start}"
                )));
            }
        }
        if let Some(t) = tolerance {
            if !(t.is_finite() && t > 0.0) {
                return Err(Failure::error(format!("fmi2SetupExperiment: tolerance {t} must be > 0")));
            }
        }
        let s = &mut self.snapshot;
        s.start_time = start;
        s.time = start;
        s.last_successful_time = start;
        s.stop_time = stop;
        Ok(())
    }

    pub fn enter_initialization_mode(&mut self) -> Result<(), Failure> {
        self.phase = Phase::InitializationMode;
        Ok(())
    }

    /// Declared ranges of parameters and inputs, with a message naming the variable.
    fn check_ranges(&self) -> Result<(), SetupError> {
        for v in M::info().variables {
            if !matches!(v.causality, Causality::Parameter | Causality::Input) {
                continue;
            }
            let x = match &self.snapshot.values.slots()[v.vr as usize] {
                Value::Real(x) => *x,
                Value::Integer(x) => *x as f64,
                _ => continue,
            };
            let unit = v.unit.map(|u| format!(" {u}")).unwrap_or_default();
            if let Some(min) = v.min {
                if x < min {
                    return Err(SetupError::new(v.name, format!("{x}{unit} is below its minimum {min}{unit} ({})", v.description)));
                }
            }
            if let Some(max) = v.max {
                if x > max {
                    return Err(SetupError::new(v.name, format!("{x}{unit} is above its maximum {max}{unit} ({})", v.description)));
                }
            }
        }
        Ok(())
    }

    /// The whole set-up check: declared ranges, then the model's own parameter checks.
    fn check_setup(&self) -> Result<(), SetupError> {
        self.check_ranges()?;
        self.snapshot.model.check_parameters(&self.snapshot.values)?;
        if self.interface == Interface::ModelExchange {
            self.snapshot.model.check_model_exchange(&self.snapshot.values)?;
        }
        Ok(())
    }

    pub fn exit_initialization_mode(&mut self) -> Result<(), Failure> {
        self.check_setup().map_err(|e| Failure::error(e.to_string()))?;
        let s = &mut self.snapshot;
        s.model.initialize(&mut s.values, s.start_time, &self.logger).map_err(|e| Failure::error(e.to_string()))?;
        if let Some((v, x)) = non_finite_output(M::info(), &s.values) {
            // Not initialised after all: the outputs show the values as set again (they stay
            // readable in the Error state).
            s.model = M::new();
            show_as_set(&s.model, &mut s.values);
            return Err(Failure::error(format!(
                "fmi2ExitInitializationMode: output {} = {x} is not finite at the start time {} s: the parameters \
                 give no valid initial state",
                v.name, s.start_time
            )));
        }
        self.phase = match self.interface {
            Interface::CoSimulation => Phase::StepComplete,
            Interface::ModelExchange => Phase::EventMode,
        };
        self.outputs_stale = false;
        Ok(())
    }

    pub fn terminate(&mut self) -> Result<(), Failure> {
        let s = &mut self.snapshot;
        s.model.terminate(&mut s.values, &self.logger);
        self.phase = Phase::Terminated;
        Ok(())
    }

    pub fn reset(&mut self) -> Result<(), Failure> {
        self.snapshot = Self::fresh(self.snapshot.api);
        self.phase = Phase::Instantiated;
        Ok(())
    }

    /// The variable `vr`, which must be of type `access` as `type_of` names a variable's type
    /// (FMI 2.0 and 3.0 name and group the types differently).
    fn variable_typed(
        &self,
        vr: u32,
        access: &str,
        type_of: fn(Kind) -> &'static str,
        function: &str,
    ) -> Result<&'static Variable, Failure> {
        let info = M::info();
        let v = info.variable(vr).ok_or_else(|| {
            Failure::error(format!(
                "{function}: unknown value reference {vr} (this FMU has value references 0 to {})",
                info.variables.len().saturating_sub(1)
            ))
        })?;
        if type_of(v.kind) != access {
            return Err(Failure::error(format!(
                "{function}: variable {} (value reference {vr}) is of type {}, not {access}",
                v.name,
                type_of(v.kind)
            )));
        }
        Ok(v)
    }

    /// Outputs in Initialization Mode: computed only from a set-up that passes its checks, and
    /// never non-finite; otherwise the values as set ([`Model::outputs_as_set`]).
    pub(crate) fn refresh_initial_outputs(&mut self) {
        if self.phase != Phase::InitializationMode {
            return;
        }
        let valid = self.check_setup().is_ok();
        let s = &mut self.snapshot;
        if valid {
            s.model.initial_outputs(&mut s.values);
        }
        if !valid || non_finite_output(M::info(), &s.values).is_some() {
            show_as_set(&s.model, &mut s.values);
        }
    }

    /// Read the declared variables `vrs` into `out` as the getter of `T` does, with its checks
    /// and messages (`T`: a version's type, `fmi2::abi::Real`, `fmi3::abi::Float64`, ...): for
    /// the front-ends' getters and for Rust callers (the models' tests) alike.
    pub fn get<T: Access + ?Sized>(&mut self, vrs: &[u32], out: &mut [T::Out]) -> Result<(), Failure> {
        self.get_typed(T::GET, T::NAME, T::TYPE_OF, vrs, out, T::read)
    }

    /// Read `vrs`, all of C type `access` as `type_of` names a variable's type, into `out` with
    /// `read`: [`Self::get`], and the String getters.
    pub fn get_typed<T>(
        &mut self,
        function: &str,
        access: &str,
        type_of: fn(Kind) -> &'static str,
        vrs: &[u32],
        out: &mut [T],
        read: impl Fn(&Value) -> T,
    ) -> Result<(), Failure> {
        for vr in vrs {
            self.variable_typed(*vr, access, type_of, function)?;
        }
        self.refresh_initial_outputs();
        self.refresh_continuous_outputs();
        // In Model Exchange the outputs follow the inputs and states the master set, which
        // may be beyond what the model represents (a force of 1e308 N): refuse, as
        // fmi2GetDerivatives does, rather than hand out inf or NaN.
        if let Some((v, x)) = non_finite(M::info(), &self.snapshot.values, vrs) {
            return Err(Failure::error(format!(
                "{function} at t = {} s: {} = {x} is not finite (the inputs or states are beyond what the model can \
                 represent)",
                self.snapshot.time, v.name
            )));
        }
        for (vr, o) in vrs.iter().zip(out.iter_mut()) {
            *o = read(&self.snapshot.values.slots()[*vr as usize]);
        }
        Ok(())
    }

    /// Pointers into the instance's own value storage, no copy: they stay valid until the
    /// variable changes or the instance is freed, longer than the standard asks (until the next
    /// call on the instance).
    pub fn get_string(&mut self, vrs: &[u32], out: &mut [*const c_char]) -> Result<(), Failure> {
        self.get_typed("fmi2GetString", "String", Kind::access_type, vrs, out, |v| {
            if let Value::String(s) = v {
                s.as_ptr()
            } else {
                c"".as_ptr()
            }
        })
    }

    /// Set the declared variables `vrs` to `values` as the setter of `T` does (see
    /// [`Self::get`]): each variable settable in the current state, in its range, finite, an
    /// item of its enumeration. Whether the setter may be called in this state at all
    /// ([`Access::SET_ALLOWED`]) the front-ends check before.
    pub fn set<T: Access + ?Sized>(&mut self, vrs: &[u32], values: &[T::In]) -> Result<(), Failure> {
        self.set_typed(T::SET, T::NAME, T::TYPE_OF, vrs, values, T::write)
    }

    /// Validate all values first, then store them all: a refused call changes nothing. `vrs`
    /// are all of C type `access` as `type_of` names a variable's type: [`Self::set`], and the
    /// String setters.
    pub fn set_typed<T: Clone>(
        &mut self,
        function: &str,
        access: &str,
        type_of: fn(Kind) -> &'static str,
        vrs: &[u32],
        values: &[T],
        convert: impl Fn(T) -> Value,
    ) -> Result<(), Failure> {
        let info = M::info();
        for (vr, value) in vrs.iter().zip(values) {
            let v = self.variable_typed(*vr, access, type_of, function)?;
            if !v.settable_in(self.phase) {
                return Err(Failure::error(format!(
                    "{function}: variable {} ({:?}, {:?}) cannot be set in state {}",
                    v.name,
                    v.causality,
                    v.variability,
                    self.api().phase_name(self.phase)
                )));
            }
            let converted = convert(value.clone());
            if matches!(self.phase, Phase::StepComplete | Phase::EventMode) && v.causality == Causality::Parameter {
                // Tunable parameters change during the run: check their range now, as
                // fmi2ExitInitializationMode does for the others.
                let x = match converted {
                    Value::Real(x) => Some(x),
                    Value::Integer(i) => Some(i as f64),
                    _ => None,
                };
                if let Some(x) = x {
                    if v.min.is_some_and(|m| x < m) || v.max.is_some_and(|m| x > m) {
                        return Err(Failure::error(format!(
                            "{function}: {} = {x} is outside its range [{}, {}]",
                            v.name,
                            v.min.map_or("-inf".into(), |m| m.to_string()),
                            v.max.map_or("inf".into(), |m| m.to_string())
                        )));
                    }
                }
            }
            match (converted, v.kind) {
                (Value::Real(x), _) if !x.is_finite() => {
                    return Err(Failure::error(format!(
                        "{function}: {} = {x} is not a finite number (value reference {vr})",
                        v.name
                    )))
                }
                (Value::Integer(x), Kind::Enumeration(t)) => {
                    if let Some(e) = info.enumerations.iter().find(|e| e.name == t) {
                        if !e.items.iter().any(|i| i.value == x) {
                            let items: Vec<String> =
                                e.items.iter().map(|i| format!("{} = {}", i.value, i.name)).collect();
                            return Err(Failure::error(format!(
                                "{function}: {} = {x} is not an item of {t} ({})",
                                v.name,
                                items.join(", ")
                            )));
                        }
                    }
                }
                _ => {}
            }
        }
        if matches!(self.phase, Phase::EventMode | Phase::ContinuousTimeMode) {
            // Model Exchange: the outputs follow the new inputs when next read.
            for (vr, value) in vrs.iter().zip(values) {
                *self.snapshot.values.slot_mut(*vr) = convert(value.clone());
            }
            self.outputs_stale = true;
            return Ok(());
        }
        let input_changed = self.phase == Phase::StepComplete
            && vrs.iter().any(|vr| info.variables[*vr as usize].causality == Causality::Input);
        // Outputs with direct feedthrough are recomputed: keep what was there (and the inputs)
        // in case they come out non-finite (a finite but absurd input).
        let s = &mut self.snapshot;
        let checked = input_changed && self.feedthrough;
        let before = if checked { backup(&mut self.backup, s, &self.outputs, vrs) } else { None };
        for (vr, value) in vrs.iter().zip(values) {
            *s.values.slot_mut(*vr) = convert(value.clone());
        }
        if input_changed {
            s.model.inputs_changed(&mut s.values, s.time, &self.logger);
        }
        if checked {
            if let Some((v, x)) = non_finite(info, &s.values, &self.real_outputs) {
                let kept = match before {
                    Some(b) => {
                        b.restore(s);
                        "the inputs and outputs are left as they were"
                    }
                    None => "the model cannot be rewound",
                };
                return Err(Failure::error(format!(
                    "{function}: with these inputs output {} = {x} is not finite; the call is refused and {kept}",
                    v.name
                )));
            }
        }
        Ok(())
    }

    pub fn set_string(&mut self, vrs: &[u32], v: Vec<String>) -> Result<(), Failure> {
        self.set_typed("fmi2SetString", "String", Kind::access_type, vrs, &v, |s: String| Value::string(&s))
    }

    pub fn do_step(&mut self, t: f64, h: f64) -> Result<(), Failure> {
        let s = &mut self.snapshot;
        if !(h.is_finite() && h > 0.0) {
            return Err(Failure::error(format!("fmi2DoStep: communicationStepSize {h} must be finite and > 0")));
        }
        if !t.is_finite() || (t - s.time).abs() > 1e-9 * (1.0 + s.time.abs()) {
            return Err(Failure::error(format!(
                "fmi2DoStep: currentCommunicationPoint {t} s is not the FMU's current time {} s",
                s.time
            )));
        }
        if !(t + h).is_finite() {
            return Err(Failure::error(format!(
                "fmi2DoStep: the step from {t} s by {h} s ends beyond the largest time"
            )));
        }
        if let Some(stop) = s.stop_time {
            if t + h > stop + 1e-9 * (1.0 + stop.abs()) {
                return Err(Failure::error(format!(
                    "fmi2DoStep: step to {} s goes beyond the stopTime {stop} s set in fmi2SetupExperiment",
                    t + h
                )));
            }
        }
        // The state before the step, to keep when the step fails. A model coupled to the world
        // outside (a rig) cannot be copied; it cannot be rewound either.
        let before = backup(&mut self.backup, s, &self.outputs, &[]);
        let kept = |s: &mut Snapshot<M>, before: Option<&mut Backup<M>>| match before {
            Some(b) => {
                b.restore(s);
                format!("the state at t = {t} s is kept")
            }
            None => "the model cannot be rewound to t (its state cannot be copied)".to_string(),
        };
        match s.model.do_step(&mut s.values, t, h, &self.logger) {
            Ok(()) => {
                if let Some((v, x)) = non_finite(M::info(), &s.values, &self.real_outputs) {
                    let kept = kept(s, before);
                    return Err(Failure::error(format!(
                        "fmi2DoStep at t = {t} s: output {} = {x} is not finite at t = {} s; the step is refused and {kept}",
                        v.name,
                        t + h
                    )));
                }
                s.time = t + h;
                s.last_successful_time = s.time;
                Ok(())
            }
            Err(StepFailure::Error(m)) => {
                let kept = kept(s, before);
                Err(Failure::error(format!("fmi2DoStep at t = {t} s: {m}; {kept}")))
            }
            Err(StepFailure::Retry(m)) => {
                let kept = kept(s, before);
                s.last_successful_time = t;
                self.phase = Phase::StepFailed;
                Err(Failure::discard(format!(
                    "fmi2DoStep at t = {t} s with h = {h} s: {m}; {kept} (fmi2LastSuccessfulTime): restore a saved \
                     FMU state and retry with a smaller communication step"
                )))
            }
            Err(StepFailure::Discard { last_time, message }) => {
                s.time = last_time;
                s.last_successful_time = last_time;
                s.terminated = true;
                self.phase = Phase::StepFailed;
                Err(Failure::discard(format!("fmi2DoStep at t = {t} s: {message}")))
            }
        }
    }

    pub fn last_successful_time(&self) -> f64 {
        self.snapshot.last_successful_time
    }
    pub fn terminated_by_model(&self) -> bool {
        self.snapshot.terminated
    }

    /// Whether the model lets its current state be taken (see [`Model::check_state_access`]).
    pub fn check_state_access(&self, function: &str) -> Result<(), Failure> {
        self.snapshot
            .model
            .check_state_access(&self.snapshot.values)
            .map_err(|m| Failure::error(format!("{function}: {m}")))
    }

    pub fn get_state(&self) -> Snapshot<M> {
        let mut s = self.snapshot.clone();
        s.phase = self.phase;
        s
    }

    pub fn set_state(&mut self, state: &Snapshot<M>) -> Result<(), Failure> {
        if !state.phase.belongs_to(self.interface) {
            return Err(Failure::error(format!(
                "fmi2SetFMUstate: the state was taken in state {} of another interface; this instance is {}",
                self.api().phase_name(state.phase),
                self.api().interface_name(self.interface)
            )));
        }
        self.snapshot = state.clone();
        self.phase = state.phase;
        self.outputs_stale = matches!(self.phase, Phase::EventMode | Phase::ContinuousTimeMode);
        Ok(())
    }

    /// Serialized form: magic, format version, GUID, payload, FNV-1a checksum.
    pub fn serialize(state: &Snapshot<M>) -> Vec<u8> {
        let mut payload = StateWriter::default();
        payload.u32(state.phase as u32);
        payload.f64(state.time);
        payload.f64(state.start_time);
        payload.u8(state.stop_time.is_some() as u8);
        payload.f64(state.stop_time.unwrap_or(0.0));
        payload.f64(state.last_successful_time);
        payload.u8(state.terminated as u8);
        state.values.save(&mut payload);
        let mut model = StateWriter::default();
        state.model.save(&mut model);
        payload.bytes(&model.bytes);

        let mut w = StateWriter::default();
        w.bytes.extend_from_slice(SERIAL_MAGIC);
        w.u32(SERIAL_VERSION);
        w.str(&state.api.token(M::info()));
        w.bytes(&payload.bytes);
        let checksum = fnv1a(&w.bytes, 0);
        w.u64(checksum);
        w.bytes
    }

    /// A state serialized by an FMI 2.0 instance of this model.
    pub fn deserialize(data: &[u8]) -> Result<Snapshot<M>, StateError> {
        Self::deserialize_for(Api::Fmi2, data)
    }

    /// A state serialized by an instance of this model created through `api` (the token in
    /// the buffer must be that version's).
    pub fn deserialize_for(api: Api, data: &[u8]) -> Result<Snapshot<M>, StateError> {
        let info = M::info();
        if data.len() < SERIAL_MAGIC.len() + 4 + 8 || &data[..8] != SERIAL_MAGIC {
            return Err(StateError::NoHeader { len: data.len(), model: info.model_identifier });
        }
        let (body, tail) = data.split_at(data.len() - 8);
        let mut r = StateReader::new(&data[8..]);
        let version = r.u32()?;
        if version != SERIAL_VERSION {
            return Err(StateError::Version { found: version, expected: SERIAL_VERSION });
        }
        let their_guid = r.string()?;
        let our_guid = api.token(info);
        if their_guid != our_guid {
            return Err(StateError::OtherFmu { theirs: their_guid, model: info.model_identifier, ours: our_guid });
        }
        let checksum = u64::from_le_bytes(tail.try_into().unwrap());
        if fnv1a(body, 0) != checksum {
            return Err(StateError::Checksum);
        }
        let payload = r.bytes()?;
        if r.remaining() != 8 {
            return Err(StateError::TrailingBytes);
        }
        let mut p = StateReader::new(payload);
        let mut s = Self::fresh(api);
        let phase = p.u32()?;
        s.phase = Phase::from_bits(phase).ok_or(StateError::Phase(phase))?;
        s.time = p.f64()?;
        s.start_time = p.f64()?;
        let has_stop = p.u8()? != 0;
        let stop = p.f64()?;
        s.stop_time = has_stop.then_some(stop);
        s.last_successful_time = p.f64()?;
        s.terminated = p.u8()? != 0;
        s.values.load(&mut p)?;
        let model = p.bytes()?;
        let mut mr = StateReader::new(model);
        s.model.load(&mut mr, &s.values)?;
        if mr.remaining() != 0 || p.remaining() != 0 {
            return Err(StateError::TrailingModelBytes);
        }
        Ok(s)
    }
}

/// Copy the `outputs` and `extra` slots and the model of `s` into `slot` (reusing its
/// allocation), if the model allows a copy of its state ([`Model::check_state_access`]).
fn backup<'a, M: Model>(
    slot: &'a mut Option<Backup<M>>,
    s: &Snapshot<M>,
    outputs: &[u32],
    extra: &[u32],
) -> Option<&'a mut Backup<M>> {
    if s.model.check_state_access(&s.values).is_err() {
        return None;
    }
    let b = match slot {
        Some(b) => {
            b.model.clone_from(&s.model);
            b
        }
        None => slot.insert(Backup { slots: Vec::with_capacity(outputs.len() + 4), model: s.model.clone() }),
    };
    b.slots.clear();
    let slots = s.values.slots();
    for vr in outputs.iter().chain(extra) {
        let v = match &slots[*vr as usize] {
            Value::Real(x) => Value::Real(*x),
            other => other.clone(),
        };
        b.slots.push((*vr, v));
    }
    Some(b)
}

impl<M: Model> Backup<M> {
    /// Put slots and model back into `s` (the model by swap: the backup holds the failed one).
    fn restore(&mut self, s: &mut Snapshot<M>) {
        for (vr, v) in self.slots.drain(..).rev() {
            *s.values.slot_mut(vr) = v;
        }
        std::mem::swap(&mut s.model, &mut self.model);
    }
}

/// The first of the Real variables `vrs` that is not finite.
fn non_finite(info: &'static ModelInfo, values: &Values, vrs: &[u32]) -> Option<(&'static Variable, f64)> {
    vrs.iter().find_map(|vr| match values.slots()[*vr as usize] {
        Value::Real(x) if !x.is_finite() => Some((&info.variables[*vr as usize], x)),
        _ => None,
    })
}

/// Outputs for a set-up that gives none: start values, then what the model shows as set
/// ([`Model::outputs_as_set`]), never a non-finite value.
fn show_as_set<M: Model>(model: &M, values: &mut Values) {
    reset_outputs(M::info(), values);
    model.outputs_as_set(values);
    if non_finite_output(M::info(), values).is_some() {
        reset_outputs(M::info(), values);
    }
}

/// The first Real output (or local) that is not finite. Parameters and inputs need no check:
/// the setters refuse non-finite values.
fn non_finite_output(info: &'static ModelInfo, values: &Values) -> Option<(&'static Variable, f64)> {
    info.variables.iter().find_map(|v| match values.slots()[v.vr as usize] {
        Value::Real(x) if !x.is_finite() && matches!(v.causality, Causality::Output | Causality::Local) => Some((v, x)),
        _ => None,
    })
}

/// Every output (and local) back to its start value (0, false or "" without one).
fn reset_outputs(info: &'static ModelInfo, values: &mut Values) {
    let start = Values::from_start(info);
    for v in info.variables {
        if matches!(v.causality, Causality::Output | Causality::Local) {
            *values.slot_mut(v.vr) = start.slots()[v.vr as usize].clone();
        }
    }
}
