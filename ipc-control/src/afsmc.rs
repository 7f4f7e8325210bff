//! Direct adaptive fuzzy SMC (section 4): `v = B^T w(s) + Psi sgn(s) sign(g_z)` with
//! `B' = alpha1 s w` (eq. 46) and `Psi' = alpha2 |s| sign(g_z)` (eq. 48); `w` are the normalised
//! firing strengths of three Gaussian sets on the normalised sliding variable.

use crate::law::{command_for_virtual_input, in_range, sliding_terms, Command, ControlLaw, SlidingTerms, Status};
use crate::{AlgorithmInfo, ControllerConfig, Gain, StateValue};

/// AFSMC as the controller FMU offers it: its estimates are its state.
pub const ALGORITHM: AlgorithmInfo = AlgorithmInfo {
    name: "AFSMC",
    value: 2,
    description: "Direct adaptive fuzzy sliding mode control (eq. 41-49)",
    gains: &GAINS,
    state: &STATE,
    build,
};

/// The gains, in the order [`build`] takes them (paper: lambda = 4, alpha1 = 2, alpha2 = 4,
/// B(0) = [-1, 0, 1], Psi(0) = -0.1; `s_scale` and `width` are this project's choice for what
/// the paper leaves open). The initial estimates may have any value.
pub const GAINS: [Gain; 9] = [
    Gain { name: "afsmc_lambda", unit: "1/s", paper: 4.0, positive: true },
    Gain { name: "afsmc_alpha1", unit: "1", paper: 2.0, positive: true },
    Gain { name: "afsmc_alpha2", unit: "1", paper: 4.0, positive: true },
    Gain { name: "afsmc_s_scale", unit: "m/s3", paper: 10.0, positive: true },
    Gain { name: "afsmc_width", unit: "1", paper: 1.0, positive: true },
    Gain { name: "afsmc_B0_1", unit: "m/s2", paper: -1.0, positive: false },
    Gain { name: "afsmc_B0_2", unit: "m/s2", paper: 0.0, positive: false },
    Gain { name: "afsmc_B0_3", unit: "m/s2", paper: 1.0, positive: false },
    Gain { name: "afsmc_Psi0", unit: "m/s2", paper: -0.1, positive: false },
];

/// The estimates, in the order of [`Adaptation`]'s values.
pub const STATE: [StateValue; 4] = [
    StateValue { name: "B_hat_1", unit: "m/s2" },
    StateValue { name: "B_hat_2", unit: "m/s2" },
    StateValue { name: "B_hat_3", unit: "m/s2" },
    StateValue { name: "Psi_hat", unit: "m/s2" },
];

/// AFSMC design parameters. `s_scale` divides `s` before the fuzzy sets (centres -1, 0, 1),
/// `width` is their Gaussian width.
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

/// The adaptive estimates `B_hat_1..3`, `Psi_hat`, in the order of [`STATE`] (kept as one
/// array so that the law can hand them out as its state without copying).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Adaptation(pub [f64; 4]);

impl Adaptation {
    /// The initial estimates `B(0)`, `Psi(0)` of the gains.
    pub fn initial(gains: &AfsmcGains) -> Adaptation {
        let [b1, b2, b3] = gains.b0;
        Adaptation([b1, b2, b3, gains.psi0])
    }
    /// The fuzzy singletons `B_hat` (eq. 46).
    pub fn b_hat(&self) -> [f64; 3] {
        [self.0[0], self.0[1], self.0[2]]
    }
    /// The uncertainty bound `Psi_hat` (eq. 48).
    pub fn psi_hat(&self) -> f64 {
        self.0[3]
    }
}

/// The law from its gains in [`GAINS`] order; `None` for another number of values.
fn build(gains: &[f64]) -> Option<Box<dyn ControlLaw>> {
    let &[lambda, alpha1, alpha2, s_scale, width, b1, b2, b3, psi0] = gains else { return None };
    Some(Box::new(Afsmc::new(AfsmcGains { lambda, alpha1, alpha2, s_scale, width, b0: [b1, b2, b3], psi0 })))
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
pub fn virtual_input(gains: &AfsmcGains, adaptation: &Adaptation, t: &SlidingTerms) -> (f64, [f64; 3]) {
    let w = firing_strengths(t.s, gains.s_scale, gains.width);
    let b = adaptation.b_hat();
    let v_fuz = b[0] * w[0] + b[1] * w[1] + b[2] * w[2];
    (v_fuz + adaptation.psi_hat() * t.sgn * t.sign_gz, w)
}

/// Advance the adaptation laws (eq. 46, 48) over `h` seconds with `cmd` held. Frozen when the
/// law is out of range.
#[inline]
pub fn adapt(gains: &AfsmcGains, adaptation: &mut Adaptation, cmd: &Command, h: f64) {
    if cmd.status == Status::OutOfRange {
        return;
    }
    for (b, w) in adaptation.0[..3].iter_mut().zip(cmd.w) {
        *b += h * gains.alpha1 * cmd.s * w;
    }
    adaptation.0[3] += h * gains.alpha2 * cmd.s.abs() * cmd.sign_gz;
}

/// The AFSMC law with its estimates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Afsmc {
    pub gains: AfsmcGains,
    pub adaptation: Adaptation,
}

impl Afsmc {
    /// The law with its estimates at their initial values.
    pub fn new(gains: AfsmcGains) -> Afsmc {
        Afsmc { gains, adaptation: Adaptation::initial(&gains) }
    }
}

impl ControlLaw for Afsmc {
    #[inline]
    fn evaluate(&self, config: &ControllerConfig, state: [f64; 4]) -> Command {
        if !in_range(config, state) {
            return Command::OUT_OF_RANGE;
        }
        let t = sliding_terms(config, self.gains.lambda, state);
        let (v, w) = virtual_input(&self.gains, &self.adaptation, &t);
        command_for_virtual_input(config, state, v, t.s, w, t.sign_gz)
    }
    fn advance(&mut self, cmd: &Command, h: f64) {
        adapt(&self.gains, &mut self.adaptation, cmd, h);
    }
    fn reset(&mut self) {
        self.adaptation = Adaptation::initial(&self.gains);
    }
    fn state(&self) -> &[f64] {
        &self.adaptation.0
    }
    fn state_mut(&mut self) -> &mut [f64] {
        &mut self.adaptation.0
    }
    fn boxed_clone(&self) -> Box<dyn ControlLaw> {
        Box::new(*self)
    }
}
