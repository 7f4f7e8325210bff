//! What every control law gives and what the sliding-mode laws of the paper share.
//!
//! A law maps a measured state `[x, x_dot, theta, theta_dot]` to a [`Command`] without side
//! effects ([`ControlLaw::evaluate`]) and, over a communication step with the command held,
//! advances whatever state it carries ([`ControlLaw::advance`], saved and restored through
//! [`ControlLaw::state`]). The angle limit, the force
//! limit and the mapping of the virtual input `v` to the force (eq. 28/49) are shared by the
//! laws built on the flat-like output; [`command_for_virtual_input`] does that part.

use crate::lie::{lie_terms, LieTerms};
use crate::ControllerConfig;

/// Why the force is what it is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// The law was applied as it is.
    Ok = 0,
    /// The law asked for more than `force_max`; the force is clipped (to 0 for a `force_max`
    /// that is not a number >= 0).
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

impl Command {
    /// No force, nothing to adapt: the law is not evaluated.
    pub const OUT_OF_RANGE: Command = Command {
        force: 0.0,
        force_unsaturated: 0.0,
        v: 0.0,
        s: 0.0,
        w: [0.0; 3],
        sign_gz: 0.0,
        status: Status::OutOfRange,
    };
}

/// A control law of the cart-pendulum: its gains, its own state (if any) and how it advances.
/// The settings every law shares (the model it believes in, the limits) come with each call.
pub trait ControlLaw: Send + std::fmt::Debug {
    /// The command at the measured state `[x, x_dot, theta, theta_dot]` (no side effects).
    fn evaluate(&self, config: &ControllerConfig, state: [f64; 4]) -> Command;

    /// Advance the law's own state over `h` seconds with `cmd` held (as the inputs are held
    /// over a communication step). Laws without state do nothing.
    fn advance(&mut self, _cmd: &Command, _h: f64) {}

    /// Back to the state the gains start it from.
    fn reset(&mut self) {}

    /// The law's own state, in the order of its row's [`crate::AlgorithmInfo::state`] (empty for
    /// a law without). This is what a saved controller state holds of the law.
    fn state(&self) -> &[f64] {
        &[]
    }

    /// The same values, to restore a saved state.
    fn state_mut(&mut self) -> &mut [f64] {
        &mut []
    }

    /// A copy behind a new box (a controller is copied whole for an FMU state).
    fn boxed_clone(&self) -> Box<dyn ControlLaw>;
}

/// Smooth sign of eq. 25.
#[inline]
pub fn smooth_sign(s: f64, gamma: f64) -> f64 {
    s / (s * s + gamma).sqrt()
}

/// Whether the law may be evaluated at `state`: finite inputs, `|theta| < angle_limit`.
#[inline]
pub fn in_range(config: &ControllerConfig, state: [f64; 4]) -> bool {
    // "Not beyond" rather than "within", so that a NaN limit lets the law run, as it always has.
    let beyond = state[2].abs() >= config.angle_limit;
    state.iter().all(|v| v.is_finite()) && !beyond
}

/// What the laws on the sliding variable of eq. 22 have in common at a state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlidingTerms {
    pub lie: LieTerms,
    /// Sliding variable `s = (d/dt + lambda)^3 y`.
    pub s: f64,
    /// Smooth sign of `s` (eq. 25).
    pub sgn: f64,
    /// Sign of `g_z` (-1 near the upright).
    pub sign_gz: f64,
}

/// The sliding variable of eq. 22 for the lie terms of a state.
#[inline]
pub fn sliding_variable(lambda: f64, lie: &LieTerms) -> f64 {
    let l = lambda;
    lie.y3 + 3.0 * l * lie.y2 + 3.0 * l * l * lie.y1 + l * l * l * lie.y
}

/// The sliding variable and what follows from it at `state`, for the pole `lambda`.
#[inline]
pub fn sliding_terms(config: &ControllerConfig, lambda: f64, state: [f64; 4]) -> SlidingTerms {
    let lie = lie_terms(&config.model, state);
    let s = sliding_variable(lambda, &lie);
    let sgn = smooth_sign(s, config.gamma);
    let sign_gz = if lie.g_z < 0.0 { -1.0 } else { 1.0 };
    SlidingTerms { lie, s, sgn, sign_gz }
}

/// The force for the virtual input `v` (eq. 28/49 with the friction compensation), saturated
/// to `force_max`, as a command carrying the law's internals `s`, `w`, `sign_gz`.
#[inline]
pub fn command_for_virtual_input(
    config: &ControllerConfig,
    state: [f64; 4],
    v: f64,
    s: f64,
    w: [f64; 3],
    sign_gz: f64,
) -> Command {
    let c = config;
    let m = &c.model;
    let (sin, cos) = state[2].sin_cos();
    let compensation = c.friction_compensation * smooth_sign(state[1], c.friction_compensation_velocity.powi(2));
    let force = (m.cart_mass + m.pendulum_mass * sin * sin) * v + m.pendulum_mass * m.gravity * cos * sin
        - m.pendulum_mass * m.pendulum_length * state[3] * state[3] * sin
        + compensation;
    if !force.is_finite() {
        return Command::OUT_OF_RANGE;
    }
    // A limit that is not a number >= 0 (a configuration `check` refuses) counts as 0: no
    // force, rather than a panic (`f64::clamp`) or a force of the wrong sign.
    let limit = c.force_max.max(0.0);
    let clipped = if force > limit {
        limit
    } else if force < -limit {
        -limit
    } else {
        force
    };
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
