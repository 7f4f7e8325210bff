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
//! Each law is a module with its gains, its state and a [`ControlLaw`] impl, and one
//! [`AlgorithmInfo`] row (name and value of the controller FMU's `algorithm` enumeration item,
//! its gains as the FMU names them, its state values) listed in [`ALGORITHMS`]. A [`Controller`]
//! runs whichever law it was built with; there is no other dispatch on the algorithm.

pub mod afsmc;
pub mod law;
pub mod lie;
pub mod smc;

pub use afsmc::{firing_strengths, Adaptation, Afsmc, AfsmcGains};
pub use law::{smooth_sign, Command, ControlLaw, Status};
pub use lie::{lie_terms, LieTerms, PlantModel};
pub use smc::{Smc, SmcGains};

/// The control laws, in the order the FMU enumeration, the cases and the demo list them.
pub const ALGORITHMS: &[AlgorithmInfo] = &[smc::ALGORITHM, afsmc::ALGORITHM];

/// The law named `name` (the FMU enumeration item), `None` if there is none.
pub fn algorithm(name: &str) -> Option<&'static AlgorithmInfo> {
    ALGORITHMS.iter().find(|a| a.name == name)
}

/// The law with the FMU enumeration value `value`, `None` if there is none.
pub fn algorithm_with_value(value: i32) -> Option<&'static AlgorithmInfo> {
    ALGORITHMS.iter().find(|a| a.value == value)
}

/// One gain of a law, as the controller FMU declares it (a Real parameter of this name, unit and
/// start value; `ipc-controller-model`'s tests hold the declarations to this).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gain {
    /// The FMU's parameter name: the law's name in lower case, `_`, the gain (the sweep tells
    /// a law's own parameters by that prefix).
    pub name: &'static str,
    /// The FMU's unit string ("1" for dimensionless).
    pub unit: &'static str,
    /// The paper's value (this project's choice where the paper leaves it open): the FMU's start.
    pub paper: f64,
    /// Must be a finite value > 0; otherwise any value is accepted.
    pub positive: bool,
}

impl Gain {
    /// `Ok` if `value` is admissible, else the error naming the gain.
    pub fn check(&self, value: f64) -> Result<(), ParameterError> {
        if self.positive && !(value.is_finite() && value > 0.0) {
            return Err(ParameterError {
                parameter: self.name,
                message: format!("must be a finite value > 0, got {value}"),
            });
        }
        Ok(())
    }
}

/// One value of a law's own state, shown by the controller FMU's output of this name and unit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StateValue {
    pub name: &'static str,
    pub unit: &'static str,
}

/// One control law as the controller FMU offers it.
#[derive(Clone, Copy)]
pub struct AlgorithmInfo {
    /// Name of the FMU enumeration item.
    pub name: &'static str,
    /// Value of the FMU enumeration item.
    pub value: i32,
    /// Description of the FMU enumeration item.
    pub description: &'static str,
    /// Its gains, in the order `build` takes them.
    pub gains: &'static [Gain],
    /// Its own state, in the order [`ControlLaw::state`] gives it.
    pub state: &'static [StateValue],
    /// The law from the values of `gains`, `None` for a wrong number of values (use
    /// [`AlgorithmInfo::law`], which says so).
    pub build: fn(&[f64]) -> Option<Box<dyn ControlLaw>>,
}

impl AlgorithmInfo {
    /// Value of the FMU enumeration item.
    pub const fn value(&self) -> i32 {
        self.value
    }

    /// The paper's gains, in `gains` order.
    pub fn paper_gains(&self) -> Vec<f64> {
        self.gains.iter().map(|g| g.paper).collect()
    }

    /// The law with these gains (in `gains` order; their values are not checked, see
    /// [`AlgorithmInfo::check_gains`]).
    pub fn law(&self, gains: &[f64]) -> Result<Box<dyn ControlLaw>, ParameterError> {
        (self.build)(gains).filter(|_| gains.len() == self.gains.len()).ok_or_else(|| ParameterError {
            parameter: "algorithm",
            message: format!(
                "{} takes {} gains ({}), got {} values",
                self.name,
                self.gains.len(),
                self.gains.iter().map(|g| g.name).collect::<Vec<_>>().join(", "),
                gains.len()
            ),
        })
    }

    /// Check gain values (in `gains` order); the error names the first gain at fault.
    pub fn check_gains(&self, gains: &[f64]) -> Result<(), ParameterError> {
        self.gains.iter().zip(gains).try_for_each(|(g, &x)| g.check(x))
    }
}

impl std::fmt::Debug for AlgorithmInfo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AlgorithmInfo").field("name", &self.name).field("value", &self.value).finish_non_exhaustive()
    }
}

/// A configuration value that makes no sense, with what is wrong (mirrors
/// `ipc_physics::ParameterError`; this crate does not depend on the plant physics).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{parameter}: {message}")]
pub struct ParameterError {
    /// Name of the offending parameter (as the controller FMU calls it).
    pub parameter: &'static str,
    pub message: String,
}

/// What every law is configured with besides its own gains.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerConfig {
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

/// The controller: the shared configuration and one law with its gains and state.
#[derive(Debug)]
pub struct Controller {
    pub config: ControllerConfig,
    pub algorithm: &'static AlgorithmInfo,
    law: Box<dyn ControlLaw>,
}

impl Clone for Controller {
    fn clone(&self) -> Controller {
        Controller { config: self.config, algorithm: self.algorithm, law: self.law.boxed_clone() }
    }
}

impl Controller {
    /// The law `algorithm` with `gains` (in its `gains` order). Neither the configuration nor
    /// the gains are checked (`ControllerConfig::check`, `AlgorithmInfo::check_gains`); only
    /// their number, which must be the law's.
    pub fn new(
        config: ControllerConfig,
        algorithm: &'static AlgorithmInfo,
        gains: &[f64],
    ) -> Result<Controller, ParameterError> {
        Ok(Controller { config, algorithm, law: algorithm.law(gains)? })
    }

    /// The law `algorithm` with the paper's gains.
    pub fn paper(config: ControllerConfig, algorithm: &'static AlgorithmInfo) -> Controller {
        Controller::new(config, algorithm, &algorithm.paper_gains()).expect("the paper gains fit their law (tested)")
    }

    /// Evaluate the law at the measured state (no side effects). Never panics, whatever the
    /// configuration: one that the checks refuse may give nonsense, or no force.
    #[inline]
    pub fn evaluate(&self, state: [f64; 4]) -> Command {
        self.law.evaluate(&self.config, state)
    }

    /// Advance the law's state over `h` seconds with the command held, as the inputs are held
    /// over a communication step (the AFSMC's adaptation laws, eq. 46, 48; frozen when the law
    /// is out of range).
    pub fn advance(&mut self, cmd: &Command, h: f64) {
        self.law.advance(cmd, h);
    }

    /// The law back to its initial state.
    pub fn reset(&mut self) {
        self.law.reset();
    }

    /// The law's own state, in the order of `algorithm.state`.
    pub fn state(&self) -> &[f64] {
        self.law.state()
    }

    /// The same, to restore a saved state.
    pub fn state_mut(&mut self) -> &mut [f64] {
        self.law.state_mut()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn afsmc() -> Controller {
        Controller::paper(ControllerConfig::PAPER, &afsmc::ALGORITHM)
    }

    fn smc() -> Controller {
        Controller::paper(ControllerConfig::PAPER, &smc::ALGORITHM)
    }

    /// The gains of `row` with gain `name` set to `value`.
    fn gains_with(row: &AlgorithmInfo, name: &str, value: f64) -> Vec<f64> {
        let i = row.gains.iter().position(|g| g.name == name).unwrap_or_else(|| panic!("{}: no gain {name}", row.name));
        let mut g = row.paper_gains();
        g[i] = value;
        g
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
        let start = c.state().to_vec();
        assert_eq!(start, [-1.0, 0.0, 1.0, -0.1], "B(0), Psi(0) of the paper");
        for _ in 0..100 {
            c.advance(&cmd, 1e-3);
        }
        for i in 0..3 {
            let expected = start[i] + 0.1 * 2.0 * cmd.s * cmd.w[i];
            assert!((c.state()[i] - expected).abs() < 1e-12);
        }
        assert!((c.state()[3] - (start[3] - 0.1 * 4.0 * cmd.s.abs())).abs() < 1e-12);
        c.reset();
        assert_eq!(c.state(), &start[..]);
    }

    #[test]
    fn saturation_and_out_of_range_never_give_nan() {
        let c = smc();
        let big = c.evaluate([5.0, 0.0, 0.5, 8.0]);
        assert_eq!(big.status, Status::Saturated);
        assert_eq!(big.force.abs(), 100.0);
        for th in [1.4, 1.5707963267948966, -1.6, 3.0] {
            let cmd = c.evaluate([0.0, 0.0, th, 0.0]);
            assert_eq!((cmd.status, cmd.force), (Status::OutOfRange, 0.0), "theta {th}");
        }
        let negative_limit = ControllerConfig { force_max: -5.0, ..ControllerConfig::PAPER };
        assert!(negative_limit.check().is_err());
        let c2 = Controller::paper(negative_limit, &smc::ALGORITHM);
        assert!(c2.evaluate([0.0, 0.0, 0.1, 0.0]).force.is_finite(), "no panic, a finite force");
        let nan = c.evaluate([f64::NAN, 0.0, 0.1, 0.0]);
        assert_eq!((nan.status, nan.force), (Status::OutOfRange, 0.0));
        let mut a = afsmc();
        let before = a.state().to_vec();
        let cmd = a.evaluate([0.0, 0.0, 1.5, 0.0]);
        a.advance(&cmd, 1e-3);
        assert_eq!(a.state(), &before[..], "adaptation frozen out of range");
    }

    /// Near the upright, SMC's equivalent control with a perfect model makes s decay as
    /// ds/dt = g_z Q sgn(s) (eq. 23-24): check with a finite difference along the true
    /// frictionless dynamics of eq. 3, which ties the whole law (eq. 22-28) together.
    #[test]
    fn smc_sliding_variable_decays_at_the_reaching_rate() {
        let c = smc();
        let m = c.config.model;
        let (lambda, q) = (6.0, 8.0);
        assert_eq!(smc::ALGORITHM.paper_gains(), [lambda, q]);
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
        let s_of = |x| law::sliding_variable(lambda, &lie_terms(&m, x));
        assert_eq!(s_of(x), cmd.s);
        let ds = (s_of(shifted(1.0)) - s_of(shifted(-1.0))) / (2.0 * e);
        let lie = lie_terms(&m, x);
        // The only difference from the ideal rate is the term eq. 11 neglects: it enters y''' and
        // so s through 3 lambda y''', giving 3 lambda L_g L_f^2 h v.
        let expected = lie.g_z * q * smooth_sign(cmd.s, c.config.gamma) + 3.0 * lambda * lie.lg_lf2_h * cmd.v;
        assert!((ds - expected).abs() < 1e-5 * (1.0 + expected.abs()), "ds/dt {ds} vs {expected}");
    }

    #[test]
    fn algorithms_are_listed_once_with_distinct_names_values_gains_and_state() {
        let mut gain_names = Vec::new();
        let mut state_names = Vec::new();
        for (i, r) in ALGORITHMS.iter().enumerate() {
            assert!(ALGORITHMS[i + 1..].iter().all(|o| o.name != r.name && o.value != r.value), "{r:?}");
            assert!(!r.description.is_empty() && r.value != 0, "{r:?}");
            assert_eq!(algorithm(r.name).map(|a| a.value), Some(r.value));
            assert_eq!(algorithm_with_value(r.value).map(|a| a.name), Some(r.name));
            let prefix = format!("{}_", r.name.to_lowercase());
            for g in r.gains {
                assert!(g.name.starts_with(&prefix), "{}: gain {} does not start with {prefix}", r.name, g.name);
                assert!(g.check(g.paper).is_ok(), "{}: the paper value of {} is refused", r.name, g.name);
                gain_names.push(g.name);
            }
            state_names.extend(r.state.iter().map(|s| s.name));
            let law = Controller::paper(ControllerConfig::PAPER, r);
            assert_eq!(law.state().len(), r.state.len(), "{}: state values against its row", r.name);
        }
        for names in [&gain_names, &state_names] {
            let mut sorted = names.clone();
            sorted.sort();
            sorted.dedup();
            assert_eq!(sorted.len(), names.len(), "a name twice: {names:?}");
        }
        assert!(algorithm_with_value(0).is_none() && algorithm_with_value(99).is_none() && algorithm("PID").is_none());
    }

    #[test]
    fn a_wrong_number_of_gains_is_refused_with_the_gains_named() {
        for r in ALGORITHMS {
            let mut g = r.paper_gains();
            g.push(1.0);
            let e = Controller::new(ControllerConfig::PAPER, r, &g).unwrap_err();
            assert_eq!(e.parameter, "algorithm");
            assert!(e.message.contains(r.gains[0].name) && e.message.contains(&format!("got {}", g.len())), "{e}");
            assert!(Controller::new(ControllerConfig::PAPER, r, &g[..g.len() - 2]).is_err());
        }
    }

    /// Every gain reaches its law: changing it alone changes the command or the state along a
    /// short trajectory (a gain read from the wrong place, or not at all, fails here).
    #[test]
    fn every_gain_changes_what_its_law_does() {
        let states: Vec<[f64; 4]> = (0..200)
            .map(|i| {
                let a = i as f64 * 0.05;
                [0.5 * a.cos(), 0.3 * a.sin(), 0.3 * (0.7 * a).sin(), 0.8 * (1.3 * a).cos()]
            })
            .collect();
        let run = |r: &'static AlgorithmInfo, gains: &[f64]| {
            let mut c = Controller::new(ControllerConfig::PAPER, r, gains).unwrap();
            let mut out = Vec::new();
            for &x in &states {
                let cmd = c.evaluate(x);
                c.advance(&cmd, 1e-2);
                out.push((cmd, c.state().to_vec()));
            }
            out
        };
        for r in ALGORITHMS {
            let base = run(r, &r.paper_gains());
            for g in r.gains {
                let changed = run(r, &gains_with(r, g.name, g.paper * 1.5 + 0.25));
                assert_ne!(base, changed, "{}: {} changes nothing", r.name, g.name);
            }
        }
    }

    /// Along a trajectory that saturates and leaves the angle range, an adaptive law's state
    /// moves, a law without state has none, and `reset` returns to the start; a clone runs on
    /// by itself.
    #[test]
    fn laws_advance_reset_and_clone() {
        for row in ALGORITHMS {
            let config = ControllerConfig { force_max: 30.0, ..ControllerConfig::PAPER };
            let mut ctl = Controller::paper(config, row);
            let start = ctl.state().to_vec();
            let mut statuses = Vec::new();
            let mut copy = None;
            for i in 0..3000 {
                let a = i as f64 * 0.002;
                let state = [0.8 * a.cos(), 0.4 * (1.3 * a).sin(), 1.5 * (0.7 * a).sin(), 2.0 * (2.1 * a).cos()];
                let cmd = ctl.evaluate(state);
                statuses.push(cmd.status);
                ctl.advance(&cmd, 1e-3);
                if i == 1500 {
                    copy = Some(ctl.clone());
                }
            }
            for s in [Status::Ok, Status::Saturated, Status::OutOfRange] {
                assert!(statuses.contains(&s), "{}: the trajectory never gives {s:?}", row.name);
            }
            if row.state.is_empty() {
                assert!(ctl.state().is_empty());
            } else {
                assert_ne!(ctl.state(), &start[..], "{} adapted nothing", row.name);
                assert_ne!(
                    copy.as_ref().unwrap().state(),
                    ctl.state(),
                    "{}: the clone moved with the original",
                    row.name
                );
            }
            ctl.reset();
            assert_eq!(ctl.state(), &start[..]);
        }
    }

    /// No configuration makes `evaluate` panic (`f64::clamp` did for F_max < 0); a force limit
    /// that is not a number >= 0 counts as 0: no force, status saturated.
    #[test]
    fn evaluate_never_panics_and_a_bad_force_limit_gives_no_force() {
        let state = [0.3, -0.2, 0.1, 0.5];
        for alg in ALGORITHMS {
            for force_max in [-1.0, -1e-300, f64::NAN, f64::NEG_INFINITY] {
                let cfg = ControllerConfig { force_max, ..ControllerConfig::PAPER };
                let cmd = Controller::paper(cfg, alg).evaluate(state);
                assert_eq!(cmd.force, 0.0, "{alg:?} F_max {force_max}");
                assert_eq!(cmd.status, Status::Saturated, "{alg:?} F_max {force_max}");
                assert!(cfg.check().is_err());
            }
            let zero = ControllerConfig { force_max: 0.0, ..ControllerConfig::PAPER };
            assert_eq!(Controller::paper(zero, alg).evaluate(state).force, 0.0);
            for x in [f64::NAN, -1.0, 0.0, f64::INFINITY] {
                let mut cfg = ControllerConfig::PAPER;
                cfg.gamma = x;
                cfg.angle_limit = x;
                cfg.model.pendulum_length = x;
                cfg.friction_compensation_velocity = x;
                let gains: Vec<f64> = alg.gains.iter().map(|g| if g.positive { x } else { g.paper }).collect();
                assert!(alg.gains.iter().all(|g| !g.positive) || alg.check_gains(&gains).is_err());
                let mut c = Controller::new(cfg, alg, &gains).unwrap();
                let cmd = c.evaluate(state);
                c.advance(&cmd, 1e-3);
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
        let e = smc::ALGORITHM.check_gains(&gains_with(&smc::ALGORITHM, "smc_Q", 0.0)).unwrap_err();
        assert_eq!(e.to_string(), "smc_Q: must be a finite value > 0, got 0");
        let a = &afsmc::ALGORITHM;
        assert!(a.check_gains(&gains_with(a, "afsmc_Psi0", 3.0)).is_ok(), "the initial estimates may be anything");
        assert_eq!(a.check_gains(&gains_with(a, "afsmc_width", f64::NAN)).unwrap_err().parameter, "afsmc_width");
    }
}
