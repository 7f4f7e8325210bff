//! `IPC_Controller`: the SMC and AFSMC laws of `ipc-control` behind the FMI 2.0 interfaces. In
//! co-simulation `F` is a direct function of the inputs set at a communication point
//! (recomputed whenever they change); `fmi2DoStep(t, h)` advances the adaptation laws over
//! `[t, t+h]`. In Model Exchange it is a sampled-data block: time events every `sample_period`,
//! at which the adaptation advances and `F` is computed from the inputs, held in between.
//!
//! With a hardware back-end (`io_backend = udp://...` or `serial://...`, issue 5) the inputs
//! `x..theta_dot` are ignored: `fmi2ExitInitializationMode` opens the rig link (`ipc-rig`) and
//! takes the first sample, and each `fmi2DoStep(t, h)` sends the current of `F` for `[t, t+h]`
//! and receives the encoders at `t + h`, from which the law computes the next `F`. This file
//! only glues the law (`ipc-control`) to the I/O (`ipc-rig`); protocol, pacing, fault
//! detection and the safety latch live there.
#![allow(non_snake_case)]

use fmi_export::prelude::*;
use fmi_export::values::{types::Real, Var};
use fmi_export::variables::EnumItem;
use ipc_control::{AlgorithmInfo, Command, Controller, ControllerConfig, PlantModel, Status, ALGORITHMS};
use ipc_rig::protocol::status;
use ipc_rig::safety::conditions;
use ipc_rig::{fault, Limits, Note, OpenError, RigConfig, RigKey, RigLink, Supervisor, VelocityEstimator};

const fn real(x: f64) -> Option<Start> {
    Some(Start::Real(x))
}

const FEEDTHROUGH: &[&str] = &["x", "x_dot", "theta", "theta_dot"];

fmi_export::declare_variables! {
    // Measured plant state
    x: Real { causality: Input, variability: Continuous, unit: Some("m"), start: real(0.0),
        description: "Cart position" },
    x_dot: Real { causality: Input, variability: Continuous, unit: Some("m/s"), start: real(0.0),
        description: "Cart velocity" },
    theta: Real { causality: Input, variability: Continuous, unit: Some("rad"), display_unit: Some("deg"), start: real(0.0),
        description: "Pendulum angle from the upright (positive with the bob towards +x)" },
    theta_dot: Real { causality: Input, variability: Continuous, unit: Some("rad/s"), display_unit: Some("deg/s"), start: real(0.0),
        description: "Pendulum angular velocity" },
    // Command and internals
    F: Real { causality: Output, variability: Continuous, unit: Some("N"), depends_on: FEEDTHROUGH,
        description: "Force command on the cart (eq. 28 / 49), saturated to +/-F_max" },
    s: Real { causality: Output, variability: Continuous, unit: Some("m/s3"), depends_on: FEEDTHROUGH,
        description: "Sliding variable s = y''' + 3 lambda y'' + 3 lambda^2 y' + lambda^3 y (eq. 22)" },
    Psi_hat: Real { causality: Output, variability: Continuous, unit: Some("m/s2"),
        description: "AFSMC estimated uncertainty bound Psi_hat (eq. 48), in cart acceleration" },
    B_hat_1: Real { causality: Output, variability: Continuous, unit: Some("m/s2"),
        description: "AFSMC fuzzy singleton output of the set centred at -1 (eq. 46), m/s2" },
    B_hat_2: Real { causality: Output, variability: Continuous, unit: Some("m/s2"),
        description: "AFSMC fuzzy singleton output of the set centred at 0 (eq. 46), m/s2" },
    B_hat_3: Real { causality: Output, variability: Continuous, unit: Some("m/s2"),
        description: "AFSMC fuzzy singleton output of the set centred at +1 (eq. 46), m/s2" },
    status: Integer { causality: Output, variability: Discrete, depends_on: FEEDTHROUGH,
        description: "0 = law applied, 1 = force saturated at F_max (or, hardware, at the current limit), 2 = out of range (|theta| >= angle_limit or non-finite input): F = 0, adaptation frozen, 3 = hardware safe state after a fault (see fault_code): F = 0, adaptation frozen" },
    // Design
    algorithm: Enumeration("Algorithm") { causality: Parameter, variability: Fixed, start: Some(Start::Integer(1)),
        description: "Control law: SMC (eq. 24) or direct adaptive fuzzy SMC (section 4)" },
    smc_lambda: Real { causality: Parameter, variability: Fixed, unit: Some("1/s"), start: real(6.0),
        description: "SMC sliding-surface pole lambda (eq. 22); must be > 0 (checked at initialisation)" },
    smc_Q: Real { causality: Parameter, variability: Fixed, unit: Some("m/s2"), start: real(8.0),
        description: "SMC switching gain Q, in cart acceleration (eq. 24); must be > 0 (checked at initialisation)" },
    afsmc_lambda: Real { causality: Parameter, variability: Fixed, unit: Some("1/s"), start: real(4.0),
        description: "AFSMC sliding-surface pole lambda (eq. 22); must be > 0 (checked at initialisation)" },
    afsmc_alpha1: Real { causality: Parameter, variability: Fixed, unit: Some("1"), start: real(2.0),
        description: "AFSMC learning rate alpha1 of the fuzzy outputs B_hat (eq. 46); must be > 0 (checked at initialisation)" },
    afsmc_alpha2: Real { causality: Parameter, variability: Fixed, unit: Some("1"), start: real(4.0),
        description: "AFSMC learning rate alpha2 of the bound Psi_hat (eq. 48); must be > 0 (checked at initialisation)" },
    afsmc_s_scale: Real { causality: Parameter, variability: Fixed, unit: Some("m/s3"), start: real(10.0),
        description: "Normalisation of s before the fuzzy sets: the sets see s / afsmc_s_scale (left open by the paper); must be > 0 (checked at initialisation)" },
    afsmc_width: Real { causality: Parameter, variability: Fixed, unit: Some("1"), start: real(1.0),
        description: "Width sigma of the three Gaussian sets centred at -1, 0, 1 on the normalised s (eq. 32; left open by the paper); must be > 0 (checked at initialisation)" },
    afsmc_B0_1: Real { causality: Parameter, variability: Fixed, unit: Some("m/s2"), start: real(-1.0), description: "Initial B_hat_1" },
    afsmc_B0_2: Real { causality: Parameter, variability: Fixed, unit: Some("m/s2"), start: real(0.0), description: "Initial B_hat_2" },
    afsmc_B0_3: Real { causality: Parameter, variability: Fixed, unit: Some("m/s2"), start: real(1.0), description: "Initial B_hat_3" },
    afsmc_Psi0: Real { causality: Parameter, variability: Fixed, unit: Some("m/s2"), start: real(-0.1), description: "Initial Psi_hat" },
    gamma: Real { causality: Parameter, variability: Fixed, unit: Some("m2/s6"), start: real(20.0),
        description: "Smooth-sign constant gamma: sign(s) ~ s / sqrt(s^2 + gamma) (eq. 25), so in units of s squared; must be > 0 (checked at initialisation)" },
    // The plant the controller believes in
    cart_mass: Real { causality: Parameter, variability: Fixed, unit: Some("kg"), start: real(2.1),
        description: "Cart mass M used by the law; must be > 0 (checked at initialisation)" },
    pendulum_mass: Real { causality: Parameter, variability: Fixed, unit: Some("kg"), start: real(0.65),
        description: "Pendulum mass m used by the law; must be > 0 (checked at initialisation)" },
    pendulum_length: Real { causality: Parameter, variability: Fixed, unit: Some("m"), start: real(0.3729),
        description: "Pendulum length L used by the law; must be > 0 (checked at initialisation)" },
    gravity: Real { causality: Parameter, variability: Fixed, unit: Some("m/s2"), start: real(9.81),
        description: "Gravitational acceleration used by the law; must be > 0 (checked at initialisation)" },
    friction_compensation: Real { causality: Parameter, variability: Fixed, unit: Some("N"), start: real(0.0), min: Some(0.0),
        description: "Average rail friction F~s compensated (eq. 28 / 49): F += friction_compensation * sgn(x_dot); 0 = none" },
    friction_compensation_velocity: Real { causality: Parameter, variability: Fixed, unit: Some("m/s"), start: real(0.01),
        description: "Velocity scale of the smooth sign x_dot / sqrt(x_dot^2 + v^2) used by the friction compensation; must be > 0 (checked at initialisation)" },
    // Safety
    F_max: Real { causality: Parameter, variability: Fixed, unit: Some("N"), start: real(100.0),
        description: "Force limit: F is saturated to +/-F_max; must be > 0 (checked at initialisation)" },
    angle_limit: Real { causality: Parameter, variability: Fixed, unit: Some("rad"), display_unit: Some("deg"),
        start: real(80.0 * std::f64::consts::PI / 180.0),
        description: "Beyond |theta| = angle_limit the law (singular at 90 deg) is not evaluated: F = 0, status 2; must lie in (0, pi/2) rad (checked at initialisation)" },
    // I/O
    io_backend: String { causality: Parameter, variability: Fixed, start: Some(Start::String("fmi")),
        description: "Where signals flow: \"fmi\" = through the FMI variables; \"udp://HOST:PORT\" or \"serial:///dev/ttyXXX?baud=N\" = a rig speaking docs/protocol.md (the inputs x..theta_dot are then ignored, the measurements come from the rig)" },
    // ---- Hardware back-ends (issue 5). Declared after the original variables so that their value references stay.
    io_realtime: Boolean { causality: Parameter, variability: Fixed, start: Some(Start::Boolean(false)),
        description: "Hardware: pace fmi2DoStep to the wall clock (a faster master is held back, a slower one is reported in deadline_misses); false = lockstep, one frame per step as fast as the rig answers" },
    io_timeout: Real { causality: Parameter, variability: Fixed, unit: Some("s"), start: real(0.1),
        description: "Hardware: longest wait for the rig's sensor frame beyond its requested sampling time (and for the first frame at initialisation); must be > 0 (checked at initialisation)" },
    io_lateness_tolerance: Real { causality: Parameter, variability: Fixed, unit: Some("s"), start: real(5e-4), min: Some(0.0),
        description: "Real time: a step whose sample arrives later than this after its deadline is a deadline miss (the schedule then slips by the lateness)" },
    io_discard_after: Real { causality: Parameter, variability: Fixed, unit: Some("s"), start: real(0.0), min: Some(0.0),
        description: "Hardware: once the rig has been silent this long, fmi2DoStep returns fmi2Discard (the run cannot go on); 0 = never: keep stepping in the safe state, so that a restarted rig can be re-armed" },
    x_counts_per_rev: Real { causality: Parameter, variability: Fixed, unit: Some("1"), start: real(20000.0),
        description: "Cart encoder counts per revolution of the belt pulley: x = counts * 2 pi pulley_radius / x_counts_per_rev (a motor-shaft encoder: its counts per motor revolution times gear_ratio); must be > 0 (checked at initialisation)" },
    theta_counts_per_rev: Real { causality: Parameter, variability: Fixed, unit: Some("1"), start: real(4096.0),
        description: "Pendulum encoder counts per revolution: theta = counts * 2 pi / theta_counts_per_rev (zero at the upright); must be > 0 (checked at initialisation)" },
    pulley_radius: Real { causality: Parameter, variability: Fixed, unit: Some("m"), start: real(0.03184),
        description: "Belt pulley radius R_p (paper Table 3); must be > 0 (checked at initialisation)" },
    torque_constant: Real { causality: Parameter, variability: Fixed, unit: Some("N.m/A"), start: real(0.49),
        description: "Motor torque constant K_t (paper Table 3); must be > 0 (checked at initialisation)" },
    gear_ratio: Real { causality: Parameter, variability: Fixed, unit: Some("1"), start: real(5.0),
        description: "Gear ratio K_g between motor and pulley (paper Table 3): F = K_t K_g I / R_p; must be > 0 (checked at initialisation)" },
    current_max: Real { causality: Parameter, variability: Fixed, unit: Some("A"), start: real(2.0),
        description: "Hardware: motor current limit; the force sent is clipped to +/- K_t K_g current_max / R_p (status 1); must be > 0 (checked at initialisation)" },
    velocity_estimator: Enumeration("VelocityEstimator") { causality: Parameter, variability: Fixed, start: Some(Start::Integer(VELOCITY_AUTO)),
        description: "Velocities the law uses: auto (default) = none with io_backend = fmi, filtered_derivative with a rig (the choice is logged); none = the inputs x_dot, theta_dot (fmi back-end only: a rig measures no velocities); filtered_derivative = estimated from the positions x, theta (in fmi mode the inputs x_dot, theta_dot are then ignored)" },
    estimator_cutoff: Real { causality: Parameter, variability: Fixed, unit: Some("Hz"), start: real(20.0),
        description: "Cut-off frequency f_c of the filtered derivative; the estimate lags the true velocity by about 1/(2 pi f_c) (8 ms at 20 Hz); must be > 0 (checked at initialisation when the estimator is used: filtered_derivative, or auto with a rig)" },
    x_limit: Real { causality: Parameter, variability: Fixed, unit: Some("m"), start: real(1.0),
        description: "Hardware: |x| beyond it (or a limit switch of the rig) is a rail-limit fault: safe state; must be > 0 (checked at initialisation)" },
    theta_limit: Real { causality: Parameter, variability: Fixed, unit: Some("rad"), display_unit: Some("deg"),
        start: real(30.0 * std::f64::consts::PI / 180.0), max: Some(std::f64::consts::PI),
        description: "Hardware: |theta| beyond this safety angle is a fault: safe state (the pendulum is falling); must be > 0 (checked at initialisation)" },
    rearm: Boolean { causality: Input, variability: Discrete, start: Some(Start::Boolean(false)),
        description: "Hardware: set false -> true to re-arm after a fault; takes effect at the end of the next fmi2DoStep if the fault has cleared (else refused and logged). Recovery is never automatic" },
    x_used: Real { causality: Output, variability: Continuous, unit: Some("m"), depends_on: FEEDTHROUGH,
        description: "Cart position the law used (the input x, or the rig's encoder)" },
    x_dot_used: Real { causality: Output, variability: Continuous, unit: Some("m/s"), depends_on: FEEDTHROUGH,
        description: "Cart velocity the law used (the input x_dot, or the estimate)" },
    theta_used: Real { causality: Output, variability: Continuous, unit: Some("rad"), display_unit: Some("deg"), depends_on: FEEDTHROUGH,
        description: "Pendulum angle the law used (the input theta, or the rig's encoder)" },
    theta_dot_used: Real { causality: Output, variability: Continuous, unit: Some("rad/s"), display_unit: Some("deg/s"), depends_on: FEEDTHROUGH,
        description: "Pendulum angular velocity the law used (the input theta_dot, or the estimate)" },
    current: Real { causality: Output, variability: Continuous, unit: Some("A"), depends_on: FEEDTHROUGH,
        description: "Motor current of the force command F = K_t K_g current / R_p (hardware: the current the next command frame carries)" },
    armed: Boolean { causality: Output, variability: Discrete,
        description: "Hardware: the law's command reaches the drive; false = safe state after a fault (F = 0, drive disabled) until re-armed. Always true with io_backend = fmi" },
    fault_code: Integer { causality: Output, variability: Discrete,
        description: "Hardware: faults of the current episode, OR of 1 timeout, 2 corrupt frame, 4 sequence gap/duplicate, 8 rig restart, 16 rail limit, 32 angle limit, 64 drive fault/e-stop/watchdog, 128 link lost, 256 authentication (keyed link: wrong tag or replayed frame); 0 = none" },
    io_exchanges: Integer { causality: Output, variability: Discrete,
        description: "Hardware: steps that received their sensor frame" },
    io_timeouts: Integer { causality: Output, variability: Discrete,
        description: "Hardware: steps without a sensor frame within io_timeout" },
    io_corrupt_frames: Integer { causality: Output, variability: Discrete,
        description: "Hardware: frames with a bad CRC, wrong length, wrong version or broken framing" },
    io_sequence_gaps: Integer { causality: Output, variability: Discrete,
        description: "Hardware: gaps in the rig's sequence numbers (sensor frames missing)" },
    io_duplicate_frames: Integer { causality: Output, variability: Discrete,
        description: "Hardware: duplicate or out-of-order sensor frames" },
    io_rig_restarts: Integer { causality: Output, variability: Discrete,
        description: "Hardware: restarts of the rig detected (new session id)" },
    limit_violations: Integer { causality: Output, variability: Discrete,
        description: "Hardware: onsets of rail-limit and safety-angle violations" },
    drive_faults: Integer { causality: Output, variability: Discrete,
        description: "Hardware: onsets of drive faults, emergency stops and rig watchdog trips" },
    deadline_misses: Integer { causality: Output, variability: Discrete,
        description: "Real time: steps whose sample arrived later than io_lateness_tolerance after the deadline" },
    io_lateness: Real { causality: Output, variability: Discrete, unit: Some("s"),
        description: "Real time: lateness of the last step's sample behind its deadline (0 if on time)" },
    io_lateness_max: Real { causality: Output, variability: Discrete, unit: Some("s"),
        description: "Real time: worst lateness so far" },
    io_round_trip: Real { causality: Output, variability: Discrete, unit: Some("s"),
        description: "Hardware: time from sending the last command to its sensor frame (real time: includes the requested sampling delay)" },
    // ---- Keyed rig links (issue 22). Declared last so that the value references above stay.
    io_key_file: String { causality: Parameter, variability: Fixed, start: Some(Start::String("")),
        description: "Hardware: path of the rig link's pre-shared key file (16 to 64 bytes as hex text, white space ignored; docs/protocol.md section 11): every frame is then tagged with HMAC-SHA-256 (protocol version 2) and frames without the right tag are rejected; empty = unkeyed link (version 1). The path may be logged, the key never" },
    io_auth_failures: Integer { causality: Output, variability: Discrete,
        description: "Keyed link: sensor frames whose authentication tag does not verify (forged, another key, or none), rejected (fault 256)" },
    io_replayed_frames: Integer { causality: Output, variability: Discrete,
        description: "Keyed link: correctly tagged sensor frames of another session (replayed), rejected (fault 256); replays within the session count as io_duplicate_frames" },
    // ---- Model Exchange (issue 19): the controller as a sampled-data block.
    sample_period: Real { causality: Parameter, variability: Fixed, unit: Some("s"), start: real(1e-3),
        description: "Model Exchange only: the inputs are read and F computed at time events every sample_period from the start time, and held in between (the adaptation advances at the events); equal to the co-simulation step it gives the same F. Co-simulation samples at its communication points instead; must be > 0 (checked at initialisation in Model Exchange)" },
}

/// The items of the `algorithm` enumeration: ipc-control's list of control laws, so a new law
/// needs no edit here.
const ALGORITHM_ITEMS: [EnumItem; ipc_control::ALGORITHMS.len()] = {
    const NONE: EnumItem = EnumItem { name: "", value: 0, description: "" };
    let mut items = [NONE; ipc_control::ALGORITHMS.len()];
    let mut i = 0;
    while i < items.len() {
        let law = &ipc_control::ALGORITHMS[i];
        items[i] = EnumItem { name: law.name, value: law.value, description: law.description };
        i += 1;
    }
    items
};

static ALGORITHM: EnumType = EnumType { name: "Algorithm", description: "Control law", items: &ALGORITHM_ITEMS };

static VELOCITY_ESTIMATOR: EnumType = EnumType {
    name: "VelocityEstimator",
    description: "Where the law's velocities come from",
    items: &[
        EnumItem { name: "none", value: VELOCITY_NONE, description: "The inputs x_dot and theta_dot (fmi back-end only)" },
        EnumItem {
            name: "filtered_derivative",
            value: VELOCITY_FILTERED_DERIVATIVE,
            description:
                "Backward difference of the positions through a first-order low-pass of cut-off estimator_cutoff",
        },
        EnumItem {
            name: "auto",
            value: VELOCITY_AUTO,
            description: "none with io_backend = fmi, filtered_derivative with a rig (which measures no velocities)",
        },
    ],
};

static ENUMERATIONS: [EnumType; 2] = [ALGORITHM, VELOCITY_ESTIMATOR];

use fmi_export::variables::units::*;
static UNITS: &[Unit] = &[ONE, S, PER_S, M, M_PER_S, M_PER_S2, M_PER_S3, M2_PER_S6, RAD, RAD_PER_S, KG, N, A, HZ, N_M_PER_A];

pub static INFO: ModelInfo = ModelInfo {
    model_name: "IPC_Controller",
    model_identifier: "IPC_Controller",
    description: "SMC and direct adaptive fuzzy SMC (AFSMC) for the high-friction inverted pendulum on a cart, \
                  driving the FMI variables or a real rig over UDP or a serial line",
    author: "IPC reference implementation",
    version: env!("CARGO_PKG_VERSION"),
    copyright: "IPC reference implementation contributors",
    license: "MIT OR Apache-2.0",
    variables: VARIABLES,
    enumerations: &ENUMERATIONS,
    units: UNITS,
    default_experiment: DefaultExperiment { start_time: 0.0, stop_time: 10.0, tolerance: 1e-6, step_size: 1e-3 },
    // A sampled-data block: no continuous state, no state event, only time events.
    model_exchange: Some(ModelExchange { event_indicators: 0 }),
    needs_resources: false,
    guid_cache: std::sync::OnceLock::new(),
};

/// Model text for `documentation/index.html` (the variable table is generated).
pub const DOCUMENTATION: &str = include_str!("../doc/model.html");

/// `status` output in the hardware safe state.
const STATUS_SAFE_STATE: i32 = 3;

/// The settings every law shares.
fn configure(v: &Values) -> ControllerConfig {
    ControllerConfig {
        gamma: v.real(var::gamma),
        model: PlantModel {
            cart_mass: v.real(var::cart_mass),
            pendulum_mass: v.real(var::pendulum_mass),
            pendulum_length: v.real(var::pendulum_length),
            gravity: v.real(var::gravity),
        },
        friction_compensation: v.real(var::friction_compensation),
        friction_compensation_velocity: v.real(var::friction_compensation_velocity),
        force_max: v.real(var::F_max),
        angle_limit: v.real(var::angle_limit),
    }
}

/// The law `algorithm` selects.
fn algorithm(v: &Values) -> &'static AlgorithmInfo {
    // The master can only set items of the enumeration (checked by the export layer), and
    // the items are ALGORITHMS.
    ipc_control::algorithm_with_value(v.integer(var::algorithm)).unwrap_or(&ALGORITHMS[0])
}

/// The values of a law's gains, read by name from their parameters (the tests check that each
/// gain is declared as a Real parameter; one that is not would read as NaN and be refused).
fn gains(v: &Values, law: &AlgorithmInfo) -> Vec<f64> {
    law.gains
        .iter()
        .map(|g| INFO.by_name(g.name).and_then(|d| v.real_at(d.vr)).unwrap_or(f64::NAN))
        .collect()
}

/// The controller the parameters describe (the values unchecked: `check_parameters` does that).
fn controller(v: &Values) -> Result<Controller, SetupError> {
    let law = algorithm(v);
    Controller::new(configure(v), law, &gains(v, law)).map_err(|e| SetupError::new(e.parameter, e.message))
}

/// The outputs that show the laws' own state, by the state value's name (`AlgorithmInfo::state`;
/// the tests check that every law's state has its output here).
const LAW_STATE_OUTPUTS: [(&str, Var<Real>); 4] =
    [("B_hat_1", var::B_hat_1), ("B_hat_2", var::B_hat_2), ("B_hat_3", var::B_hat_3), ("Psi_hat", var::Psi_hat)];

/// The outputs of `law`'s state values, in their order.
fn state_outputs(law: &AlgorithmInfo) -> Vec<Var<Real>> {
    law.state.iter().filter_map(|s| LAW_STATE_OUTPUTS.iter().find(|(n, _)| *n == s.name).map(|(_, o)| *o)).collect()
}

/// Every law's state outputs at the law's initial state (from its gains as set), so that the
/// outputs of a law that does not run show where it would start (SMC runs: the AFSMC's
/// `B_hat`, `Psi_hat` show `B(0)`, `Psi(0)`).
fn show_initial_law_states(v: &mut Values) {
    for law in ALGORITHMS {
        if let Ok(c) = Controller::new(configure(v), law, &gains(v, law)) {
            for (out, x) in state_outputs(law).into_iter().zip(c.state()) {
                v.set_real(out, *x);
            }
        }
    }
}

/// The law's part of a saved state: its number of state values, then the values. Layout 1
/// (before the laws owned their state) held the AFSMC's four estimates whatever the law.
const LAYOUT_LAW_STATE: u8 = 2;
const LAYOUT_AFSMC_ESTIMATES: u8 = 1;

fn save_law_state(c: &Controller, w: &mut StateWriter) {
    w.u32(c.state().len() as u32);
    for &x in c.state() {
        w.f64(x);
    }
}

/// The controller of the parameters `v` with its law's state read from a saved state of
/// `layout` (after the layout byte).
fn restore_law_state(layout: u8, r: &mut StateReader, v: &Values) -> Result<Controller, StateError> {
    let mut ctl = controller(v).map_err(StateError::model)?;
    let name = ctl.algorithm.name;
    match layout {
        LAYOUT_AFSMC_ESTIMATES => {
            let mut estimates = [0.0; 4];
            for x in &mut estimates {
                *x = r.f64()?;
            }
            // Written for every law; only the AFSMC's moved (SMC's were its initial values).
            if name == ipc_control::afsmc::ALGORITHM.name {
                ctl.state_mut().copy_from_slice(&estimates);
            }
        }
        LAYOUT_LAW_STATE => {
            let n = r.u32()? as usize;
            if n != ctl.state().len() {
                return Err(StateError::model(format!(
                    "the saved state holds {n} values of the control law; {name} (algorithm = {}) has {}",
                    ctl.algorithm.value,
                    ctl.state().len()
                )));
            }
            for x in ctl.state_mut() {
                *x = r.f64()?;
            }
        }
        _ => {
            return Err(StateError::model(format!(
                "controller state layout {layout}: this FMU reads layouts 0 (not initialised), \
                 {LAYOUT_AFSMC_ESTIMATES} and {LAYOUT_LAW_STATE}"
            )))
        }
    }
    Ok(ctl)
}

/// Link settings and unit conversions from the parameters.
fn rig_config(v: &Values) -> RigConfig {
    RigConfig {
        realtime: v.boolean(var::io_realtime),
        timeout: v.real(var::io_timeout),
        lateness_tolerance: v.real(var::io_lateness_tolerance),
        x_counts_per_rev: v.real(var::x_counts_per_rev),
        theta_counts_per_rev: v.real(var::theta_counts_per_rev),
        pulley_radius: v.real(var::pulley_radius),
        torque_constant: v.real(var::torque_constant),
        gear_ratio: v.real(var::gear_ratio),
        current_max: v.real(var::current_max),
    }
}

/// Items of the `velocity_estimator` enumeration. `auto` is the default so that a rig works with
/// only `io_backend` set; the explicit items keep their values of before.
const VELOCITY_NONE: i32 = 0;
const VELOCITY_FILTERED_DERIVATIVE: i32 = 1;
const VELOCITY_AUTO: i32 = 2;

/// The law's velocities come from the estimator (explicitly, or `auto` with a rig).
fn estimator_on(v: &Values) -> bool {
    match v.integer(var::velocity_estimator) {
        VELOCITY_FILTERED_DERIVATIVE => true,
        VELOCITY_AUTO => !is_fmi(v),
        _ => false,
    }
}

fn measured(v: &Values) -> [f64; 4] {
    [v.real(var::x), v.real(var::x_dot), v.real(var::theta), v.real(var::theta_dot)]
}

fn is_fmi(v: &Values) -> bool {
    v.string(var::io_backend) == "fmi"
}

/// The rig link, not duplicated by `Clone`: an FMU state never owns the connection (and is
/// refused while one is open, see `check_state_access`), so a copy is detached.
struct Link(Option<RigLink>);

impl Clone for Link {
    fn clone(&self) -> Self {
        Link(None)
    }
}

/// Everything a hardware back-end adds.
#[derive(Clone)]
struct Hardware {
    link: Link,
    rig: RigConfig,
    limits: Limits,
    supervisor: Supervisor,
    discard_after: f64,
    /// State the law uses: encoder positions of the last sample, estimated velocities.
    state: [f64; 4],
    /// Current the next command frame carries (0 in the safe state).
    current: f64,
}

/// The controller FMU.
#[derive(Clone)]
pub struct ControllerFmu {
    controller: Option<Controller>,
    /// The outputs of the running law's state values (`state_outputs`).
    law_outputs: Vec<Var<Real>>,
    /// Command for the state currently used (what the outputs show).
    command: Option<Command>,
    /// Status last reported in the log, so a saturation episode is logged once.
    logged_status: Status,
    /// The velocity estimator, with `velocity_estimator = filtered_derivative`.
    estimator: Option<VelocityEstimator>,
    /// fmi back-end with the estimator: time from the committed sample to the inputs now.
    estimator_dt: f64,
    /// Hardware back-end (io_backend other than "fmi"), after initialisation.
    hw: Option<Hardware>,
    /// `rearm` at the previous fmi2DoStep (re-arming is on its false -> true edge).
    rearm_before: bool,
    /// Model Exchange: the sampling clock, from the first event on.
    sampling: Option<Sampling>,
}

/// The sampling clock of the controller in Model Exchange: sample `k` is at `start + k T`
/// (computed from the index, so the times do not drift).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Sampling {
    start: f64,
    /// The next sample to take.
    next: u64,
}

impl Sampling {
    fn time_of(&self, k: u64, period: f64) -> f64 {
        self.start + k as f64 * period
    }
}

impl ControllerFmu {
    /// The state `[x, x_dot, theta, theta_dot]` the law uses now.
    fn used_state(&self, v: &Values) -> [f64; 4] {
        if let Some(hw) = &self.hw {
            return hw.state;
        }
        let [x, x_dot, theta, theta_dot] = measured(v);
        match &self.estimator {
            Some(e) => {
                let (xd, td) = e.estimate(x, theta, self.estimator_dt);
                [x, xd, theta, td]
            }
            None => [x, x_dot, theta, theta_dot],
        }
    }

    fn update(&mut self, v: &mut Values, time: f64, log: &Logger) {
        let Some(ctl) = &self.controller else { return };
        let state = self.used_state(v);
        let mut cmd = ctl.evaluate(state);
        let rig = rig_config(v);
        let mut current = cmd.force / rig.newton_per_amp();
        if let Some(hw) = &mut self.hw {
            let (i, clipped) = hw.rig.current_for(cmd.force);
            current = i;
            if clipped {
                cmd.force = hw.rig.force_for(i);
                if cmd.status == Status::Ok {
                    cmd.status = Status::Saturated;
                }
            } else {
                // What the drive makes of the current sent.
                cmd.force = hw.rig.force_for(i);
            }
            if !hw.supervisor.armed {
                current = 0.0;
                cmd.force = 0.0;
            }
            hw.current = current;
        }
        let safe_state = self.hw.as_ref().is_some_and(|hw| !hw.supervisor.armed);
        write_outputs(ctl, &self.law_outputs, &cmd, state, current, safe_state, v);
        if let Some(hw) = &self.hw {
            write_io_outputs(hw, v);
        }
        if cmd.status != self.logged_status {
            match cmd.status {
                // The law's limits are designed behaviour, reported in `status`: events, not
                // warnings (see Logger::warning).
                Status::Saturated => log.event(&format!(
                    "t = {time} s: force saturated: the law asks {:.3} N, limited to {:.3} N (F_max = {} N{})",
                    cmd.force_unsaturated,
                    cmd.force.abs(),
                    ctl.config.force_max,
                    if self.hw.is_some() { format!(", current_max = {} A", rig.current_max) } else { String::new() }
                )),
                Status::OutOfRange => log.event(&format!(
                    "t = {time} s: theta = {} rad is beyond angle_limit = {} rad (or an input is not finite): \
                     the law is not evaluated, F = 0, adaptation frozen",
                    state[2], ctl.config.angle_limit
                )),
                Status::Ok => log.event(&format!("t = {time} s: law applied normally again")),
            }
            self.logged_status = cmd.status;
        }
        self.command = Some(cmd);
    }

    /// Open the back-end named by `io_backend` and take the first sample.
    fn open_hardware(&mut self, v: &Values, start_time: f64, log: &Logger) -> Result<(), SetupError> {
        let url = v.string(var::io_backend).to_string();
        if !estimator_on(v) {
            return Err(SetupError::new("io_backend", format!(
                "\"{url}\" with velocity_estimator = none: a rig measures no velocities; set \
                 velocity_estimator = filtered_derivative (1) or auto (2, the default)"
            )));
        }
        let cutoff = v.real(var::estimator_cutoff);
        log.event(&format!(
            "io_backend = \"{url}\": velocities from the filtered derivative of the encoder positions \
             (velocity_estimator = {}), cut-off estimator_cutoff = {cutoff} Hz (delay about {:.2} ms)",
            if v.integer(var::velocity_estimator) == VELOCITY_AUTO { "auto" } else { "filtered_derivative" },
            1e3 / (std::f64::consts::TAU * cutoff)
        ));
        // The values themselves were checked at initialisation (check_parameters).
        let rig = rig_config(v);
        let limits = Limits { x_max: v.real(var::x_limit), theta_max: v.real(var::theta_limit) };
        if rig.realtime {
            // Wake-ups to within microseconds instead of the default 50 us timer slack.
            ipc_rig::transport::set_precise_timers();
        }
        let key_file = v.string(var::io_key_file).to_string();
        let key = if key_file.is_empty() {
            None
        } else {
            // The error names the file and what is wrong with it, never its content.
            Some(RigKey::from_file(std::path::Path::new(&key_file)).map_err(|e| SetupError::new("io_key_file", e.to_string()))?)
        };
        let mut link = RigLink::open_keyed(&url, rig, key)
            .map_err(|e| SetupError::new("io_backend", format!("\"{url}\": cannot open the back-end ({}): {}", e.kind(), e.message())))?;
        let sample = link.sync(start_time).map_err(|e| match e {
            OpenError::KeyMismatch(m) => SetupError::new("io_key_file", format!(
                "\"{url}\": the rig answers, but the keys differ: {m} (io_key_file = \"{key_file}\")"
            )),
            e => SetupError::new("io_backend", format!(
                "\"{url}\": the rig does not answer ({}): {}. Check the rig bridge (or start the \
                 emulator: ipc rig --listen udp://HOST:PORT, ipc rig --serial), the URL, and io_timeout = {} s",
                e.kind(),
                e.message(),
                rig.timeout
            )),
        })?;
        let mut supervisor = Supervisor::new();
        let notes = supervisor.observe(0, &[], Some(conditions(&sample, &limits)));
        let flags = sample.frame.flags;
        log.event(&format!(
            "io_backend = \"{url}\": rig answers (session {:#010x}{}{}), {}, {}; first sample x = {:.5} m, theta = {:.3} deg",
            sample.frame.session,
            if flags & status::EMULATED != 0 { ", emulated" } else { "" },
            if flags & status::LOCKSTEP != 0 { ", lockstep" } else { "" },
            if rig.realtime { "real-time pacing" } else { "lockstep (no pacing)" },
            if link.is_keyed() { format!("keyed link (protocol version 2, key file \"{key_file}\")") } else { "unkeyed link (protocol version 1)".into() },
            sample.x,
            sample.theta.to_degrees()
        ));
        let mut est = VelocityEstimator::new(v.real(var::estimator_cutoff));
        est.commit(sample.x, sample.theta, 0.0, 0.0);
        self.estimator = Some(est);
        self.hw = Some(Hardware {
            link: Link(Some(link)),
            rig,
            limits,
            supervisor,
            discard_after: v.real(var::io_discard_after),
            state: [sample.x, 0.0, sample.theta, 0.0],
            current: 0.0,
        });
        log_notes(&notes, start_time, log);
        Ok(())
    }

    /// One hardware step: send the command, receive the sample at `time + h`, supervise.
    fn hardware_step(&mut self, v: &mut Values, time: f64, h: f64, log: &Logger) -> Result<(), StepFailure> {
        let url = v.string(var::io_backend).to_string();
        let ctl = self.controller.as_mut().ok_or_else(|| StepFailure::Error("controller is not initialised".into()))?;
        let hw = self.hw.as_mut().ok_or_else(|| {
            StepFailure::Error(format!(
                "io_backend = \"{url}\": no rig link (the instance was restored from an FMU state or terminated); \
                 a rig cannot be rewound: reset and initialise the instance again"
            ))
        })?;
        let Some(link) = hw.link.0.as_mut() else {
            return Err(StepFailure::Error(format!(
                "io_backend = \"{url}\": no rig link (the instance was restored from an FMU state or terminated); \
                 a rig cannot be rewound: reset and initialise the instance again"
            )));
        };
        let armed = hw.supervisor.armed;
        let ex = link.exchange(hw.current, armed, time, h);
        if armed {
            if let Some(cmd) = &self.command {
                ctl.advance(cmd, h);
            }
        }
        let est = self.estimator.get_or_insert_with(|| VelocityEstimator::new(v.real(var::estimator_cutoff)));
        let conds = ex.sample.as_ref().map(|s| {
            if s.restarted {
                est.reset();
            }
            let (xd, td) = est.estimate(s.x, s.theta, s.dt);
            est.commit(s.x, s.theta, xd, td);
            hw.state = [s.x, xd, s.theta, td];
            conditions(s, &hw.limits)
        });
        let notes = hw.supervisor.observe(ex.events, &ex.messages, conds);
        log_notes(&notes, time + h, log);
        let rearm = v.boolean(var::rearm);
        if rearm && !self.rearm_before {
            if let Some(note) = hw.supervisor.rearm() {
                log_notes(&[note], time + h, log);
            }
        }
        self.rearm_before = rearm;
        let silent = link.silent_for().as_secs_f64();
        let discard_after = hw.discard_after;
        let lost = discard_after > 0.0 && silent > discard_after;
        if lost {
            hw.supervisor.armed = false;
            hw.supervisor.latched |= fault::LINK_LOST;
        }
        self.update(v, time + h, log);
        if lost {
            return Err(StepFailure::Discard {
                last_time: time,
                message: format!(
                    "io_backend = \"{url}\": the rig has been silent for {silent:.3} s > io_discard_after = \
                     {discard_after} s: the run cannot go on (safe state; fault_code = {})",
                    v.integer(var::fault_code)
                ),
            });
        }
        Ok(())
    }
}

fn log_notes(notes: &[Note], time: f64, log: &Logger) {
    for n in notes {
        match n {
            // Entering and leaving the safe state are alerts: sent (status fmi2Warning, logEvents)
            // even with loggingOn = false, since a pendulum that falls after a corrupt frame must
            // leave a line in the log. The step itself completes as specified and returns fmi2OK,
            // so that a master keeps stepping in the safe state until io_discard_after.
            Note::Fault { message, first: true, .. } => log.alert(&format!(
                "t = {time} s: fault: {message}. Safe state: F = 0, drive disabled, adaptation frozen; it stays so \
                 until rearm is set (false -> true) after the fault has cleared"
            )),
            Note::Fault { message, first: false, .. } => {
                log.alert(&format!("t = {time} s: further fault in this episode: {message}"))
            }
            Note::Cleared => {
                log.event(&format!("t = {time} s: the fault has cleared; still in the safe state: set rearm to resume"))
            }
            Note::Rearmed { was } => log.alert(&format!(
                "t = {time} s: re-armed (faults of the episode: {}): the law drives the rig again",
                fault::describe(*was)
            )),
            Note::RearmRefused(what) => log.alert(&format!(
                "t = {time} s: re-arm refused: {what} persists; set rearm to false and true again once it has cleared"
            )),
        }
    }
}

fn sat_i32(x: u64) -> i32 {
    x.min(i32::MAX as u64) as i32
}

fn write_outputs(
    ctl: &Controller,
    law_outputs: &[Var<Real>],
    cmd: &Command,
    state: [f64; 4],
    current: f64,
    safe_state: bool,
    v: &mut Values,
) {
    v.set_real(var::F, cmd.force);
    v.set_real(var::s, cmd.s);
    for (out, x) in law_outputs.iter().zip(ctl.state()) {
        v.set_real(*out, *x);
    }
    v.set_integer(var::status, if safe_state { STATUS_SAFE_STATE } else { cmd.status as i32 });
    v.set_real(var::x_used, state[0]);
    v.set_real(var::x_dot_used, state[1]);
    v.set_real(var::theta_used, state[2]);
    v.set_real(var::theta_dot_used, state[3]);
    v.set_real(var::current, current);
    v.set_boolean(var::armed, !safe_state);
}

fn write_io_outputs(hw: &Hardware, v: &mut Values) {
    v.set_integer(var::fault_code, hw.supervisor.latched as i32);
    v.set_integer(var::limit_violations, sat_i32(hw.supervisor.limit_violations));
    v.set_integer(var::drive_faults, sat_i32(hw.supervisor.drive_faults));
    if let Some(link) = &hw.link.0 {
        let c = link.counters;
        v.set_integer(var::io_exchanges, sat_i32(c.exchanges));
        v.set_integer(var::io_timeouts, sat_i32(c.timeouts));
        v.set_integer(var::io_corrupt_frames, sat_i32(c.corrupt_frames));
        v.set_integer(var::io_sequence_gaps, sat_i32(c.sequence_gaps));
        v.set_integer(var::io_duplicate_frames, sat_i32(c.duplicate_frames));
        v.set_integer(var::io_rig_restarts, sat_i32(c.rig_restarts));
        v.set_integer(var::io_auth_failures, sat_i32(c.auth_failures));
        v.set_integer(var::io_replayed_frames, sat_i32(c.replayed_frames));
        v.set_integer(var::deadline_misses, sat_i32(c.deadline_misses));
        v.set_real(var::io_lateness, c.lateness_last);
        v.set_real(var::io_lateness_max, c.lateness_max);
        v.set_real(var::io_round_trip, c.round_trip_last);
    }
}

impl Model for ControllerFmu {
    fn info() -> &'static ModelInfo {
        &INFO
    }

    fn new() -> Self {
        ControllerFmu {
            controller: None,
            law_outputs: Vec::new(),
            command: None,
            logged_status: Status::Ok,
            estimator: None,
            estimator_dt: 0.0,
            hw: None,
            rearm_before: false,
            sampling: None,
        }
    }

    fn check_parameters(&self, v: &Values) -> Result<(), SetupError> {
        // Every law's gains, not only the running one's: each is a parameter of the FMU.
        for law in ALGORITHMS {
            law.check_gains(&gains(v, law)).map_err(|e| SetupError::new(e.parameter, e.message))?;
        }
        configure(v).check().map_err(|e| SetupError::new(e.parameter, e.message))?;
        if estimator_on(v) {
            let fc = v.real(var::estimator_cutoff);
            if !(fc.is_finite() && fc > 0.0) {
                return Err(SetupError::new("estimator_cutoff", format!("must be a finite frequency > 0 Hz, got {fc}")));
            }
        }
        // The hardware values are checked in every mode, so that a model description copied
        // from a simulation to a rig does not fail only when the rig opens.
        let rig = rig_config(v);
        rig.check().map_err(|e| SetupError::new(e.parameter, e.message))?;
        for (name, x) in [("x_limit", v.real(var::x_limit)), ("theta_limit", v.real(var::theta_limit))] {
            if !(x.is_finite() && x > 0.0) {
                return Err(SetupError::new(name, format!("must be a finite value > 0, got {x}")));
            }
        }
        // The current output needs newtons per ampere (K_t K_g / R_p) even without a rig.
        if !(rig.newton_per_amp().is_finite() && rig.newton_per_amp() > 0.0) {
            return Err(SetupError::new(
                "torque_constant",
                format!(
                    "with gear_ratio and pulley_radius, K_t K_g / R_p = {} N/A must be finite and > 0",
                    rig.newton_per_amp()
                ),
            ));
        }
        Ok(())
    }

    /// Parameters not valid (yet): no law is evaluated (F = 0); the adaptive parameters show
    /// their initial values and the used state the inputs.
    fn outputs_as_set(&self, v: &mut Values) {
        show_initial_law_states(v);
        let [x, x_dot, theta, theta_dot] = measured(v);
        v.set_real(var::x_used, x);
        v.set_real(var::x_dot_used, x_dot);
        v.set_real(var::theta_used, theta);
        v.set_real(var::theta_dot_used, theta_dot);
        v.set_boolean(var::armed, is_fmi(v));
    }

    fn initial_outputs(&self, v: &mut Values) {
        show_initial_law_states(v);
        let Ok(ctl) = controller(v) else { return };
        let state = measured(v);
        let state = if estimator_on(v) { [state[0], 0.0, state[2], 0.0] } else { state };
        let cmd = ctl.evaluate(state);
        let current = cmd.force / rig_config(v).newton_per_amp();
        write_outputs(&ctl, &state_outputs(ctl.algorithm), &cmd, state, current, false, v);
    }

    fn initialize(&mut self, v: &mut Values, start_time: f64, log: &Logger) -> Result<(), SetupError> {
        // The export layer has run check_parameters.
        let ctl = controller(v)?;
        self.law_outputs = state_outputs(ctl.algorithm);
        self.controller = Some(ctl);
        show_initial_law_states(v);
        self.logged_status = Status::Ok;
        self.estimator = estimator_on(v).then(|| VelocityEstimator::new(v.real(var::estimator_cutoff)));
        self.estimator_dt = 0.0;
        self.hw = None;
        self.rearm_before = v.boolean(var::rearm);
        if !is_fmi(v) {
            if let Err(e) = self.open_hardware(v, start_time, log) {
                self.controller = None;
                return Err(e);
            }
        }
        self.update(v, start_time, log);
        Ok(())
    }

    fn inputs_changed(&mut self, v: &mut Values, time: f64, log: &Logger) {
        self.update(v, time, log);
    }

    fn do_step(&mut self, v: &mut Values, time: f64, h: f64, log: &Logger) -> Result<(), StepFailure> {
        if !is_fmi(v) {
            return self.hardware_step(v, time, h, log);
        }
        let state = self.used_state(v);
        let ctl = self.controller.as_mut().ok_or_else(|| StepFailure::Error("controller is not initialised".into()))?;
        let cmd = match self.command {
            Some(c) => c,
            None => ctl.evaluate(state),
        };
        ctl.advance(&cmd, h);
        if let Some(e) = &mut self.estimator {
            // The sample at `time` becomes the one the next estimate starts from.
            e.commit(state[0], state[2], state[1], state[3]);
            self.estimator_dt = h;
        }
        self.rearm_before = v.boolean(var::rearm);
        // Outputs at t + h: same inputs until the master sets new ones, adapted parameters.
        self.update(v, time + h, log);
        Ok(())
    }

    fn check_model_exchange(&self, v: &Values) -> Result<(), SetupError> {
        let period = v.real(var::sample_period);
        if !(period.is_finite() && period > 0.0) {
            return Err(SetupError::new("sample_period", format!("must be a finite time > 0 s, got {period}")));
        }
        if !is_fmi(v) {
            return Err(SetupError::new(
                "io_backend",
                format!(
                    "\"{}\" in Model Exchange: a rig runs in real time at its own pace, which a Model Exchange \
                     master does not follow; use Co-Simulation with a rig",
                    v.string(var::io_backend)
                ),
            ));
        }
        Ok(())
    }

    /// A time event: at sample `k > 0` the adaptation advances over the period with the force
    /// held since sample `k - 1`, the estimator takes the state used then, and the inputs now
    /// give the next force, held until sample `k + 1`; this is co-simulation's `fmi2DoStep`
    /// followed by its input update at the next communication point. Sample 0 (the first
    /// event, at the start) only reads the inputs. Any other event changes nothing.
    // Result<_, String>: the trait's (fmi-export logs the text with fmi2Error, no variant to act on).
    fn event_update(&mut self, v: &mut Values, time: f64, log: &Logger) -> Result<EventUpdate, String> {
        if self.controller.is_none() {
            return Err("controller is not initialised".into());
        }
        let period = v.real(var::sample_period);
        let sampling = *self.sampling.get_or_insert(Sampling { start: time, next: 0 });
        let due = sampling.time_of(sampling.next, period);
        // A master's event time may differ from the sample's in the last bits.
        if time >= due - 1e-9 * period {
            if sampling.next > 0 {
                if let (Some(ctl), Some(cmd)) = (self.controller.as_mut(), self.command) {
                    ctl.advance(&cmd, period);
                }
                if let Some(e) = &mut self.estimator {
                    let used = [v.real(var::x_used), v.real(var::x_dot_used), v.real(var::theta_used), v.real(var::theta_dot_used)];
                    e.commit(used[0], used[2], used[1], used[3]);
                    self.estimator_dt = period;
                }
            }
            self.update(v, time, log);
            self.sampling = Some(Sampling { next: sampling.next + 1, ..sampling });
        }
        let next = self.sampling.map(|s| s.time_of(s.next, period));
        Ok(EventUpdate { next_time_event: next, ..EventUpdate::default() })
    }

    fn check_state_access(&self, v: &Values) -> Result<(), StateAccessRefused> {
        match &self.hw {
            Some(hw) if hw.link.0.is_some() => Err(StateAccessRefused(format!(
                "io_backend = \"{}\": the FMU state cannot be saved while a rig is attached: a real rig cannot be \
                 rewound to it. Save and restore work with io_backend = \"fmi\" (and after fmi2Terminate)",
                v.string(var::io_backend)
            ))),
            _ => Ok(()),
        }
    }

    fn terminate(&mut self, v: &mut Values, log: &Logger) {
        if let Some(hw) = &mut self.hw {
            if let Some(mut link) = hw.link.0.take() {
                link.close();
                log.event(&format!(
                    "io_backend = \"{}\": rig link closed (drive disabled); {} exchanges, fault_code {}",
                    v.string(var::io_backend),
                    link.counters.exchanges,
                    hw.supervisor.latched
                ));
            }
        }
    }

    fn save(&self, w: &mut StateWriter) {
        match &self.controller {
            None => w.u8(0),
            Some(c) => {
                w.u8(LAYOUT_LAW_STATE);
                save_law_state(c, w);
                w.u8(self.logged_status as u8);
                match &self.estimator {
                    None => w.u8(0),
                    Some(e) => {
                        w.u8(1);
                        for x in e.to_array() {
                            w.f64(x);
                        }
                    }
                }
                w.f64(self.estimator_dt);
                w.u8(self.rearm_before as u8);
                match self.sampling {
                    None => w.u8(0),
                    Some(s) => {
                        w.u8(1);
                        w.f64(s.start);
                        w.u64(s.next);
                    }
                }
            }
        }
    }

    fn load(&mut self, r: &mut StateReader, v: &Values) -> Result<(), StateError> {
        let layout = r.u8()?;
        if layout == 0 {
            *self = Self::new();
            return Ok(());
        }
        let ctl = restore_law_state(layout, r, v)?;
        self.logged_status = match r.u8()? {
            0 => Status::Ok,
            1 => Status::Saturated,
            2 => Status::OutOfRange,
            s => return Err(StateError::model(format!("invalid controller status {s} in the saved state"))),
        };
        self.estimator = match r.u8()? {
            0 => None,
            1 => {
                let mut a = [0.0; 6];
                for x in &mut a {
                    *x = r.f64()?;
                }
                Some(VelocityEstimator::from_array(v.real(var::estimator_cutoff), a))
            }
            e => return Err(StateError::model(format!("invalid estimator flag {e} in the saved state"))),
        };
        self.estimator_dt = r.f64()?;
        self.rearm_before = r.u8()? != 0;
        self.sampling = match r.u8()? {
            0 => None,
            1 => Some(Sampling { start: r.f64()?, next: r.u64()? }),
            f => return Err(StateError::model(format!("invalid sampling flag {f} in the saved state"))),
        };
        // A saved hardware instance comes back without its rig link (do_step then says why).
        self.hw = None;
        self.law_outputs = state_outputs(ctl.algorithm);
        self.controller = Some(ctl);
        self.command = Some(self.controller.as_ref().unwrap().evaluate(self.used_state(v)));
        Ok(())
    }
}


#[cfg(test)]
mod tests {
    use super::*;

    fn values(algorithm: &AlgorithmInfo) -> Values {
        let mut v = Values::from_start(&INFO);
        v.set_integer(var::algorithm, algorithm.value);
        v
    }

    fn reader_of(w: &StateWriter) -> StateReader<'_> {
        StateReader::new(&w.bytes)
    }

    /// A state saved before the laws owned their state (layout 1: four AFSMC estimates for
    /// every law) restores the AFSMC's estimates and leaves SMC as it starts.
    #[test]
    fn layout_1_states_still_restore() {
        let mut w = StateWriter::default();
        w.u8(LAYOUT_AFSMC_ESTIMATES);
        for x in [0.5, -0.25, 2.0, 1.5] {
            w.f64(x);
        }
        let ctl = restore_law_state(w.bytes[0], &mut StateReader::new(&w.bytes[1..]), &values(&ipc_control::afsmc::ALGORITHM)).unwrap();
        assert_eq!(ctl.state(), [0.5, -0.25, 2.0, 1.5]);
        let ctl = restore_law_state(w.bytes[0], &mut StateReader::new(&w.bytes[1..]), &values(&ipc_control::smc::ALGORITHM)).unwrap();
        assert!(ctl.state().is_empty());
    }

    #[test]
    fn layout_2_round_trips_and_a_wrong_count_or_layout_is_refused() {
        for law in ALGORITHMS {
            let v = values(law);
            let mut ctl = controller(&v).unwrap();
            for (i, x) in ctl.state_mut().iter_mut().enumerate() {
                *x = 0.125 * (i as f64 + 1.0);
            }
            let mut w = StateWriter::default();
            save_law_state(&ctl, &mut w);
            let back = restore_law_state(LAYOUT_LAW_STATE, &mut reader_of(&w), &v).unwrap();
            assert_eq!(back.state(), ctl.state(), "{}", law.name);
            let mut wrong = StateWriter::default();
            wrong.u32(ctl.state().len() as u32 + 1);
            for _ in 0..=ctl.state().len() {
                wrong.f64(1.0);
            }
            let e = restore_law_state(LAYOUT_LAW_STATE, &mut reader_of(&wrong), &v).unwrap_err().to_string();
            assert!(e.contains(law.name) && e.contains(&format!("holds {} values", ctl.state().len() + 1)), "{e}");
        }
        let e = restore_law_state(7, &mut StateReader::new(&[]), &values(&ALGORITHMS[0])).unwrap_err().to_string();
        assert!(e.contains("layout 7"), "{e}");
    }
}
