//! `IPC_Controller`: the SMC and AFSMC laws of `ipc-control` behind the FMI 2.0 co-simulation
//! interface. `F` is a direct function of the inputs set at a communication point (recomputed
//! whenever they change); `fmi2DoStep(t, h)` advances the adaptation laws over `[t, t+h]`.
#![allow(non_snake_case)]

use fmi2_export::prelude::*;
use fmi2_export::variables::EnumItem;
use ipc_control::{Algorithm, Command, Controller, ControllerConfig, PlantModel, Status};

const fn real(x: f64) -> Option<Start> {
    Some(Start::Real(x))
}

const FEEDTHROUGH: &[&str] = &["x", "x_dot", "theta", "theta_dot"];

fmi2_export::declare_variables! {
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
    s: Real { causality: Output, variability: Continuous, unit: Some("1"), depends_on: FEEDTHROUGH,
        description: "Sliding variable s = y''' + 3 lambda y'' + 3 lambda^2 y' + lambda^3 y (eq. 22), SI units of m/s3" },
    Psi_hat: Real { causality: Output, variability: Continuous, unit: Some("1"),
        description: "AFSMC estimated uncertainty bound Psi_hat (eq. 48), m/s2" },
    B_hat_1: Real { causality: Output, variability: Continuous, unit: Some("1"),
        description: "AFSMC fuzzy singleton output of the set centred at -1 (eq. 46), m/s2" },
    B_hat_2: Real { causality: Output, variability: Continuous, unit: Some("1"),
        description: "AFSMC fuzzy singleton output of the set centred at 0 (eq. 46), m/s2" },
    B_hat_3: Real { causality: Output, variability: Continuous, unit: Some("1"),
        description: "AFSMC fuzzy singleton output of the set centred at +1 (eq. 46), m/s2" },
    status: Integer { causality: Output, variability: Discrete, depends_on: FEEDTHROUGH,
        description: "0 = law applied, 1 = force saturated at F_max, 2 = out of range (|theta| >= angle_limit or non-finite input): F = 0, adaptation frozen" },
    // Design
    algorithm: Enumeration("Algorithm") { causality: Parameter, variability: Fixed, start: Some(Start::Integer(1)),
        description: "Control law: SMC (eq. 24) or direct adaptive fuzzy SMC (section 4)" },
    smc_lambda: Real { causality: Parameter, variability: Fixed, unit: Some("1"), start: real(6.0), min: Some(0.0),
        description: "SMC sliding-surface pole lambda, 1/s (eq. 22)" },
    smc_Q: Real { causality: Parameter, variability: Fixed, unit: Some("1"), start: real(8.0), min: Some(0.0),
        description: "SMC switching gain Q, m/s2 (eq. 24)" },
    afsmc_lambda: Real { causality: Parameter, variability: Fixed, unit: Some("1"), start: real(4.0), min: Some(0.0),
        description: "AFSMC sliding-surface pole lambda, 1/s (eq. 22)" },
    afsmc_alpha1: Real { causality: Parameter, variability: Fixed, unit: Some("1"), start: real(2.0), min: Some(0.0),
        description: "AFSMC learning rate alpha1 of the fuzzy outputs B_hat (eq. 46)" },
    afsmc_alpha2: Real { causality: Parameter, variability: Fixed, unit: Some("1"), start: real(4.0), min: Some(0.0),
        description: "AFSMC learning rate alpha2 of the bound Psi_hat (eq. 48)" },
    afsmc_s_scale: Real { causality: Parameter, variability: Fixed, unit: Some("1"), start: real(10.0), min: Some(0.0),
        description: "Normalisation of s before the fuzzy sets: the sets see s / afsmc_s_scale (left open by the paper)" },
    afsmc_width: Real { causality: Parameter, variability: Fixed, unit: Some("1"), start: real(1.0), min: Some(0.0),
        description: "Width sigma of the three Gaussian sets centred at -1, 0, 1 on the normalised s (eq. 32; left open by the paper)" },
    afsmc_B0_1: Real { causality: Parameter, variability: Fixed, unit: Some("1"), start: real(-1.0), description: "Initial B_hat_1" },
    afsmc_B0_2: Real { causality: Parameter, variability: Fixed, unit: Some("1"), start: real(0.0), description: "Initial B_hat_2" },
    afsmc_B0_3: Real { causality: Parameter, variability: Fixed, unit: Some("1"), start: real(1.0), description: "Initial B_hat_3" },
    afsmc_Psi0: Real { causality: Parameter, variability: Fixed, unit: Some("1"), start: real(-0.1), description: "Initial Psi_hat" },
    gamma: Real { causality: Parameter, variability: Fixed, unit: Some("1"), start: real(20.0), min: Some(0.0),
        description: "Smooth-sign constant gamma: sign(s) ~ s / sqrt(s^2 + gamma) (eq. 25)" },
    // The plant the controller believes in
    cart_mass: Real { causality: Parameter, variability: Fixed, unit: Some("kg"), start: real(2.1), min: Some(0.0),
        description: "Cart mass M used by the law" },
    pendulum_mass: Real { causality: Parameter, variability: Fixed, unit: Some("kg"), start: real(0.65), min: Some(0.0),
        description: "Pendulum mass m used by the law" },
    pendulum_length: Real { causality: Parameter, variability: Fixed, unit: Some("m"), start: real(0.3729), min: Some(0.0),
        description: "Pendulum length L used by the law" },
    gravity: Real { causality: Parameter, variability: Fixed, unit: Some("m/s2"), start: real(9.81), min: Some(0.0),
        description: "Gravitational acceleration used by the law" },
    friction_compensation: Real { causality: Parameter, variability: Fixed, unit: Some("N"), start: real(0.0), min: Some(0.0),
        description: "Average rail friction F~s compensated (eq. 28 / 49): F += friction_compensation * sgn(x_dot); 0 = none" },
    friction_compensation_velocity: Real { causality: Parameter, variability: Fixed, unit: Some("m/s"), start: real(0.01), min: Some(0.0),
        description: "Velocity scale of the smooth sign x_dot / sqrt(x_dot^2 + v^2) used by the friction compensation" },
    // Safety
    F_max: Real { causality: Parameter, variability: Fixed, unit: Some("N"), start: real(100.0), min: Some(0.0),
        description: "Force limit: F is saturated to +/-F_max" },
    angle_limit: Real { causality: Parameter, variability: Fixed, unit: Some("rad"), display_unit: Some("deg"),
        start: real(80.0 * std::f64::consts::PI / 180.0), min: Some(0.0), max: Some(std::f64::consts::FRAC_PI_2),
        description: "Beyond |theta| = angle_limit the law (singular at 90 deg) is not evaluated: F = 0, status 2" },
    // I/O
    io_backend: String { causality: Parameter, variability: Fixed, start: Some(Start::String("fmi")),
        description: "Where signals flow: \"fmi\" = through the FMI variables (the only back-end of this release)" },
}

static ALGORITHM: EnumType = EnumType {
    name: "Algorithm",
    description: "Control law",
    items: &[
        EnumItem {
            name: "SMC",
            value: 1,
            description: "Sliding mode control with approximate feedback linearisation (eq. 24, 28)",
        },
        EnumItem { name: "AFSMC", value: 2, description: "Direct adaptive fuzzy sliding mode control (eq. 41-49)" },
    ],
};

use fmi2_export::variables::units::*;
static UNITS: &[Unit] = &[ONE, M, M_PER_S, M_PER_S2, RAD, RAD_PER_S, KG, N];

pub static INFO: ModelInfo = ModelInfo {
    model_name: "IPC_Controller",
    model_identifier: "IPC_Controller",
    description: "SMC and direct adaptive fuzzy SMC (AFSMC) for the high-friction inverted pendulum on a cart",
    author: "IPC reference implementation",
    version: env!("CARGO_PKG_VERSION"),
    copyright: "IPC reference implementation contributors",
    license: "MIT OR Apache-2.0",
    variables: VARIABLES,
    enumerations: std::slice::from_ref(&ALGORITHM),
    units: UNITS,
    default_experiment: DefaultExperiment { start_time: 0.0, stop_time: 10.0, tolerance: 1e-6, step_size: 1e-3 },
    needs_resources: false,
    guid_cache: std::sync::OnceLock::new(),
};

/// Model text for `documentation/index.html` (the variable table is generated).
pub const DOCUMENTATION: &str = include_str!("../doc/model.html");

/// The back-ends this build can drive.
const BACKENDS: &[&str] = &["fmi"];

fn configure(v: &Values) -> ControllerConfig {
    ControllerConfig {
        algorithm: if v.integer(vr::algorithm) == 2 { Algorithm::Afsmc } else { Algorithm::Smc },
        smc: ipc_control::SmcGains { lambda: v.real(vr::smc_lambda), q: v.real(vr::smc_Q) },
        afsmc: ipc_control::AfsmcGains {
            lambda: v.real(vr::afsmc_lambda),
            alpha1: v.real(vr::afsmc_alpha1),
            alpha2: v.real(vr::afsmc_alpha2),
            s_scale: v.real(vr::afsmc_s_scale),
            width: v.real(vr::afsmc_width),
            b0: [v.real(vr::afsmc_B0_1), v.real(vr::afsmc_B0_2), v.real(vr::afsmc_B0_3)],
            psi0: v.real(vr::afsmc_Psi0),
        },
        gamma: v.real(vr::gamma),
        model: PlantModel {
            cart_mass: v.real(vr::cart_mass),
            pendulum_mass: v.real(vr::pendulum_mass),
            pendulum_length: v.real(vr::pendulum_length),
            gravity: v.real(vr::gravity),
        },
        friction_compensation: v.real(vr::friction_compensation),
        friction_compensation_velocity: v.real(vr::friction_compensation_velocity),
        force_max: v.real(vr::F_max),
        angle_limit: v.real(vr::angle_limit),
    }
}

fn measured(v: &Values) -> [f64; 4] {
    [v.real(vr::x), v.real(vr::x_dot), v.real(vr::theta), v.real(vr::theta_dot)]
}

/// The controller FMU.
#[derive(Clone)]
pub struct ControllerFmu {
    controller: Option<Controller>,
    /// Command for the inputs currently set (what the outputs show).
    command: Option<Command>,
    /// Status last reported in the log, so a saturation episode is logged once.
    logged_status: Status,
}

impl ControllerFmu {
    fn update(&mut self, v: &mut Values, time: f64, log: &Logger) {
        let Some(ctl) = &self.controller else { return };
        let cmd = ctl.evaluate(measured(v));
        write_outputs(ctl, &cmd, v);
        if cmd.status != self.logged_status {
            match cmd.status {
                Status::Saturated => log.warning(&format!(
                    "t = {time} s: force saturated: the law asks {:.3} N, limited to F_max = {} N",
                    cmd.force_unsaturated, ctl.config.force_max
                )),
                Status::OutOfRange => log.warning(&format!(
                    "t = {time} s: theta = {} rad is beyond angle_limit = {} rad (or an input is not finite): \
                     the law is not evaluated, F = 0, adaptation frozen",
                    v.real(vr::theta),
                    ctl.config.angle_limit
                )),
                Status::Ok => log.event(&format!("t = {time} s: law applied normally again")),
            }
            self.logged_status = cmd.status;
        }
        self.command = Some(cmd);
    }
}

fn write_outputs(ctl: &Controller, cmd: &Command, v: &mut Values) {
    v.set_real(vr::F, cmd.force);
    v.set_real(vr::s, cmd.s);
    v.set_real(vr::Psi_hat, ctl.adaptation.psi_hat);
    v.set_real(vr::B_hat_1, ctl.adaptation.b_hat[0]);
    v.set_real(vr::B_hat_2, ctl.adaptation.b_hat[1]);
    v.set_real(vr::B_hat_3, ctl.adaptation.b_hat[2]);
    v.set_integer(vr::status, cmd.status as i32);
}

impl Model for ControllerFmu {
    fn info() -> &'static ModelInfo {
        &INFO
    }

    fn new() -> Self {
        ControllerFmu { controller: None, command: None, logged_status: Status::Ok }
    }

    fn initial_outputs(&self, v: &mut Values) {
        let ctl = Controller::new(configure(v));
        let cmd = ctl.evaluate(measured(v));
        write_outputs(&ctl, &cmd, v);
    }

    fn initialize(&mut self, v: &mut Values, start_time: f64, log: &Logger) -> Result<(), String> {
        let backend = v.string(vr::io_backend);
        if !BACKENDS.contains(&backend) {
            return Err(format!(
                "io_backend = \"{backend}\" is not a back-end of this build; supported: {} (signals through the FMI \
                 variables). Hardware back-ends (udp://HOST:PORT, serial:///dev/ttyXXX?baud=N) are not part of this release",
                BACKENDS.iter().map(|b| format!("\"{b}\"")).collect::<Vec<_>>().join(", ")
            ));
        }
        let config = configure(v);
        config.validate().map_err(|(name, msg)| format!("{name}: {msg}"))?;
        self.controller = Some(Controller::new(config));
        self.logged_status = Status::Ok;
        self.update(v, start_time, log);
        Ok(())
    }

    fn inputs_changed(&mut self, v: &mut Values, time: f64, log: &Logger) {
        self.update(v, time, log);
    }

    fn do_step(&mut self, v: &mut Values, time: f64, h: f64, log: &Logger) -> Result<(), StepFailure> {
        let ctl = self.controller.as_mut().ok_or_else(|| StepFailure::Error("controller is not initialised".into()))?;
        let cmd = match self.command {
            Some(c) => c,
            None => ctl.evaluate(measured(v)),
        };
        ctl.adapt(&cmd, h);
        // Outputs at t + h: same inputs until the master sets new ones, adapted parameters.
        self.update(v, time + h, log);
        Ok(())
    }

    fn save(&self, w: &mut StateWriter) {
        match &self.controller {
            None => w.u8(0),
            Some(c) => {
                w.u8(1);
                for b in c.adaptation.b_hat {
                    w.f64(b);
                }
                w.f64(c.adaptation.psi_hat);
                w.u8(self.logged_status as u8);
            }
        }
    }

    fn load(&mut self, r: &mut StateReader, v: &Values) -> Result<(), String> {
        if r.u8()? == 0 {
            *self = Self::new();
            return Ok(());
        }
        let mut ctl = Controller::new(configure(v));
        for b in &mut ctl.adaptation.b_hat {
            *b = r.f64()?;
        }
        ctl.adaptation.psi_hat = r.f64()?;
        self.logged_status = match r.u8()? {
            0 => Status::Ok,
            1 => Status::Saturated,
            2 => Status::OutOfRange,
            s => return Err(format!("invalid controller status {s} in the saved state")),
        };
        self.command = Some(ctl.evaluate(measured(v)));
        self.controller = Some(ctl);
        Ok(())
    }
}

fmi2_export::export_fmi2!(ControllerFmu);
pub use fmi2_c_abi as c_abi;
