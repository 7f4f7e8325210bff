//! `IPC_Plant`: the cart-pendulum of `ipc-physics` behind the FMI 2.0 interfaces, Co-Simulation
//! (its own error-controlled integrator with event location) and Model Exchange (the master
//! integrates; the contact mode is a discrete state). This file is the whole FMU: its variables
//! (declared once), and how they map onto the model.
#![allow(non_snake_case)]

use fmi_export::prelude::*;
use fmi_export::values::{types, Var};
use fmi_export::variables::EnumItem;
use ipc_physics::{
    Actuator, ActuatorParams, EndStops, PhysicalParams, Plant, PlantParams, ParameterError, SensorModel, State, StepError, PARAMETERS,
};
use ipc_physics::plant::EVENT_INDICATORS;

const fn real(x: f64) -> Option<Start> {
    Some(Start::Real(x))
}

fmi_export::declare_variables! {
    // Input
    F: Real { causality: Input, variability: Continuous, unit: Some("N"), start: real(0.0),
        description: "Force applied to the cart by the drive (held constant over each communication step)" },
    // True state
    x: Real { causality: Output, variability: Continuous, unit: Some("m"),
        description: "Cart position along the rail, from the rail centre" },
    x_dot: Real { causality: Output, variability: Continuous, unit: Some("m/s"), description: "Cart velocity" },
    theta: Real { causality: Output, variability: Continuous, unit: Some("rad"), display_unit: Some("deg"),
        description: "Pendulum angle from the upright, positive with the bob towards +x" },
    theta_dot: Real { causality: Output, variability: Continuous, unit: Some("rad/s"), display_unit: Some("deg/s"),
        description: "Pendulum angular velocity" },
    // Sensors
    x_meas: Real { causality: Output, variability: Continuous, unit: Some("m"),
        description: "Measured cart position: true position plus sensor noise, quantised to x_resolution" },
    theta_meas: Real { causality: Output, variability: Continuous, unit: Some("rad"), display_unit: Some("deg"),
        description: "Measured pendulum angle: true angle plus noise, quantised to theta_resolution" },
    F_friction: Real { causality: Output, variability: Continuous, unit: Some("N"),
        description: "Horizontal force of the rail on the cart (dry, Stribeck and viscous friction; end-stop reaction, drag, spring and constant force excluded)" },
    F_drive: Real { causality: Output, variability: Continuous, unit: Some("N"),
        description: "Force the drive applies to the cart now: F through the actuator model (delay, gain, dead zone, force limit, then the first-order lag of actuator_time_constant)" },
    cart_stuck: Boolean { causality: Output, variability: Discrete,
        description: "True while static friction (or an end stop) holds the cart at rest" },
    // Initial state
    x0: Real { causality: Parameter, variability: Fixed, unit: Some("m"), start: real(0.0),
        description: "Initial cart position" },
    x_dot0: Real { causality: Parameter, variability: Fixed, unit: Some("m/s"), start: real(0.0),
        description: "Initial cart velocity" },
    theta0: Real { causality: Parameter, variability: Fixed, unit: Some("rad"), display_unit: Some("deg"), start: real(0.0),
        description: "Initial pendulum angle from the upright" },
    theta_dot0: Real { causality: Parameter, variability: Fixed, unit: Some("rad/s"), display_unit: Some("deg/s"), start: real(0.0),
        description: "Initial pendulum angular velocity" },
    // Mechanics (paper, Table 3)
    // An open bound (> 0) has no FMI `min` (which is inclusive): the description says it and
    // fmi2ExitInitializationMode refuses the value (`ipc_physics::PARAMETERS`' range check).
    cart_mass: Real { causality: Parameter, variability: Fixed, unit: Some("kg"), start: real(2.1),
        description: "Cart mass M; must be > 0 (checked at initialisation)" },
    pendulum_mass: Real { causality: Parameter, variability: Fixed, unit: Some("kg"), start: real(0.65),
        description: "Pendulum mass m; must be > 0 (checked at initialisation)" },
    pendulum_length: Real { causality: Parameter, variability: Fixed, unit: Some("m"), start: real(0.3729),
        description: "Distance l from the pivot to the pendulum's centre of mass; the point mass's distance L while pendulum_inertia = 0; must be > 0 (checked at initialisation)" },
    gravity: Real { causality: Parameter, variability: Fixed, unit: Some("m/s2"), start: real(9.81), min: Some(0.0),
        description: "Gravitational acceleration g" },
    // Rail friction (paper, section 5, Uncertain System 1)
    friction_model: Enumeration("FrictionModel") { causality: Parameter, variability: Fixed, start: Some(Start::Integer(0)),
        description: "Dry rail friction: none, or the paper's position-dependent level Fs(x) = F0 + a cos(k x) + b sin(k x)" },
    friction_F0: Real { causality: Parameter, variability: Fixed, unit: Some("N"), start: real(11.1216),
        description: "Mean level F0 of the paper friction curve" },
    friction_a: Real { causality: Parameter, variability: Fixed, unit: Some("N"), start: real(-2.8256),
        description: "Cosine amplitude a of the paper friction curve" },
    friction_b: Real { causality: Parameter, variability: Fixed, unit: Some("N"), start: real(-2.57),
        description: "Sine amplitude b of the paper friction curve" },
    friction_k: Real { causality: Parameter, variability: Fixed, unit: Some("rad/m"), start: real(32.34),
        description: "Spatial frequency k of the paper friction curve" },
    cart_coulomb_friction: Real { causality: Parameter, variability: Fixed, unit: Some("N"), start: real(0.0), min: Some(0.0),
        description: "Constant dry friction level added to the rail friction (stick-slip like the paper curve)" },
    cart_viscous_friction: Real { causality: Parameter, variability: Fixed, unit: Some("N.s/m"), start: real(0.0), min: Some(0.0),
        description: "Viscous friction coefficient b between cart and rail" },
    pivot_damping: Real { causality: Parameter, variability: Fixed, unit: Some("N.m.s/rad"), start: real(0.0), min: Some(0.0),
        description: "Viscous damping coefficient c at the pendulum pivot" },
    pivot_coulomb_friction: Real { causality: Parameter, variability: Fixed, unit: Some("N.m"), start: real(0.0), min: Some(0.0),
        description: "Dry friction torque at the pivot, regularised as tau * w / sqrt(w^2 + pivot_friction_velocity^2)" },
    pivot_friction_velocity: Real { causality: Parameter, variability: Fixed, unit: Some("rad/s"), start: real(1e-3),
        description: "Regularisation rate of the pivot dry friction (below it the pendulum creeps instead of sticking); must be > 0 (checked at initialisation)" },
    cart_fixed: Boolean { causality: Parameter, variability: Fixed, start: Some(Start::Boolean(false)),
        description: "Clamp the cart to the rail (a pendulum on a fixed pivot; F has no effect)" },
    // Drive
    actuator_gain: Real { causality: Parameter, variability: Fixed, unit: Some("1"), start: real(1.0),
        description: "Force applied per newton commanded beyond the dead zone" },
    actuator_deadzone: Real { causality: Parameter, variability: Fixed, unit: Some("N"), start: real(0.0), min: Some(0.0),
        description: "Commands with |F| below it produce no force; above it |F| - actuator_deadzone acts" },
    input_delay: Real { causality: Parameter, variability: Fixed, unit: Some("s"), start: real(0.0), min: Some(0.0), max: Some(10.0),
        description: "Transport delay from the command F to the force on the cart" },
    // Rail end stops
    end_stops: Boolean { causality: Parameter, variability: Fixed, start: Some(Start::Boolean(false)),
        description: "Model the rail end stops at +/-rail_half_length (impact with end_stop_restitution)" },
    rail_half_length: Real { causality: Parameter, variability: Fixed, unit: Some("m"), start: real(1.0),
        description: "Half the rail length: position of the end stops (the paper's rail is 2 m); must be > 0 (checked at initialisation)" },
    end_stop_restitution: Real { causality: Parameter, variability: Fixed, unit: Some("1"), start: real(0.0), min: Some(0.0), max: Some(1.0),
        description: "Coefficient of restitution of an end-stop impact (0 plastic, 1 elastic)" },
    // Sensor model
    x_noise_amplitude: Real { causality: Parameter, variability: Fixed, unit: Some("m"), start: real(0.0),
        description: "Amplitude a of the paper's position noise a (sin 30t + sin 50t + sin 70t) on x_meas (paper: 0.003)" },
    x_noise_std: Real { causality: Parameter, variability: Fixed, unit: Some("m"), start: real(0.0), min: Some(0.0),
        description: "Standard deviation of white Gaussian noise on x_meas" },
    theta_noise_std: Real { causality: Parameter, variability: Fixed, unit: Some("rad"), start: real(0.0), min: Some(0.0),
        description: "Standard deviation of white Gaussian noise on theta_meas" },
    noise_seed: Integer { causality: Parameter, variability: Fixed, start: Some(Start::Integer(1)),
        description: "Seed of the Gaussian sensor noise (the noise is a function of seed and time)" },
    x_resolution: Real { causality: Parameter, variability: Fixed, unit: Some("m"), start: real(0.0), min: Some(0.0),
        description: "Cart encoder resolution: x_meas is rounded to a multiple of it (0 = off; else at least 1e-12 m)" },
    theta_resolution: Real { causality: Parameter, variability: Fixed, unit: Some("rad"), start: real(0.0), min: Some(0.0),
        description: "Pendulum encoder resolution: theta_meas is rounded to a multiple of it (0 = off; else at least 1e-12 rad)" },
    theta_sensor_offset: Real { causality: Parameter, variability: Fixed, unit: Some("rad"), display_unit: Some("deg"), start: real(0.0),
        description: "Constant offset added to theta_meas (misaligned encoder zero)" },
    // Numerics
    integrator_tolerance: Real { causality: Parameter, variability: Fixed, unit: Some("1"), start: real(1e-10), min: Some(1e-14), max: Some(1e-3),
        description: "Relative and absolute tolerance of the error-controlled Dormand-Prince integrator inside fmi2DoStep" },
    // ---- Wider physics (issue 11). Declared after the original variables so that their value
    // references stay. Every effect is off at its start value.
    pendulum_inertia: Real { causality: Parameter, variability: Fixed, unit: Some("kg.m2"), start: real(0.0), min: Some(0.0),
        description: "Inertia J of the pendulum about its centre of mass; the pivot inertia is J + m l^2 (l = pendulum_length, the pivot-to-centre-of-mass distance). 0 = point mass; a uniform rod of length L_rod: pendulum_length = L_rod/2, pendulum_inertia = m L_rod^2/12" },
    cart_spring_stiffness: Real { causality: Parameter, variability: Fixed, unit: Some("N/m"), start: real(0.0), min: Some(0.0),
        description: "Stiffness k of a spring pulling the cart to cart_spring_rest_position: force -k (x - x_rest) on the cart" },
    cart_spring_rest_position: Real { causality: Parameter, variability: Fixed, unit: Some("m"), start: real(0.0),
        description: "Rest position x_rest of the cart spring" },
    cart_stribeck_friction: Real { causality: Parameter, variability: Fixed, unit: Some("N"), start: real(0.0), min: Some(0.0),
        description: "Static friction F_s above the kinetic level F_k (cart_coulomb_friction plus the paper curve if on): sliding friction F_k + F_s exp(-(x_dot/v_s)^2) against the velocity; the cart sticks while the force needed to hold it is <= F_k + F_s" },
    cart_stribeck_velocity: Real { causality: Parameter, variability: Fixed, unit: Some("m/s"), start: real(0.01),
        description: "Stribeck velocity v_s of the decay from static to kinetic friction; must be > 0 (checked at initialisation)" },
    cart_quadratic_drag: Real { causality: Parameter, variability: Fixed, unit: Some("N.s2/m2"), start: real(0.0), min: Some(0.0),
        description: "Quadratic (air) drag c on the cart: force -c |x_dot| x_dot (not part of F_friction)" },
    pendulum_quadratic_drag: Real { causality: Parameter, variability: Fixed, unit: Some("N.m.s2"), start: real(0.0), min: Some(0.0),
        description: "Quadratic (air) drag c of the pendulum arm: torque -c |theta_dot| theta_dot at the pivot" },
    cart_constant_force: Real { causality: Parameter, variability: Fixed, unit: Some("N"), start: real(0.0),
        description: "Constant force on the cart towards +x (tilted rail, cable drag); static friction must hold it too" },
    actuator_force_limit: Real { causality: Parameter, variability: Fixed, unit: Some("N"), start: real(0.0), min: Some(0.0),
        description: "Drive saturation: the force after gain and dead zone is clamped to +/- actuator_force_limit; 0 = no limit" },
    // ---- Drive lag (issue 20). The force limit acts on the lag's input, as a drive's current
    // limit clamps the commanded current; F_drive is the lag's state, saved with the FMU state.
    actuator_time_constant: Real { causality: Parameter, variability: Fixed, unit: Some("s"), start: real(0.0), min: Some(0.0), max: Some(10.0),
        description: "Time constant tau of the first-order drive lag (motor current and belt): tau dF_drive/dt = F_map - F_drive, F_map = F after input_delay, actuator_gain, actuator_deadzone and actuator_force_limit; the lag starts at rest at the initial F; 0 = no lag (must be 0 in Model Exchange)" },
    // ---- Model Exchange (issue 19): the derivatives of the continuous states x, x_dot, theta,
    // theta_dot, in the contact mode of the last event. In co-simulation they are written at each
    // communication point too.
    der_x: Real { causality: Local, variability: Continuous, unit: Some("m/s"), derivative_of: Some("x"),
        description: "Time derivative of x (0 while the cart is stuck)" },
    der_x_dot: Real { causality: Local, variability: Continuous, unit: Some("m/s2"), derivative_of: Some("x_dot"),
        description: "Time derivative of x_dot, the cart acceleration (0 while the cart is stuck)" },
    der_theta: Real { causality: Local, variability: Continuous, unit: Some("rad/s"), derivative_of: Some("theta"),
        description: "Time derivative of theta" },
    der_theta_dot: Real { causality: Local, variability: Continuous, unit: Some("rad/s2"), derivative_of: Some("theta_dot"),
        description: "Time derivative of theta_dot, the pendulum's angular acceleration" },
}

static FRICTION_MODEL: EnumType = EnumType {
    name: "FrictionModel",
    description: "Dry friction between rail and cart",
    items: &[
        EnumItem { name: "none", value: 0, description: "No dry rail friction" },
        EnumItem {
            name: "paper",
            value: 1,
            description: "Fs(x) = F0 + a cos(k x) + b sin(k x) against the velocity, with stick-slip",
        },
    ],
};

use fmi_export::variables::units::*;
// Units of the wider physics, not in the export layer's list (exponents of kg m s A K mol cd rad).
const KG_M2: Unit = Unit { name: "kg.m2", base: [1, 2, 0, 0, 0, 0, 0, 0], display: &[] };
const N_PER_M: Unit = Unit { name: "N/m", base: [1, 0, -2, 0, 0, 0, 0, 0], display: &[] };
const N_S2_PER_M2: Unit = Unit { name: "N.s2/m2", base: [1, -1, 0, 0, 0, 0, 0, 0], display: &[] };
const N_M_S2: Unit = Unit { name: "N.m.s2", base: [1, 2, 0, 0, 0, 0, 0, 0], display: &[] };
// The pendulum's angular acceleration (Model Exchange's der_theta_dot).
const RAD_PER_S2: Unit = Unit { name: "rad/s2", base: [0, 0, -2, 0, 0, 0, 0, 1], display: &[] };
static UNITS: &[Unit] = &[
    ONE, S, M, M_PER_S, M_PER_S2, RAD, RAD_PER_S, RAD_PER_M, KG, N, N_M, N_S_PER_M, N_M_S_PER_RAD, KG_M2, N_PER_M,
    N_S2_PER_M2, N_M_S2, RAD_PER_S2,
];

pub static INFO: ModelInfo = ModelInfo {
    model_name: "IPC_Plant",
    model_identifier: "IPC_Plant",
    description: "High-friction inverted pendulum on a cart: nonlinear point-mass cart-pendulum (paper eq. 3) with \
                  position-dependent rail friction and exact stick-slip, optional viscous friction, pivot damping, \
                  end stops, sensor noise and encoder quantisation; optionally a physical pendulum, Stribeck \
                  friction, a cart spring, quadratic drag, a constant force, drive saturation and a first-order drive lag",
    author: "IPC reference implementation",
    version: env!("CARGO_PKG_VERSION"),
    copyright: "IPC reference implementation contributors",
    license: "MIT OR Apache-2.0",
    variables: VARIABLES,
    enumerations: std::slice::from_ref(&FRICTION_MODEL),
    units: UNITS,
    default_experiment: DefaultExperiment { start_time: 0.0, stop_time: 10.0, tolerance: 1e-6, step_size: 1e-3 },
    model_exchange: Some(ModelExchange { event_indicators: EVENT_INDICATORS }),
    needs_resources: false,
    guid_cache: std::sync::OnceLock::new(),
};

/// The plant FMU: physics from `ipc-physics`, set up from the parameters at initialisation.
#[derive(Clone)]
pub struct PlantFmu {
    running: Option<Running>,
}

/// A plant after initialisation: physics, drive and sensors.
#[derive(Clone)]
struct Running {
    plant: Plant,
    actuator: Actuator,
    sensor: SensorModel,
}

/// Everything the parameters determine.
struct Setup {
    /// `rail_half_length` as set, checked whether or not the end stops are on.
    rail_half_length: f64,
    params: PlantParams,
    stops: Option<EndStops>,
    tolerance: f64,
    initial: State,
    sensor: SensorModel,
    actuator: ActuatorParams,
}

/// The physical parameters from their FMU variables, row by row of `ipc_physics::PARAMETERS`
/// (the tests check that every row is a Real parameter of this FMU with the table's unit and
/// range, and that every other Real parameter is accounted for).
pub fn physical_parameters(v: &Values) -> PhysicalParams {
    let mut p = PhysicalParams { plant: PlantParams::PAPER, actuator: ActuatorParams::IDEAL };
    for row in PARAMETERS {
        // A row that is not a Real variable of this FMU keeps its default; the tests catch it.
        if let Some(x) = VARIABLES.iter().find(|d| d.name == row.name).and_then(|d| v.real_at(d.vr)) {
            *p.field_of(row) = x;
        }
    }
    p
}

/// Physics, drive and sensor model from the current variable values.
fn configure(v: &Values) -> Setup {
    let PhysicalParams { plant: mut params, actuator } = physical_parameters(v);
    params.cart_fixed = v.boolean(var::cart_fixed);
    params.rail_friction.position_dependent = v.integer(var::friction_model) == 1;
    let stops = v
        .boolean(var::end_stops)
        .then(|| EndStops { half_length: v.real(var::rail_half_length), restitution: v.real(var::end_stop_restitution) });
    let initial = State {
        x: v.real(var::x0),
        x_dot: v.real(var::x_dot0),
        theta: v.real(var::theta0),
        theta_dot: v.real(var::theta_dot0),
    };
    let sensor = SensorModel {
        x_noise_amplitude: v.real(var::x_noise_amplitude),
        x_noise_std: v.real(var::x_noise_std),
        theta_noise_std: v.real(var::theta_noise_std),
        seed: v.integer(var::noise_seed) as u32 as u64,
        x_resolution: v.real(var::x_resolution),
        theta_resolution: v.real(var::theta_resolution),
        theta_offset: v.real(var::theta_sensor_offset),
    };
    Setup {
        rail_half_length: v.real(var::rail_half_length),
        params,
        stops,
        tolerance: v.real(var::integrator_tolerance),
        initial,
        sensor,
        actuator,
    }
}

/// Finest encoder resolution accepted (0 switches quantisation off). A finer one is no encoder,
/// and one near the smallest f64 makes `value / resolution` overflow (theta_meas = inf).
const MIN_RESOLUTION: f64 = 1e-12;

/// The physics' parameter error as the export layer's: the parameter names are the FMU's.
fn setup_error(e: ParameterError) -> SetupError {
    SetupError::new(e.parameter, e.message)
}

impl Setup {
    /// Check the parameters and build the running plant at `start_time`.
    fn start(self, v: &Values, start_time: f64) -> Result<Running, SetupError> {
        self.actuator.check().map_err(setup_error)?;
        // The declaration has no (inclusive) FMI min for this open bound, so it is checked here,
        // end stops on or off, as the declared min of 0 did before.
        let half = self.rail_half_length;
        if !(half.is_finite() && half > 0.0) {
            return Err(SetupError::new("rail_half_length", format!("must be a finite value > 0 m, got {half}")));
        }
        for (name, r, unit) in
            [("x_resolution", self.sensor.x_resolution, "m"), ("theta_resolution", self.sensor.theta_resolution, "rad")]
        {
            if r != 0.0 && (r.is_nan() || r < MIN_RESOLUTION) {
                return Err(SetupError::new(name, format!("must be 0 (off) or at least {MIN_RESOLUTION} {unit}, got {r}")));
            }
        }
        let command = v.real(var::F);
        let actuator = Actuator::new(self.actuator, start_time, command);
        let plant = Plant::new(self.params, self.stops, self.tolerance, self.initial, actuator.applied_force())
            .map_err(setup_error)?;
        Ok(Running { plant, actuator, sensor: self.sensor })
    }
}

impl Running {
    /// Outputs after a communication step (or at initialisation): the drive force is the
    /// actuator's (after delay and lag).
    fn write_outputs(&self, v: &mut Values, time: f64) {
        self.write_outputs_with(v, time, self.actuator.applied_force());
    }

    /// Outputs with `drive_force` on the cart now.
    fn write_outputs_with(&self, v: &mut Values, time: f64, drive_force: f64) {
        let s = self.plant.state();
        v.set_real(var::x, s.x);
        v.set_real(var::x_dot, s.x_dot);
        v.set_real(var::theta, s.theta);
        v.set_real(var::theta_dot, s.theta_dot);
        let (xm, thm) = self.sensor.measure(time, s.x, s.theta);
        v.set_real(var::x_meas, xm);
        v.set_real(var::theta_meas, thm);
        v.set_real(var::F_friction, self.plant.friction_force());
        v.set_real(var::F_drive, drive_force);
        v.set_boolean(var::cart_stuck, self.plant.is_stuck());
        let [dx, dv, dth, dw] = self.plant.rates(drive_force);
        v.set_real(var::der_x, dx);
        v.set_real(var::der_x_dot, dv);
        v.set_real(var::der_theta, dth);
        v.set_real(var::der_theta_dot, dw);
    }

    /// Model Exchange: the force on the cart is the static map of the input F now (delay and
    /// lag are refused in ME, see `check_model_exchange`).
    fn me_drive_force(&self, v: &Values) -> f64 {
        self.actuator.params.force(v.real(var::F))
    }
}

/// Options that are not piecewise continuous in time, or need a state this FMU does not declare
/// in Model Exchange: each must be 0 there. Co-simulation computes them all.
const NOT_IN_MODEL_EXCHANGE: [(Var<types::Real>, &str, &str); 6] = [
    (var::input_delay, "input_delay", "a transport delay needs the history of F between the master's calls"),
    (
        var::actuator_time_constant,
        "actuator_time_constant",
        "the drive lag would be a fifth continuous state, which IPC_Plant does not declare in Model Exchange",
    ),
    (var::x_noise_std, "x_noise_std", "white noise is not piecewise continuous in time"),
    (var::theta_noise_std, "theta_noise_std", "white noise is not piecewise continuous in time"),
    (var::x_resolution, "x_resolution", "quantisation makes x_meas jump between events"),
    (var::theta_resolution, "theta_resolution", "quantisation makes theta_meas jump between events"),
];

impl Model for PlantFmu {
    fn info() -> &'static ModelInfo {
        &INFO
    }

    fn new() -> Self {
        PlantFmu { running: None }
    }

    fn check_parameters(&self, v: &Values) -> Result<(), SetupError> {
        configure(v).start(v, 0.0).map(|_| ())
    }

    fn initial_outputs(&self, v: &mut Values) {
        if let Ok(running) = configure(v).start(v, 0.0) {
            running.write_outputs(v, 0.0);
        }
    }

    /// Parameters not valid (yet): show the initial state as set.
    fn outputs_as_set(&self, v: &mut Values) {
        for (out, init) in
            [(var::x, var::x0), (var::x_dot, var::x_dot0), (var::theta, var::theta0), (var::theta_dot, var::theta_dot0)]
        {
            v.set_real(out, v.real(init));
        }
        v.set_real(var::x_meas, v.real(var::x0));
        v.set_real(var::theta_meas, v.real(var::theta0));
    }

    fn initialize(&mut self, v: &mut Values, start_time: f64, log: &Logger) -> Result<(), SetupError> {
        let running = configure(v).start(v, start_time)?;
        log.event(&format!("initialised: contact mode {:?}", running.plant.mode()));
        running.write_outputs(v, start_time);
        self.running = Some(running);
        Ok(())
    }

    fn do_step(&mut self, v: &mut Values, time: f64, h: f64, log: &Logger) -> Result<(), StepFailure> {
        let r = self.running.as_mut().ok_or_else(|| StepFailure::Error("plant is not initialised".into()))?;
        if time + h == time {
            // A step below the time resolution at `time` (h > 0, which the standard allows, but
            // t + h == t in f64): no time passes, so nothing moves and the call succeeds, as the
            // controller's does.
            r.write_outputs(v, time);
            return Ok(());
        }
        let mode_before = r.plant.mode();
        let stats = r.actuator.drive(&mut r.plant, time, h, v.real(var::F)).map_err(|e| match e {
            // A shorter step would be accepted: fmi2Discard, the state stays at `time`.
            StepError::WorkLimit { .. } => StepFailure::Retry(e.to_string()),
            _ => StepFailure::Error(e.to_string()),
        })?;
        if stats.events > 0 && log.events_enabled() {
            log.event(&format!(
                "t = {} s: {} contact event(s), mode {:?} -> {:?}",
                time + h,
                stats.events,
                mode_before,
                r.plant.mode()
            ));
        }
        r.write_outputs(v, time + h);
        Ok(())
    }

    fn check_model_exchange(&self, v: &Values) -> Result<(), SetupError> {
        for (var, name, why) in NOT_IN_MODEL_EXCHANGE {
            let x = v.real(var);
            if x != 0.0 {
                return Err(SetupError::new(
                    name,
                    format!("must be 0 in Model Exchange, got {x}: {why} (Co-Simulation supports it)"),
                ));
            }
        }
        Ok(())
    }

    fn continuous_states(&self, v: &Values, x: &mut [f64]) {
        match &self.running {
            Some(r) => x.copy_from_slice(&r.plant.continuous_states()),
            // Initialization Mode: the states as the outputs show them.
            None => {
                for (out, state) in x.iter_mut().zip([var::x, var::x_dot, var::theta, var::theta_dot]) {
                    *out = v.real(state);
                }
            }
        }
    }

    fn set_continuous_states(&mut self, x: &[f64]) {
        if let Some(r) = &mut self.running {
            r.plant.set_continuous_states([x[0], x[1], x[2], x[3]]);
        }
    }

    fn derivatives(&self, v: &Values, _time: f64, dx: &mut [f64]) {
        let compute = |r: &Running, dx: &mut [f64]| dx.copy_from_slice(&r.plant.rates(r.me_drive_force(v)));
        match &self.running {
            Some(r) => compute(r, dx),
            // Initialization Mode: from the plant the values would start.
            None => match configure(v).start(v, 0.0) {
                Ok(r) => compute(&r, dx),
                Err(_) => dx.fill(0.0),
            },
        }
    }

    fn event_indicators(&self, v: &Values, _time: f64, z: &mut [f64]) {
        let compute =
            |r: &Running, z: &mut [f64]| z.copy_from_slice(&r.plant.event_indicators(r.me_drive_force(v)));
        match &self.running {
            Some(r) => compute(r, z),
            None => match configure(v).start(v, 0.0) {
                Ok(r) => compute(&r, z),
                Err(_) => z.fill(1.0),
            },
        }
    }

    // Result<_, String>: the trait's (fmi-export logs the text with fmi2Error, no variant to act on).
    fn event_update(&mut self, v: &mut Values, time: f64, log: &Logger) -> Result<EventUpdate, String> {
        let r = self.running.as_mut().ok_or("plant is not initialised")?;
        let force = r.me_drive_force(v);
        let mode_before = r.plant.mode();
        let update = r.plant.update_mode(force);
        if update.mode_changed && log.events_enabled() {
            log.event(&format!("t = {time} s: contact mode {mode_before:?} -> {:?}", r.plant.mode()));
        }
        r.write_outputs_with(v, time, force);
        Ok(EventUpdate { states_changed: update.state_reset, ..EventUpdate::default() })
    }

    fn continuous_outputs(&mut self, v: &mut Values, time: f64) {
        if let Some(r) = &mut self.running {
            let force = r.me_drive_force(v);
            r.plant.set_drive_force(force);
            r.write_outputs_with(v, time, force);
        }
    }

    fn save(&self, w: &mut StateWriter) {
        match &self.running {
            None => w.u8(0),
            Some(r) => {
                w.u8(1);
                let (y, code, d, h_next, last_force) = r.plant.snapshot();
                for x in y {
                    w.f64(x);
                }
                w.u8(code);
                w.f64(d);
                w.f64(h_next);
                w.f64(last_force);
                let history: Vec<(f64, f64)> = r.actuator.history().collect();
                w.u32(history.len() as u32);
                for (t, f) in history {
                    w.f64(t);
                    w.f64(f);
                }
                // The lag's state. A state saved before the lag existed is refused earlier, by
                // its GUID (the declaration of actuator_time_constant changed it), so the
                // layout needs no version of its own.
                w.f64(r.actuator.applied_force());
            }
        }
    }

    /// Parameters are fixed after initialisation and are part of the saved values, so the plant
    /// is rebuilt from them and then given the saved dynamic state.
    fn load(&mut self, r: &mut StateReader, v: &Values) -> Result<(), StateError> {
        if r.u8()? == 0 {
            self.running = None;
            return Ok(());
        }
        let mut y = [0.0; 4];
        for x in &mut y {
            *x = r.f64()?;
        }
        let (code, d, h_next, last_force) = (r.u8()?, r.f64()?, r.f64()?, r.f64()?);
        let n = r.u32()? as usize;
        if n > r.remaining() / 16 {
            return Err(StateError::model(format!("saved actuator history of {n} entries does not fit in the state")));
        }
        let mut history = Vec::with_capacity(n);
        for _ in 0..n {
            history.push((r.f64()?, r.f64()?));
        }
        let applied_force = r.f64()?;
        let mut running = configure(v).start(v, 0.0).map_err(StateError::model)?;
        running.plant.restore(y, code, d, h_next, last_force).map_err(StateError::model)?;
        running.actuator.restore(history, applied_force).map_err(StateError::model)?;
        self.running = Some(running);
        Ok(())
    }
}


/// Model text for `documentation/index.html` (the variable table is generated).
pub const DOCUMENTATION: &str = include_str!("../doc/model.html");
