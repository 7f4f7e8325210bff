//! Sliding-mode controllers of the reference paper for the inverted pendulum on a cart.
//!
//! Both controllers act on the flat-like output `y = x + L ln(tan th + sec th)` (eq. 8) of the
//! frictionless model written with the virtual input `v` (the cart acceleration, eq. 4-5):
//! `y'''' = f_z + g_z v` (eq. 12-14) once the small term `-2 th' tan(th) v` of `y'''` is
//! neglected (eq. 11). The sliding variable is `s = (d/dt + lambda)^3 y` (eq. 22).
//! * SMC (eq. 24): `v = -(f_z + 3 lambda y''' + 3 lambda^2 y'' + lambda^3 y')/g_z + Q sgn(s)`.
//! * AFSMC (section 4): `v = B^T w(s) + Psi sgn(s) sign(g_z)` with `B' = alpha1 s w` (eq. 46)
//!   and `Psi' = alpha2 |s| sign(g_z)` (eq. 48); `w` are the normalised firing strengths of three
//!   Gaussian sets on the normalised sliding variable.
//!
//! `sgn` is the smooth sign `s / sqrt(s^2 + gamma)` (eq. 25). The force follows from eq. 28/49:
//! `F = (M + m sin^2 th) v + m g cos th sin th - m L th'^2 sin th` plus friction compensation.

pub mod lie;

pub use lie::{lie_terms, LieTerms, PlantModel};

/// Which control law.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Algorithm {
    Smc = 1,
    Afsmc = 2,
}

/// SMC design parameters (paper: lambda = 6, Q = 8).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SmcGains {
    pub lambda: f64,
    pub q: f64,
}

/// AFSMC design parameters (paper: lambda = 4, alpha1 = 2, alpha2 = 4, B(0) = [-1, 0, 1],
/// Psi(0) = -0.1). The paper leaves the normalisation of `s` and the set widths open: `s_scale`
/// divides `s` before the fuzzy sets (centres -1, 0, 1), `width` is their Gaussian width.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AfsmcGains {
    pub lambda: f64,
    pub alpha1: f64,
    pub alpha2: f64,
    pub s_scale: f64,
    pub width: f64,
    pub b0: [f64; 3],
    pub psi0: f64,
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
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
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
                return Err((name, format!("must be a finite value > 0, got {v}")));
            }
        }
        if !(self.friction_compensation.is_finite() && self.friction_compensation >= 0.0) {
            return Err(("friction_compensation", format!("must be >= 0 N, got {}", self.friction_compensation)));
        }
        if !(self.angle_limit > 0.0 && self.angle_limit < std::f64::consts::FRAC_PI_2) {
            return Err(("angle_limit", format!("must lie in (0, pi/2) rad, got {}", self.angle_limit)));
        }
        Ok(())
    }
}

/// Why the force is what it is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// The law was applied as it is.
    Ok = 0,
    /// The law asked for more than `force_max`; the force is clipped.
    Saturated = 1,
    /// The pendulum is beyond `angle_limit` (near +/-90 deg the law is undefined) or the inputs
    /// are not finite: force 0, adaptation frozen.
    OutOfRange = 2,
}

/// One evaluation of the law at a measured state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Command {
    /// Force on the cart after saturation [N].
    pub force: f64,
    /// Force the law asked for before saturation [N] (0 when out of range).
    pub force_unsaturated: f64,
    /// Virtual input `v` [m/s2].
    pub v: f64,
    /// Sliding variable `s`.
    pub s: f64,
    /// Fuzzy firing strengths `w` (AFSMC; zero for SMC).
    pub w: [f64; 3],
    /// Sign of `g_z` (-1 near the upright).
    pub sign_gz: f64,
    pub status: Status,
}

/// Adaptive state of the AFSMC (unused by SMC).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Adaptation {
    pub b_hat: [f64; 3],
    pub psi_hat: f64,
}

/// The controller: configuration plus adaptive state.
#[derive(Clone, Debug, PartialEq)]
pub struct Controller {
    pub config: ControllerConfig,
    pub adaptation: Adaptation,
}

const CENTRES: [f64; 3] = [-1.0, 0.0, 1.0];

/// Smooth sign of eq. 25.
#[inline]
pub fn smooth_sign(s: f64, gamma: f64) -> f64 {
    s / (s * s + gamma).sqrt()
}

/// Normalised firing strengths of the three Gaussian sets (eq. 32, 34) on `s / s_scale`.
#[inline]
pub fn firing_strengths(s: f64, s_scale: f64, width: f64) -> [f64; 3] {
    let sn = s / s_scale;
    // Subtract the largest exponent before exp() so that a large |s| cannot underflow all three.
    let e = CENTRES.map(|c| -((sn - c) / width).powi(2));
    let top = e[0].max(e[1]).max(e[2]);
    let mu = e.map(|x| (x - top).exp());
    let sum = mu[0] + mu[1] + mu[2];
    mu.map(|m| m / sum)
}

impl Controller {
    pub fn new(config: ControllerConfig) -> Controller {
        Controller { config, adaptation: Adaptation { b_hat: config.afsmc.b0, psi_hat: config.afsmc.psi0 } }
    }

    fn lambda(&self) -> f64 {
        match self.config.algorithm {
            Algorithm::Smc => self.config.smc.lambda,
            Algorithm::Afsmc => self.config.afsmc.lambda,
        }
    }

    /// Sliding variable of eq. 22 at a state `[x, x_dot, theta, theta_dot]`.
    pub fn sliding_variable(&self, lie: &LieTerms) -> f64 {
        let l = self.lambda();
        lie.y3 + 3.0 * l * lie.y2 + 3.0 * l * l * lie.y1 + l * l * l * lie.y
    }

    /// Evaluate the law at the measured state (no side effects).
    pub fn evaluate(&self, state: [f64; 4]) -> Command {
        let c = &self.config;
        let out_of_range = Command {
            force: 0.0,
            force_unsaturated: 0.0,
            v: 0.0,
            s: 0.0,
            w: [0.0; 3],
            sign_gz: 0.0,
            status: Status::OutOfRange,
        };
        if !state.iter().all(|v| v.is_finite()) || state[2].abs() >= c.angle_limit {
            return out_of_range;
        }
        let lie = lie_terms(&c.model, state);
        let s = self.sliding_variable(&lie);
        let l = self.lambda();
        let sgn = smooth_sign(s, c.gamma);
        let sign_gz = if lie.g_z < 0.0 { -1.0 } else { 1.0 };
        let (v, w) = match c.algorithm {
            Algorithm::Smc => {
                let v_eq = -(lie.f_z + 3.0 * l * lie.y3 + 3.0 * l * l * lie.y2 + l * l * l * lie.y1) / lie.g_z;
                (v_eq + c.smc.q * sgn, [0.0; 3])
            }
            Algorithm::Afsmc => {
                let w = firing_strengths(s, c.afsmc.s_scale, c.afsmc.width);
                let b = &self.adaptation.b_hat;
                let v_fuz = b[0] * w[0] + b[1] * w[1] + b[2] * w[2];
                (v_fuz + self.adaptation.psi_hat * sgn * sign_gz, w)
            }
        };
        let m = &c.model;
        let (sin, cos) = state[2].sin_cos();
        let compensation = c.friction_compensation * smooth_sign(state[1], c.friction_compensation_velocity.powi(2));
        let force = (m.cart_mass + m.pendulum_mass * sin * sin) * v + m.pendulum_mass * m.gravity * cos * sin
            - m.pendulum_mass * m.pendulum_length * state[3] * state[3] * sin
            + compensation;
        if !force.is_finite() {
            return out_of_range;
        }
        // Not `clamp`, which panics when -force_max > force_max: an unchecked configuration
        // (validate() refuses force_max <= 0) must not bring the host down.
        let clipped = force.max(-c.force_max).min(c.force_max);
        Command {
            force: clipped,
            force_unsaturated: force,
            v,
            s,
            w,
            sign_gz,
            status: if clipped != force { Status::Saturated } else { Status::Ok },
        }
    }

    /// Advance the adaptation laws (eq. 46, 48) over `h` seconds with the command held, as the
    /// inputs are held over a communication step. Frozen when the law is out of range.
    pub fn adapt(&mut self, cmd: &Command, h: f64) {
        if self.config.algorithm != Algorithm::Afsmc || cmd.status == Status::OutOfRange {
            return;
        }
        let a = &self.config.afsmc;
        for (b, w) in self.adaptation.b_hat.iter_mut().zip(cmd.w) {
            *b += h * a.alpha1 * cmd.s * w;
        }
        self.adaptation.psi_hat += h * a.alpha2 * cmd.s.abs() * cmd.sign_gz;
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
        assert!(negative_limit.config.validate().is_err());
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
}
