//! SMC (eq. 24): `v = -(f_z + 3 lambda y''' + 3 lambda^2 y'' + lambda^3 y')/g_z + Q sgn(s)`.

pub use crate::law::sliding_variable;
use crate::law::{command_for_virtual_input, in_range, sliding_terms, Command, ControlLaw, SlidingTerms};
use crate::ControllerConfig;

/// SMC design parameters (paper: lambda = 6, Q = 8).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SmcGains {
    pub lambda: f64,
    pub q: f64,
}

/// The SMC virtual input of eq. 24 (no fuzzy part: `w = 0`).
#[inline]
pub fn virtual_input(config: &ControllerConfig, t: &SlidingTerms) -> (f64, [f64; 3]) {
    let (lie, l) = (&t.lie, config.smc.lambda);
    let v_eq = -(lie.f_z + 3.0 * l * lie.y3 + 3.0 * l * l * lie.y2 + l * l * l * lie.y1) / lie.g_z;
    (v_eq + config.smc.q * t.sgn, [0.0; 3])
}

/// The SMC command at `state` with the gains `config.smc`.
#[inline]
pub fn evaluate(config: &ControllerConfig, state: [f64; 4]) -> Command {
    if !in_range(config, state) {
        return Command::OUT_OF_RANGE;
    }
    let t = sliding_terms(config, config.smc.lambda, state);
    let (v, w) = virtual_input(config, &t);
    command_for_virtual_input(config, state, v, t.s, w, t.sign_gz)
}

/// The SMC law: no state of its own.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Smc {
    pub config: ControllerConfig,
}

impl Smc {
    pub fn new(config: ControllerConfig) -> Smc {
        Smc { config }
    }
}

impl ControlLaw for Smc {
    fn evaluate(&self, state: [f64; 4]) -> Command {
        evaluate(&self.config, state)
    }
}
