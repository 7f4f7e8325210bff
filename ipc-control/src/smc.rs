//! SMC (eq. 24): `v = -(f_z + 3 lambda y''' + 3 lambda^2 y'' + lambda^3 y')/g_z + Q sgn(s)`.

use crate::law::{command_for_virtual_input, in_range, smooth_sign, Command, ControlLaw};
use crate::lie::{lie_terms, LieTerms};
use crate::ControllerConfig;

/// SMC design parameters (paper: lambda = 6, Q = 8).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SmcGains {
    pub lambda: f64,
    pub q: f64,
}

/// Sliding variable of eq. 22, `s = (d/dt + lambda)^3 y`.
#[inline]
pub fn sliding_variable(lambda: f64, lie: &LieTerms) -> f64 {
    let l = lambda;
    lie.y3 + 3.0 * l * lie.y2 + 3.0 * l * l * lie.y1 + l * l * l * lie.y
}

/// The SMC command at `state` with the gains `config.smc`.
#[inline]
pub fn evaluate(config: &ControllerConfig, state: [f64; 4]) -> Command {
    if !in_range(config, state) {
        return Command::OUT_OF_RANGE;
    }
    let c = config;
    let lie = lie_terms(&c.model, state);
    let l = c.smc.lambda;
    let s = sliding_variable(l, &lie);
    let sgn = smooth_sign(s, c.gamma);
    let sign_gz = if lie.g_z < 0.0 { -1.0 } else { 1.0 };
    let v_eq = -(lie.f_z + 3.0 * l * lie.y3 + 3.0 * l * l * lie.y2 + l * l * l * lie.y1) / lie.g_z;
    command_for_virtual_input(c, state, v_eq + c.smc.q * sgn, s, [0.0; 3], sign_gz)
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
