//! Sliding-mode controllers of the reference paper for the inverted pendulum on a cart.
//!
//! Both controllers act on the flat-like output `y = x + L ln(tan th + sec th)` (eq. 8) of the
//! frictionless model written with the virtual input `v` (the cart acceleration, eq. 4-5):
//! `y'''' = f_z + g_z v` (eq. 12-14) once the small term `-2 th' tan(th) v` of `y'''` is
//! neglected (eq. 11). The sliding variable is `s = (d/dt + lambda)^3 y` (eq. 22).
//! * SMC ([`smc`], eq. 24): `v = -(f_z + 3 lambda y''' + 3 lambda^2 y'' + lambda^3 y')/g_z + Q sgn(s)`.
//! * AFSMC ([`afsmc`], section 4): `v = B^T w(s) + Psi sgn(s) sign(g_z)` with `B' = alpha1 s w`
//!   (eq. 46) and `Psi' = alpha2 |s| sign(g_z)` (eq. 48); `w` are the normalised firing strengths
//!   of three Gaussian sets on the normalised sliding variable.
//!
//! `sgn` is the smooth sign `s / sqrt(s^2 + gamma)` (eq. 25). The force follows from eq. 28/49:
//! `F = (M + m sin^2 th) v + m g cos th sin th - m L th'^2 sin th` plus friction compensation.
//!
//! Every law implements [`ControlLaw`]; [`ALGORITHMS`] lists them once, with the name and value
//! of the controller FMU's `algorithm` enumeration item. A new law is a module with a
//! [`ControlLaw`], an [`Algorithm`] variant (the compiler then asks for its arms in
//! [`Controller`]) and an [`ALGORITHMS`] row.

pub mod afsmc;
pub mod law;
pub mod lie;
pub mod smc;

pub use afsmc::{firing_strengths, Adaptation, Afsmc, AfsmcGains};
pub use law::{smooth_sign, Command, ControlLaw, Status};
pub use lie::{lie_terms, LieTerms, PlantModel};
pub use smc::{Smc, SmcGains};

/// Which control law; the value is the controller FMU's `algorithm` enumeration value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Algorithm {
    Smc = 1,
    Afsmc = 2,
}

impl Algorithm {
    /// The algorithm with the enumeration value `value`, `None` if there is none.
    pub fn from_value(value: i32) -> Option<Algorithm> {
        ALGORITHMS.iter().find(|a| a.value() == value).map(|a| a.algorithm)
    }

    /// Its row of [`ALGORITHMS`].
    pub fn info(self) -> &'static AlgorithmInfo {
        ALGORITHMS.iter().find(|a| a.algorithm == self).expect("every algorithm has a row in ALGORITHMS (tested)")
    }
}

/// One control law as the controller FMU offers it.
#[derive(Clone, Copy)]
pub struct AlgorithmInfo {
    pub algorithm: Algorithm,
    /// Name of the FMU enumeration item.
    pub name: &'static str,
    /// Description of the FMU enumeration item.
    pub description: &'static str,
    /// The law, set up from a configuration.
    pub build: fn(&ControllerConfig) -> Box<dyn ControlLaw>,
}

impl AlgorithmInfo {
    /// Value of the FMU enumeration item.
    pub const fn value(&self) -> i32 {
        self.algorithm as i32
    }
}

impl std::fmt::Debug for AlgorithmInfo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AlgorithmInfo").field("name", &self.name).field("value", &self.value()).finish_non_exhaustive()
    }
}

/// The control laws, in the order the FMU enumeration, the cases and the demo list them.
pub const ALGORITHMS: &[AlgorithmInfo] = &[
    AlgorithmInfo {
        algorithm: Algorithm::Smc,
        name: "SMC",
        description: "Sliding mode control with approximate feedback linearisation (eq. 24, 28)",
        build: |c| Box::new(Smc::new(*c)),
    },
    AlgorithmInfo {
        algorithm: Algorithm::Afsmc,
        name: "AFSMC",
        description: "Direct adaptive fuzzy sliding mode control (eq. 41-49)",
        build: |c| Box::new(Afsmc::new(*c)),
    },
];

/// A configuration value that makes no sense, with what is wrong (mirrors
/// `ipc_physics::ParameterError`; this crate does not depend on the plant physics).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{parameter}: {message}")]
pub struct ParameterError {
    /// Name of the offending parameter (as the controller FMU calls it).
    pub parameter: &'static str,
    pub message: String,
}

/// Everything the controller is configured with.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerConfig {
    pub algorithm: Algorithm,
    pub smc: SmcGains,
    pub afsmc: AfsmcGains,
    /// Smooth-sign constant `gamma` of eq. 25.
    pub gamma: f64,
    /// The plant the controller believes in.
    pub model: PlantModel,
    /// Average friction level `F~s` compensated in eq. 28/49 [N] (0 = none).
    pub friction_compensation: f64,
    /// Velocity scale of the smooth sign that gives the compensation its direction [m/s].
    pub friction_compensation_velocity: f64,
    /// Force limit [N].
    pub force_max: f64,
    /// Beyond this pendulum angle from the upright the law is not evaluated [rad].
    pub angle_limit: f64,
}

impl ControllerConfig {
    /// The paper's settings, with this project's choice for what the paper leaves open.
    pub const PAPER: ControllerConfig = ControllerConfig {
        algorithm: Algorithm::Smc,
        smc: SmcGains { lambda: 6.0, q: 8.0 },
        afsmc: AfsmcGains {
            lambda: 4.0,
            alpha1: 2.0,
            alpha2: 4.0,
            s_scale: 10.0,
            width: 1.0,
            b0: [-1.0, 0.0, 1.0],
            psi0: -0.1,
        },
        gamma: 20.0,
        model: PlantModel::PAPER,
        friction_compensation: 0.0,
        friction_compensation_velocity: 0.01,
        force_max: 100.0,
        angle_limit: 80.0 * std::f64::consts::PI / 180.0,
    };

    /// Check the configuration; the error names the parameter (as the FMU calls it).
    pub fn check(&self) -> Result<(), ParameterError> {
        let err = |parameter, message| Err(ParameterError { parameter, message });
        let positive = [
            ("smc_lambda", self.smc.lambda),
            ("smc_Q", self.smc.q),
            ("afsmc_lambda", self.afsmc.lambda),
            ("afsmc_alpha1", self.afsmc.alpha1),
            ("afsmc_alpha2", self.afsmc.alpha2),
            ("afsmc_s_scale", self.afsmc.s_scale),
            ("afsmc_width", self.afsmc.width),
            ("gamma", self.gamma),
            ("cart_mass", self.model.cart_mass),
            ("pendulum_mass", self.model.pendulum_mass),
            ("pendulum_length", self.model.pendulum_length),
            ("gravity", self.model.gravity),
            ("friction_compensation_velocity", self.friction_compensation_velocity),
            ("F_max", self.force_max),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return err(name, format!("must be a finite value > 0, got {v}"));
            }
        }
        if !(self.friction_compensation.is_finite() && self.friction_compensation >= 0.0) {
            return err("friction_compensation", format!("must be >= 0 N, got {}", self.friction_compensation));
        }
        if !(self.angle_limit > 0.0 && self.angle_limit < std::f64::consts::FRAC_PI_2) {
            return err("angle_limit", format!("must lie in (0, pi/2) rad, got {}", self.angle_limit));
        }
        Ok(())
    }
}

/// The controller: configuration plus adaptive state, running the law `config.algorithm`.
///
/// It keeps the AFSMC estimates in `adaptation` whatever the algorithm (SMC leaves them at
/// `B(0)`, `Psi(0)`), so that the FMU's outputs and saved states are the same for every law.
#[derive(Clone, Debug, PartialEq)]
pub struct Controller {
    pub config: ControllerConfig,
    pub adaptation: Adaptation,
}

impl Controller {
    pub fn new(config: ControllerConfig) -> Controller {
        Controller { config, adaptation: Adaptation::initial(&config.afsmc) }
    }

    fn lambda(&self) -> f64 {
        match self.config.algorithm {
            Algorithm::Smc => self.config.smc.lambda,
            Algorithm::Afsmc => self.config.afsmc.lambda,
        }
    }

    /// Sliding variable of eq. 22 for the lie terms of a state.
    pub fn sliding_variable(&self, lie: &LieTerms) -> f64 {
        law::sliding_variable(self.lambda(), lie)
    }

    /// Evaluate the law at the measured state (no side effects). Never panics, whatever the
    /// configuration: one that `check` refuses may give nonsense, or no force.
    pub fn evaluate(&self, state: [f64; 4]) -> Command {
        // The shared terms once, then the law's own part (as fast as one law alone).
        let c = &self.config;
        if !law::in_range(c, state) {
            return Command::OUT_OF_RANGE;
        }
        // A select, not a branch: a second branch on the algorithm makes the compiler copy
        // the shared terms into each law's path (measurably slower).
        let lambda = if c.algorithm == Algorithm::Afsmc { c.afsmc.lambda } else { c.smc.lambda };
        let t = law::sliding_terms(c, lambda, state);
        let (v, w) = match c.algorithm {
            Algorithm::Smc => smc::virtual_input(c, &t),
            Algorithm::Afsmc => afsmc::virtual_input(c, &self.adaptation, &t),
        };
        law::command_for_virtual_input(c, state, v, t.s, w, t.sign_gz)
    }

    /// Advance the adaptation laws (eq. 46, 48) over `h` seconds with the command held, as the
    /// inputs are held over a communication step. Frozen when the law is out of range.
    pub fn adapt(&mut self, cmd: &Command, h: f64) {
        match self.config.algorithm {
            Algorithm::Smc => {}
            Algorithm::Afsmc => afsmc::adapt(&self.config.afsmc, &mut self.adaptation, cmd, h),
        }
    }
}

impl ControlLaw for Controller {
    fn evaluate(&self, state: [f64; 4]) -> Command {
        Controller::evaluate(self, state)
    }
    fn advance(&mut self, cmd: &Command, h: f64) {
        self.adapt(cmd, h);
    }
    fn reset(&mut self) {
        self.adaptation = Adaptation::initial(&self.config.afsmc);
    }
    fn adaptation(&self) -> Option<&Adaptation> {
        (self.config.algorithm == Algorithm::Afsmc).then_some(&self.adaptation)
    }
    fn adaptation_mut(&mut self) -> Option<&mut Adaptation> {
        (self.config.algorithm == Algorithm::Afsmc).then_some(&mut self.adaptation)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn afsmc() -> Controller {
        Controller::new(ControllerConfig { algorithm: Algorithm::Afsmc, ..ControllerConfig::PAPER })
    }

    #[test]
    fn firing_strengths_are_normalised_and_survive_large_s() {
        for s in [-1e9, -50.0, -10.0, 0.0, 3.0, 10.0, 1e9] {
            let w = firing_strengths(s, 10.0, 1.0);
            assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12 && w.iter().all(|x| x.is_finite()), "{s}: {w:?}");
        }
        let w = firing_strengths(0.0, 10.0, 1.0);
        assert!(w[1] > w[0] && (w[0] - w[2]).abs() < 1e-15);
    }

    #[test]
    fn adaptation_integrates_eq_46_and_48_with_the_command_held() {
        let mut c = afsmc();
        let cmd = c.evaluate([0.2, 0.0, 0.05, 0.0]);
        let (b0, p0) = (c.adaptation.b_hat, c.adaptation.psi_hat);
        for _ in 0..100 {
            c.adapt(&cmd, 1e-3);
        }
        for i in 0..3 {
            let expected = b0[i] + 0.1 * 2.0 * cmd.s * cmd.w[i];
            assert!((c.adaptation.b_hat[i] - expected).abs() < 1e-12);
        }
        assert!((c.adaptation.psi_hat - (p0 - 0.1 * 4.0 * cmd.s.abs())).abs() < 1e-12);
    }

    #[test]
    fn saturation_and_out_of_range_never_give_nan() {
        let c = Controller::new(ControllerConfig::PAPER);
        let big = c.evaluate([5.0, 0.0, 0.5, 8.0]);
        assert_eq!(big.status, Status::Saturated);
        assert_eq!(big.force.abs(), 100.0);
        for th in [1.4, 1.5707963267948966, -1.6, 3.0] {
            let cmd = c.evaluate([0.0, 0.0, th, 0.0]);
            assert_eq!((cmd.status, cmd.force), (Status::OutOfRange, 0.0), "theta {th}");
        }
        let negative_limit = Controller::new(ControllerConfig { force_max: -5.0, ..ControllerConfig::PAPER });
        assert!(negative_limit.config.check().is_err());
        assert!(negative_limit.evaluate([0.0, 0.0, 0.1, 0.0]).force.is_finite(), "no panic, a finite force");
        let nan = c.evaluate([f64::NAN, 0.0, 0.1, 0.0]);
        assert_eq!((nan.status, nan.force), (Status::OutOfRange, 0.0));
        let mut a = afsmc();
        let before = a.adaptation;
        let cmd = a.evaluate([0.0, 0.0, 1.5, 0.0]);
        a.adapt(&cmd, 1e-3);
        assert_eq!(a.adaptation, before, "adaptation frozen out of range");
    }

    /// Near the upright, SMC's equivalent control with a perfect model makes s decay as
    /// ds/dt = g_z Q sgn(s) (eq. 23-24): check with a finite difference along the true
    /// frictionless dynamics of eq. 3, which ties the whole law (eq. 22-28) together.
    #[test]
    fn smc_sliding_variable_decays_at_the_reaching_rate() {
        let c = Controller::new(ControllerConfig::PAPER);
        let m = c.config.model;
        let x = [0.3, -0.1, 0.05, 0.2];
        let cmd = c.evaluate(x);
        let deriv = |x: [f64; 4]| {
            let (mm, mc, l, g) = (m.pendulum_mass, m.cart_mass, m.pendulum_length, m.gravity);
            let (s, co) = x[2].sin_cos();
            let d = mc + mm * s * s;
            let xa = (cmd.force - mm * g * co * s + mm * l * x[3] * x[3] * s) / d;
            let ta = ((mc + mm) * g * s - mm * l * x[3] * x[3] * co * s - co * cmd.force) / (d * l);
            [x[1], xa, x[3], ta]
        };
        let e = 1e-7;
        let d = deriv(x);
        let shifted = |k: f64| [0, 1, 2, 3].map(|i| x[i] + k * e * d[i]);
        let s_of = |x| c.sliding_variable(&lie_terms(&m, x));
        let ds = (s_of(shifted(1.0)) - s_of(shifted(-1.0))) / (2.0 * e);
        let lie = lie_terms(&m, x);
        // The only difference from the ideal rate is the term eq. 11 neglects: it enters y''' and
        // so s through 3 lambda y''', giving 3 lambda L_g L_f^2 h v.
        let lambda = c.config.smc.lambda;
        let expected =
            lie.g_z * c.config.smc.q * smooth_sign(cmd.s, c.config.gamma) + 3.0 * lambda * lie.lg_lf2_h * cmd.v;
        assert!((ds - expected).abs() < 1e-5 * (1.0 + expected.abs()), "ds/dt {ds} vs {expected}");
    }

    /// Every algorithm, listed by hand: a new variant fails to compile here until it is added.
    fn every_algorithm() -> Vec<Algorithm> {
        let all = vec![Algorithm::Smc, Algorithm::Afsmc];
        for a in &all {
            match a {
                Algorithm::Smc | Algorithm::Afsmc => {}
            }
        }
        all
    }

    #[test]
    fn algorithms_are_listed_once_with_distinct_names_and_values() {
        for a in every_algorithm() {
            let rows: Vec<_> = ALGORITHMS.iter().filter(|r| r.algorithm == a).collect();
            assert_eq!(rows.len(), 1, "{a:?} has {} rows in ALGORITHMS", rows.len());
            assert_eq!(Algorithm::from_value(a as i32), Some(a));
            assert_eq!(a.info().value(), a as i32);
        }
        for (i, r) in ALGORITHMS.iter().enumerate() {
            assert!(ALGORITHMS[i + 1..].iter().all(|o| o.name != r.name && o.value() != r.value()), "{r:?}");
            assert!(!r.description.is_empty());
        }
        assert_eq!(Algorithm::from_value(0), None);
        assert_eq!(Algorithm::from_value(99), None);
    }

    /// The law each row builds is the one `Controller` runs, bit for bit, along a trajectory
    /// that saturates and leaves the angle range, and `reset` returns it to its start.
    #[test]
    fn built_laws_run_as_the_controller_does() {
        for row in ALGORITHMS {
            let config = ControllerConfig { algorithm: row.algorithm, force_max: 30.0, ..ControllerConfig::PAPER };
            let mut law = (row.build)(&config);
            let mut ctl = Controller::new(config);
            let start = law.adaptation().copied();
            let mut statuses = Vec::new();
            for i in 0..3000 {
                let a = i as f64 * 0.002;
                let state = [0.8 * a.cos(), 0.4 * (1.3 * a).sin(), 1.5 * (0.7 * a).sin(), 2.0 * (2.1 * a).cos()];
                let (c1, c2) = (law.evaluate(state), ctl.evaluate(state));
                assert_eq!(c1, c2, "{} at {state:?}", row.name);
                statuses.push(c1.status);
                law.advance(&c1, 1e-3);
                ctl.adapt(&c2, 1e-3);
                assert_eq!(law.adaptation(), ControlLaw::adaptation(&ctl), "{}", row.name);
            }
            for s in [Status::Ok, Status::Saturated, Status::OutOfRange] {
                assert!(statuses.contains(&s), "{}: the trajectory never gives {s:?}", row.name);
            }
            match row.algorithm {
                Algorithm::Afsmc => assert_ne!(law.adaptation().copied(), start, "AFSMC adapted nothing"),
                Algorithm::Smc => assert!(law.adaptation().is_none()),
            }
            law.reset();
            assert_eq!(law.adaptation().copied(), start);
        }
    }

    /// No configuration makes `evaluate` panic (`f64::clamp` did for F_max < 0); a force limit
    /// that is not a number >= 0 counts as 0: no force, status saturated.
    #[test]
    fn evaluate_never_panics_and_a_bad_force_limit_gives_no_force() {
        let state = [0.3, -0.2, 0.1, 0.5];
        for alg in every_algorithm() {
            for force_max in [-1.0, -1e-300, f64::NAN, f64::NEG_INFINITY] {
                let c = Controller::new(ControllerConfig { algorithm: alg, force_max, ..ControllerConfig::PAPER });
                let cmd = c.evaluate(state);
                assert_eq!(cmd.force, 0.0, "{alg:?} F_max {force_max}");
                assert_eq!(cmd.status, Status::Saturated, "{alg:?} F_max {force_max}");
                assert!(c.config.check().is_err());
            }
            let zero = Controller::new(ControllerConfig { algorithm: alg, force_max: 0.0, ..ControllerConfig::PAPER });
            assert_eq!(zero.evaluate(state).force, 0.0);
            let odd = [f64::NAN, -1.0, 0.0, f64::INFINITY];
            for x in odd {
                let mut cfg = ControllerConfig { algorithm: alg, ..ControllerConfig::PAPER };
                cfg.gamma = x;
                cfg.angle_limit = x;
                cfg.afsmc.width = x;
                cfg.afsmc.s_scale = x;
                cfg.model.pendulum_length = x;
                cfg.friction_compensation_velocity = x;
                let mut c = Controller::new(cfg);
                let cmd = c.evaluate(state);
                c.adapt(&cmd, 1e-3);
                assert!(cmd.force.abs() <= cfg.force_max, "{alg:?} {x}: {cmd:?}");
            }
        }
    }

    #[test]
    fn check_names_the_parameter() {
        assert!(ControllerConfig::PAPER.check().is_ok());
        let e = ControllerConfig { force_max: -1.0, ..ControllerConfig::PAPER }.check().unwrap_err();
        assert_eq!(e.to_string(), "F_max: must be a finite value > 0, got -1");
        let e = ControllerConfig { angle_limit: 2.0, ..ControllerConfig::PAPER }.check().unwrap_err();
        assert_eq!(e.parameter, "angle_limit");
    }
}
