//! SMC (eq. 24): `v = -(f_z + 3 lambda y''' + 3 lambda^2 y'' + lambda^3 y')/g_z + Q sgn(s)`.

pub use crate::law::sliding_variable;
use crate::law::{command_for_virtual_input, in_range, sliding_terms, Command, ControlLaw, SlidingTerms};
use crate::{AlgorithmInfo, ControllerConfig, Gain};

/// SMC as the controller FMU offers it: no state of its own.
pub const ALGORITHM: AlgorithmInfo = AlgorithmInfo {
    name: "SMC",
    value: 1,
    description: "Sliding mode control with approximate feedback linearisation (eq. 24, 28)",
    gains: &GAINS,
    state: &[],
    build,
};

/// The gains, in the order [`build`] takes them (paper: lambda = 6, Q = 8).
pub const GAINS: [Gain; 2] = [
    Gain { name: "smc_lambda", unit: "1/s", paper: 6.0, positive: true },
    Gain { name: "smc_Q", unit: "m/s2", paper: 8.0, positive: true },
];

/// SMC design parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SmcGains {
    /// Sliding-surface pole of eq. 22 [1/s].
    pub lambda: f64,
    /// Switching gain of eq. 24, in cart acceleration [m/s2].
    pub q: f64,
}

/// The law from its gains in [`GAINS`] order; `None` for another number of values.
fn build(gains: &[f64]) -> Option<Box<dyn ControlLaw>> {
    let &[lambda, q] = gains else { return None };
    Some(Box::new(Smc { gains: SmcGains { lambda, q } }))
}

/// The SMC virtual input of eq. 24 (no fuzzy part: `w = 0`).
#[inline]
pub fn virtual_input(gains: &SmcGains, t: &SlidingTerms) -> (f64, [f64; 3]) {
    let (lie, l) = (&t.lie, gains.lambda);
    let v_eq = -(lie.f_z + 3.0 * l * lie.y3 + 3.0 * l * l * lie.y2 + l * l * l * lie.y1) / lie.g_z;
    (v_eq + gains.q * t.sgn, [0.0; 3])
}

/// The SMC law.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Smc {
    pub gains: SmcGains,
}

impl ControlLaw for Smc {
    #[inline]
    fn evaluate(&self, config: &ControllerConfig, state: [f64; 4]) -> Command {
        if !in_range(config, state) {
            return Command::OUT_OF_RANGE;
        }
        let t = sliding_terms(config, self.gains.lambda, state);
        let (v, w) = virtual_input(&self.gains, &t);
        command_for_virtual_input(config, state, v, t.s, w, t.sign_gz)
    }

    fn boxed_clone(&self) -> Box<dyn ControlLaw> {
        Box::new(*self)
    }
}
