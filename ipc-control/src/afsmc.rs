//! Direct adaptive fuzzy SMC (section 4): `v = B^T w(s) + Psi sgn(s) sign(g_z)` with
//! `B' = alpha1 s w` (eq. 46) and `Psi' = alpha2 |s| sign(g_z)` (eq. 48); `w` are the normalised
//! firing strengths of three Gaussian sets on the normalised sliding variable.

use crate::law::{command_for_virtual_input, in_range, sliding_terms, Command, ControlLaw, SlidingTerms, Status};
use crate::ControllerConfig;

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

/// Adaptive state of the AFSMC.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Adaptation {
    pub b_hat: [f64; 3],
    pub psi_hat: f64,
}

impl Adaptation {
    /// The initial estimates `B(0)`, `Psi(0)` of the gains.
    pub fn initial(gains: &AfsmcGains) -> Adaptation {
        Adaptation { b_hat: gains.b0, psi_hat: gains.psi0 }
    }
}

const CENTRES: [f64; 3] = [-1.0, 0.0, 1.0];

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

/// The AFSMC virtual input `B^T w(s) + Psi sgn(s) sign(g_z)` and the firing strengths `w`.
#[inline]
pub fn virtual_input(config: &ControllerConfig, adaptation: &Adaptation, t: &SlidingTerms) -> (f64, [f64; 3]) {
    let w = firing_strengths(t.s, config.afsmc.s_scale, config.afsmc.width);
    let b = &adaptation.b_hat;
    let v_fuz = b[0] * w[0] + b[1] * w[1] + b[2] * w[2];
    (v_fuz + adaptation.psi_hat * t.sgn * t.sign_gz, w)
}

/// The AFSMC command at `state` with the gains `config.afsmc` and the estimates `adaptation`.
#[inline]
pub fn evaluate(config: &ControllerConfig, adaptation: &Adaptation, state: [f64; 4]) -> Command {
    if !in_range(config, state) {
        return Command::OUT_OF_RANGE;
    }
    let t = sliding_terms(config, config.afsmc.lambda, state);
    let (v, w) = virtual_input(config, adaptation, &t);
    command_for_virtual_input(config, state, v, t.s, w, t.sign_gz)
}

/// Advance the adaptation laws (eq. 46, 48) over `h` seconds with `cmd` held. Frozen when the
/// law is out of range.
#[inline]
pub fn adapt(gains: &AfsmcGains, adaptation: &mut Adaptation, cmd: &Command, h: f64) {
    if cmd.status == Status::OutOfRange {
        return;
    }
    for (b, w) in adaptation.b_hat.iter_mut().zip(cmd.w) {
        *b += h * gains.alpha1 * cmd.s * w;
    }
    adaptation.psi_hat += h * gains.alpha2 * cmd.s.abs() * cmd.sign_gz;
}

/// The AFSMC law with its estimates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Afsmc {
    pub config: ControllerConfig,
    pub adaptation: Adaptation,
}

impl Afsmc {
    pub fn new(config: ControllerConfig) -> Afsmc {
        Afsmc { config, adaptation: Adaptation::initial(&config.afsmc) }
    }
}

impl ControlLaw for Afsmc {
    fn evaluate(&self, state: [f64; 4]) -> Command {
        evaluate(&self.config, &self.adaptation, state)
    }
    fn advance(&mut self, cmd: &Command, h: f64) {
        adapt(&self.config.afsmc, &mut self.adaptation, cmd, h);
    }
    fn reset(&mut self) {
        self.adaptation = Adaptation::initial(&self.config.afsmc);
    }
    fn adaptation(&self) -> Option<&Adaptation> {
        Some(&self.adaptation)
    }
    fn adaptation_mut(&mut self) -> Option<&mut Adaptation> {
        Some(&mut self.adaptation)
    }
}
