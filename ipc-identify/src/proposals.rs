//! Proposals from the residual: the generalised forces (cart force [N], pivot torque [N.m])
//! that the measured motion needs beyond what the current model applies, regressed on a library
//! of physically named terms by sequentially thresholded least squares; each surviving term
//! names the catalogue effect that produces it. The proposals only order and join the
//! candidates: every proposed effect is then confirmed (or not) by the full multiple-shooting fit
//! and the held-out test of the loop.
//!
//! Implied forces: inside each window the measured minus the simulated motion (the current model
//! from the window's refined start state, driven by the logged force) is fitted by local
//! quadratics; their curvatures are the accelerations the model lacks, and the current model's
//! mass matrix turns them into generalised forces (the fast changes of the drive act on both
//! and cancel).

use crate::model::{Effect, ModelConfig, ParamSpec};
use crate::shooting::{local_fit, Experiment};
use nalgebra::{DMatrix, DVector};

/// One instant where the motion is estimated.
#[derive(Clone, Copy, Debug)]
pub struct Instant {
    /// Index of the window it lies in.
    pub window: usize,
    pub x: f64,
    pub x_dot: f64,
    pub x_ddot: f64,
    pub theta: f64,
    pub theta_dot: f64,
    pub theta_ddot: f64,
    /// Force the current drive model delivers for the logged commands [N], averaged as the
    /// accelerations are.
    pub drive: f64,
    /// Rate of change of that force [N/s], averaged the same way: a drive lag `tau` leaves
    /// the missing force `-tau dF/dt` to first order (`F_applied ~ F_cmd - tau dF_cmd/dt`).
    pub drive_rate: f64,
    /// Missing horizontal force on the cart [N] (0 for a fixed cart).
    pub force: f64,
    /// Missing torque about the pivot [N.m].
    pub torque: f64,
}

/// The implied missing forces over a record, with the model they were computed for.
#[derive(Clone, Debug)]
pub struct Implied {
    pub instants: Vec<Instant>,
    pub cart_moves: bool,
}

/// Missing generalised forces at instants spaced one fit span apart inside every window of
/// `which`. `None` if a window cannot be simulated or fewer than 12 instants result.
pub fn implied_forces(exp: &Experiment, cfg: &ModelConfig, which: &[usize]) -> Option<Implied> {
    let d = &exp.data;
    let n = d.time.len();
    let dt = (d.time[n - 1] - d.time[0]) / (n - 1) as f64;
    // 25 ms each side: long enough to see an acceleration through the noise.
    let k = ((0.025 / dt).round() as usize).clamp(3, 50);
    let p = &cfg.plant;
    let cart_moves = !exp.cart_fixed && d.x.as_ref().is_some_and(|x| x.iter().any(|v| (v - x[0]).abs() > 1e-9));
    let per = if d.x.is_some() { 2 } else { 1 };
    let mut instants = Vec::new();
    for &wi in which {
        // Every sample of the window, simulated from its start state refined for this model
        // (the windows' own residual samples are too sparse for local fits at long horizons).
        let w = &{
            let own = &exp.windows[wi];
            let u = exp.refined_offsets(cfg, own)?;
            let dense = crate::shooting::Window { samples: (own.start + 1..=own.end).collect(), ..own.clone() };
            (dense, u)
        };
        let (w, u) = (&w.0, &w.1);
        let mut r = Vec::new();
        exp.simulate_offsets(cfg, w, u, &mut r)?;
        let times: Vec<f64> = w.samples.iter().map(|&i| d.time[i]).collect();
        // measured - simulated, physical units
        let gap_theta: Vec<f64> = (0..w.samples.len()).map(|j| -r[j * per] * exp.theta_scale).collect();
        let gap_x: Vec<f64> =
            if per == 2 { (0..w.samples.len()).map(|j| -r[2 * j + 1] * exp.x_scale).collect() } else { vec![] };
        let (pos, vel) = integrated_drive(d, cfg, w.start, w.end);
        let integrated: Vec<f64> = w.samples.iter().map(|&i| pos[i - w.start]).collect();
        let integrated_once: Vec<f64> = w.samples.iter().map(|&i| vel[i - w.start]).collect();
        let th_meas: Vec<f64> = w.samples.iter().map(|&i| d.theta[i]).collect();
        let x_meas: Vec<f64> = match &d.x {
            Some(x) => w.samples.iter().map(|&i| x[i]).collect(),
            None => vec![],
        };
        let stride = w.samples.get(1).map_or(1, |b| b - w.samples[0]).max(1);
        let kr = (k / stride).max(3);
        let mut j = kr;
        while j + kr < w.samples.len() {
            let fit = |y: &[f64], s: f64| local_fit(&times, y, j, kr, s);
            let th = fit(&th_meas, exp.theta_scale);
            let theta = th.value - cfg.theta_offset;
            let d_theta_ddot = fit(&gap_theta, exp.theta_scale).curvature;
            // Accelerations of the simulation (measured minus gap), not of the samples: the
            // samples' curvature shares its noise with the gap's, and would correlate with it.
            let (x, x_dot, x_ddot, d_x_ddot) = if per == 2 {
                let fx = fit(&x_meas, exp.x_scale);
                let d = if cart_moves { fit(&gap_x, exp.x_scale).curvature } else { 0.0 };
                (fx.value, fx.slope, fx.curvature - d, d)
            } else {
                (0.0, 0.0, 0.0, 0.0)
            };
            // Mass matrix of the current model: [[M + m, m l cos], [m l cos, m l^2]].
            let (m, l) = (p.pendulum_mass, p.pendulum_length);
            let ml_cos = m * l * theta.cos();
            let inertia = m * l * l + crate::model::pendulum_inertia(cfg);
            let (force, torque) = if cart_moves {
                ((p.cart_mass + m) * d_x_ddot + ml_cos * d_theta_ddot, ml_cos * d_x_ddot + inertia * d_theta_ddot)
            } else {
                (0.0, inertia * d_theta_ddot)
            };
            instants.push(Instant {
                window: wi,
                x,
                x_dot,
                x_ddot,
                theta,
                theta_dot: th.slope,
                theta_ddot: th.curvature - d_theta_ddot,
                drive: fit(&integrated, 1.0).curvature,
                drive_rate: fit(&integrated_once, 1.0).curvature,
                force,
                torque,
            });
            j += 2 * kr + 1;
        }
    }
    (instants.len() >= 12).then_some(Implied { instants, cart_moves })
}

/// The current model's drive force for the logged commands (zero-order hold) over the samples
/// `start..=end`, integrated twice and once from 0 at `start`, indexed from `start`. Under the
/// local fit of the missing accelerations the curvature of the first is the drive force and that
/// of the second its rate of change, both averaged as the missing acceleration is.
fn integrated_drive(d: &crate::data::Dataset, cfg: &ModelConfig, start: usize, end: usize) -> (Vec<f64>, Vec<f64>) {
    let (mut pos, mut vel) = (vec![0.0; end - start + 1], vec![0.0; end - start + 1]);
    for i in start..end {
        let f = d.force.as_ref().map_or(0.0, |f| cfg.actuator.force(f[i]));
        let h = d.time[i + 1] - d.time[i];
        let v = vel[i - start];
        pos[i + 1 - start] = pos[i - start] + v * h + 0.5 * f * h * h;
        vel[i + 1 - start] = v + f * h;
    }
    (pos, vel)
}

/// A term of the library: a physically named function of the measured motion, and the
/// catalogue effect that produces such a generalised force.
pub struct Term {
    pub name: &'static str,
    /// The channel: false = cart force, true = pivot torque.
    pub torque: bool,
    pub value: fn(&Instant) -> f64,
    pub effect: &'static str,
}

/// Speed scale [m/s] of the Stribeck-like library term (a friction that falls off with speed).
const STRIBECK_SPEED: f64 = 0.02;
/// Spatial frequency [rad/m] of the position-dependent friction terms (the paper's curve).
const RAIL_K: f64 = 32.34;

fn sgn(v: f64) -> f64 {
    if v == 0.0 {
        0.0
    } else {
        v.signum()
    }
}

/// The library. Terms of the same effect are proposed together (the effect's full parameter set
/// is fitted).
pub const LIBRARY: &[Term] = &[
    Term { name: "constant cart force", torque: false, value: |_| 1.0, effect: "cart_constant_force" },
    Term { name: "cart position x", torque: false, value: |s| s.x, effect: "cart_spring" },
    Term { name: "cart velocity", torque: false, value: |s| s.x_dot, effect: "cart_viscous_friction" },
    Term { name: "sign of the cart velocity", torque: false, value: |s| sgn(s.x_dot), effect: "cart_coulomb_friction" },
    Term { name: "|v| v (cart)", torque: false, value: |s| s.x_dot.abs() * s.x_dot, effect: "cart_quadratic_drag" },
    Term {
        name: "sign(v) exp(-(v/0.02 m/s)^2) (static above kinetic friction)",
        torque: false,
        value: |s| sgn(s.x_dot) * (-(s.x_dot / STRIBECK_SPEED).powi(2)).exp(),
        effect: "cart_stribeck_friction",
    },
    Term {
        name: "sign(v) cos(k x) (friction along the rail)",
        torque: false,
        value: |s| sgn(s.x_dot) * (RAIL_K * s.x).cos(),
        effect: "cart_position_friction",
    },
    Term {
        name: "sign(v) sin(k x) (friction along the rail)",
        torque: false,
        value: |s| sgn(s.x_dot) * (RAIL_K * s.x).sin(),
        effect: "cart_position_friction",
    },
    Term { name: "drive force", torque: false, value: |s| s.drive, effect: "actuator_gain" },
    Term {
        name: "rate of the drive force dF/dt (drive lag)",
        torque: false,
        value: |s| s.drive_rate,
        effect: "actuator_time_constant",
    },
    Term { name: "cart acceleration", torque: false, value: |s| s.x_ddot, effect: "cart_mass" },
    Term { name: "angular velocity", torque: true, value: |s| s.theta_dot, effect: "pivot_viscous_damping" },
    Term {
        name: "sign of the angular velocity",
        torque: true,
        value: |s| sgn(s.theta_dot),
        effect: "pivot_coulomb_friction",
    },
    Term {
        name: "|w| w (pendulum air drag)",
        torque: true,
        value: |s| s.theta_dot.abs() * s.theta_dot,
        effect: "pendulum_quadratic_drag",
    },
    Term { name: "sin(theta) (gravity torque)", torque: true, value: |s| s.theta.sin(), effect: "pendulum_length" },
    Term { name: "cos(theta) (angle offset)", torque: true, value: |s| s.theta.cos(), effect: "theta_sensor_offset" },
    Term { name: "angular acceleration", torque: true, value: |s| s.theta_ddot, effect: "pendulum_inertia" },
];

/// One term kept by the sparse regression.
#[derive(Clone, Debug)]
pub struct ProposedTerm {
    pub term: &'static str,
    pub effect: &'static str,
    pub coefficient: f64,
    /// |coefficient| / standard error, the standard error from the effective sample size.
    pub t: f64,
}

/// What the residual proposes.
#[derive(Clone, Debug, Default)]
pub struct Proposals {
    pub terms: Vec<ProposedTerm>,
    /// The proposed catalogue effects, strongest first, without repetition.
    pub effects: Vec<&'static str>,
}

/// Smallest |t| (coefficient over its standard error) a term keeps in the sparse regression.
/// Large because the instants are few hundred and the library spans 17 terms: a term has to
/// stand well out of the estimation noise to be worth a full fit.
pub const T_THRESHOLD: f64 = 4.0;

/// Lag-one autocorrelation of `v` (in the order of the instants).
pub fn lag1(v: &[f64]) -> f64 {
    let n = v.len();
    if n < 3 {
        return 0.0;
    }
    let m = v.iter().sum::<f64>() / n as f64;
    let var: f64 = v.iter().map(|a| (a - m).powi(2)).sum();
    if var <= 0.0 {
        return 0.0;
    }
    (1..n).map(|i| (v[i] - m) * (v[i - 1] - m)).sum::<f64>() / var
}

/// Effective sample size of `n` residuals with lag-one autocorrelation `rho` (AR(1)):
/// `n (1 - rho) / (1 + rho)`, at most `n`.
pub fn effective_n(n: usize, rho: f64) -> f64 {
    let rho = rho.clamp(0.0, 0.95);
    n as f64 * (1.0 - rho) / (1.0 + rho)
}

/// Sequentially thresholded least squares of `y` on the columns of `x` (columns scaled to unit
/// RMS first): fit all, drop the terms with |t| below `threshold`, refit, until nothing
/// changes. Standard errors from the residual variance with the effective sample size of the
/// residual. Returns (column index, coefficient, t) of the kept terms.
pub fn stlsq(x: &DMatrix<f64>, y: &DVector<f64>, threshold: f64) -> Vec<(usize, f64, f64)> {
    let (n, p) = x.shape();
    let scale: Vec<f64> = (0..p).map(|j| (x.column(j).norm_squared() / n as f64).sqrt()).collect();
    let mut active: Vec<usize> = (0..p).filter(|&j| scale[j] > 1e-12).collect();
    for _ in 0..p + 1 {
        if active.is_empty() || n <= active.len() + 2 {
            return Vec::new();
        }
        let xs = DMatrix::from_fn(n, active.len(), |i, k| x[(i, active[k])] / scale[active[k]]);
        let gram = xs.tr_mul(&xs);
        // A near-collinear set: the SVD solve with a tolerance keeps it stable; its standard
        // errors then come out large and the regression drops the redundant terms.
        let Some(inv) = gram.clone().try_inverse() else { return Vec::new() };
        let coef = &inv * xs.tr_mul(y);
        let resid = y - &xs * &coef;
        let n_eff = effective_n(n, lag1(resid.as_slice())).max(active.len() as f64 + 3.0);
        let s2 = resid.norm_squared() / (n as f64 - active.len() as f64);
        // Variance inflated by n / n_eff for correlated residuals.
        let inflate = n as f64 / n_eff;
        let t: Vec<f64> = (0..active.len())
            .map(|k| coef[k].abs() / (s2 * inflate * inv[(k, k)].max(0.0)).sqrt().max(1e-300))
            .collect();
        let keep: Vec<usize> = (0..active.len()).filter(|&k| t[k] >= threshold).collect();
        if keep.len() == active.len() {
            return (0..active.len()).map(|k| (active[k], coef[k] / scale[active[k]], t[k])).collect();
        }
        // Drop the weakest below the threshold only (one at a time: collinear terms share their
        // strength, and dropping all the weak ones at once could drop a real one).
        let weakest = (0..active.len()).min_by(|&a, &b| t[a].total_cmp(&t[b])).unwrap();
        active.remove(weakest);
    }
    Vec::new()
}

/// Regress the implied forces on the library, per channel, and name the effects.
pub fn propose(implied: &Implied, applicable: &[&'static Effect]) -> Proposals {
    let mut out = Proposals::default();
    for torque in [false, true] {
        if !torque && !implied.cart_moves {
            continue;
        }
        let terms: Vec<&Term> = LIBRARY
            .iter()
            .filter(|t| t.torque == torque && applicable.iter().any(|e| e.name == t.effect))
            .filter(|t| {
                torque
                    || implied.instants.iter().any(|s| s.drive != 0.0)
                    || !matches!(t.effect, "actuator_gain" | "actuator_time_constant")
            })
            .collect();
        if terms.is_empty() {
            continue;
        }
        let n = implied.instants.len();
        let x = DMatrix::from_fn(n, terms.len(), |i, j| (terms[j].value)(&implied.instants[i]));
        let y = DVector::from_iterator(n, implied.instants.iter().map(|s| if torque { s.torque } else { s.force }));
        for (j, c, t) in stlsq(&x, &y, T_THRESHOLD) {
            out.terms.push(ProposedTerm { term: terms[j].name, effect: terms[j].effect, coefficient: c, t });
        }
    }
    out.terms.sort_by(|a, b| b.t.total_cmp(&a.t));
    for t in &out.terms {
        if !out.effects.contains(&t.effect) {
            out.effects.push(t.effect);
        }
    }
    out
}

/// What one candidate of a round adds to the model: one effect (of the catalogue, or the
/// episodes' own sensor zeros), or several that the residual proposed together, fitted jointly
/// (effects that are weak alone may only show together). It holds its parts, so a joint
/// candidate is accepted as its catalogue effects without reading its name. Its
/// [`Display`](std::fmt::Display) is the name result.json and the page give it: the parts'
/// names joined by '+' ("cart_viscous_friction+actuator_gain").
#[derive(Clone, Debug)]
pub struct EffectSet {
    parts: Vec<&'static Effect>,
    /// The parts' parameters, each once (two effects may share one: the pendulum's length).
    params: Vec<ParamSpec>,
}

impl EffectSet {
    /// One effect alone.
    pub fn one(effect: &'static Effect) -> EffectSet {
        EffectSet { parts: vec![effect], params: effect.params.to_vec() }
    }

    /// Several effects fitted together, in the order given; `None` when `parts` is empty.
    pub fn joint(parts: &[&'static Effect]) -> Option<EffectSet> {
        if parts.is_empty() {
            return None;
        }
        let mut params: Vec<ParamSpec> = Vec::new();
        for p in parts.iter().flat_map(|e| e.params.iter()) {
            if !params.iter().any(|q| q.name == p.name) {
                params.push(*p);
            }
        }
        Some(EffectSet { parts: parts.to_vec(), params })
    }

    /// The effects it is made of (one, or those of a joint proposal).
    pub fn parts(&self) -> &[&'static Effect] {
        &self.parts
    }

    /// The parameters it fits.
    pub fn params(&self) -> &[ParamSpec] {
        &self.params
    }

    /// The effect, when it is one alone.
    pub fn single(&self) -> Option<&'static Effect> {
        match self.parts[..] {
            [e] => Some(e),
            _ => None,
        }
    }

    /// Whether it is `effect` alone (effects are told apart by their names, which the catalogue
    /// keeps unique).
    pub fn is(&self, effect: &Effect) -> bool {
        self.single().is_some_and(|e| e.name == effect.name)
    }
}

impl PartialEq for EffectSet {
    fn eq(&self, other: &EffectSet) -> bool {
        self.parts.len() == other.parts.len() && self.parts.iter().zip(&other.parts).all(|(a, b)| a.name == b.name)
    }
}

impl std::fmt::Display for EffectSet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // Padded as a whole, so that a column width ({:24}) applies to the joined name.
        f.pad(&self.parts.iter().map(|e| e.name).collect::<Vec<_>>().join("+"))
    }
}

/// Largest number of effects joined into one proposal (each adds its parameters to a fit).
pub const MAX_JOINT: usize = 4;

/// The candidates of one round: the open catalogue effects, those the residual proposes first,
/// and, when it proposes two or more, the first [`MAX_JOINT`] of them together. What was
/// proposed is returned for the report.
pub fn candidates_of_round(
    exp: &Experiment,
    current: &ModelConfig,
    train: &[usize],
    open: &[&'static Effect],
) -> (Vec<EffectSet>, Proposals) {
    let proposed = implied_forces(exp, current, train).map(|i| propose(&i, open)).unwrap_or_default();
    (candidates(&proposed, open), proposed)
}

/// The candidates for what was `proposed`, of the `open` effects: the proposed ones first
/// (strongest first), then the rest, then the proposed ones jointly when there are two or more.
fn candidates(proposed: &Proposals, open: &[&'static Effect]) -> Vec<EffectSet> {
    let first: Vec<&'static Effect> =
        proposed.effects.iter().filter_map(|name| open.iter().copied().find(|e| e.name == *name)).collect();
    let rest = open.iter().copied().filter(|e| !first.iter().any(|t| t.name == e.name));
    let mut tried: Vec<EffectSet> = first.iter().copied().chain(rest).map(EffectSet::one).collect();
    if first.len() >= 2 {
        tried.extend(EffectSet::joint(&first[..first.len().min(MAX_JOINT)]));
    }
    tried
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::CATALOGUE;

    /// y = 3 a - 2 c + noise over five columns: the regression keeps a and c with the right
    /// coefficients and drops the rest.
    #[test]
    fn thresholded_least_squares_keeps_the_true_terms() {
        let n = 400;
        let mut state = 12345u64;
        let mut noise = || {
            // xorshift, mapped to about N(0, 1) by a sum of 12 uniforms
            (0..12)
                .map(|_| {
                    state ^= state << 13;
                    state ^= state >> 7;
                    state ^= state << 17;
                    (state >> 11) as f64 / (1u64 << 53) as f64
                })
                .sum::<f64>()
                - 6.0
        };
        let x = DMatrix::from_fn(n, 5, |i, j| ((i * (j + 3)) as f64 * 0.37).sin() + 0.1 * j as f64);
        let y = DVector::from_fn(n, |i, _| 3.0 * x[(i, 0)] - 2.0 * x[(i, 2)] + 0.1 * noise());
        let kept = stlsq(&x, &y, T_THRESHOLD);
        let idx: Vec<usize> = kept.iter().map(|k| k.0).collect();
        assert_eq!(idx, vec![0, 2], "{kept:?}");
        assert!((kept[0].1 - 3.0).abs() < 0.05 && (kept[1].1 + 2.0).abs() < 0.05, "{kept:?}");
    }

    fn commanded(time: Vec<f64>, force: Vec<f64>) -> crate::data::Dataset {
        let n = time.len();
        crate::data::Dataset {
            time,
            theta: vec![0.0; n],
            x: None,
            force: Some(force),
            x_dot: None,
            theta_dot: None,
            segments: Vec::new(),
        }
    }

    /// The drive-lag regressor: under the local fit, the curvature of the once-integrated
    /// command is its rate of change, for a ramp (the slope) and a step (a bump whose area is
    /// the step), and the twice-integrated one's curvature is the command.
    #[test]
    fn drive_rate_regressor_is_the_rate_of_the_command() {
        let dt = 1e-3;
        let n = 400;
        let time: Vec<f64> = (0..n).map(|i| i as f64 * dt).collect();
        let cfg = ModelConfig::nominal();
        let (k, mid) = (25, 200);
        // A ramp of 40 N/s, held over each sample.
        let ramp = commanded(time.clone(), time.iter().map(|t| 40.0 * t).collect());
        let (pos, vel) = integrated_drive(&ramp, &cfg, 0, n - 1);
        let rate = local_fit(&time, &vel, mid, k, 1.0).curvature;
        assert!((rate - 40.0).abs() < 1e-6, "ramp: rate {rate}");
        let drive = local_fit(&time, &pos, mid, k, 1.0).curvature;
        assert!((drive - 40.0 * time[mid]).abs() < 0.05, "ramp: drive {drive}");
        // A step of 6 N at sample 200: the averaged rate integrates to the step.
        let step = commanded(time.clone(), (0..n).map(|i| if i >= 200 { 6.0 } else { 0.0 }).collect());
        let (_, vel) = integrated_drive(&step, &cfg, 0, n - 1);
        let rates: Vec<f64> = (k..n - k).map(|i| local_fit(&time, &vel, i, k, 1.0).curvature).collect();
        let area: f64 = rates.iter().sum::<f64>() * dt;
        assert!((area - 6.0).abs() < 0.05, "step: area of the rate {area}");
        assert!(rates[..200 - 2 * k - 1].iter().all(|r| r.abs() < 1e-9), "rate before the step");
    }

    /// A missing cart force of `-tau dF/dt` is proposed as the drive lag, with the coefficient
    /// `-tau`, among the other cart-force terms.
    #[test]
    fn a_lag_shaped_residual_proposes_the_time_constant() {
        let tau = 0.03;
        let instants: Vec<Instant> = (0..300)
            .map(|i| {
                let t = i as f64 * 0.01;
                let (rate, v) = (60.0 * (7.0 * t).cos(), 0.4 * (2.3 * t).sin());
                let noise = 0.01 * ((i * 7919 % 101) as f64 / 50.0 - 1.0);
                Instant {
                    window: 0,
                    x: 0.1 * (1.1 * t).cos(),
                    x_dot: v,
                    x_ddot: 0.9 * (2.3 * t).cos(),
                    theta: 0.1,
                    theta_dot: 0.0,
                    theta_ddot: 0.0,
                    drive: 60.0 / 7.0 * (7.0 * t).sin(),
                    drive_rate: rate,
                    force: -tau * rate + noise,
                    torque: 0.0,
                }
            })
            .collect();
        let implied = Implied { instants, cart_moves: true };
        let applicable: Vec<&'static Effect> = CATALOGUE.iter().collect();
        let p = propose(&implied, &applicable);
        assert_eq!(p.effects.first(), Some(&"actuator_time_constant"), "{p:?}");
        let c = p.terms.iter().find(|t| t.effect == "actuator_time_constant").unwrap().coefficient;
        assert!((c + tau).abs() < 1e-3, "coefficient {c} vs -tau = {}", -tau);
    }

    fn catalogue(name: &str) -> &'static Effect {
        CATALOGUE.iter().find(|e| e.name == name).unwrap()
    }

    /// Two or more proposed effects give a joint candidate made of them (up to MAX_JOINT, in
    /// the proposals' order), its parameters each once, and named as result.json names it.
    #[test]
    fn proposed_effects_are_also_tried_together() {
        let names =
            ["pendulum_inertia", "pendulum_length", "pivot_viscous_damping", "theta_sensor_offset", "cart_mass"];
        let open: Vec<&'static Effect> = names.iter().rev().map(|n| catalogue(n)).collect();
        let proposed = Proposals { terms: Vec::new(), effects: names.to_vec() };
        let tried = candidates(&proposed, &open);
        assert_eq!(tried.len(), names.len() + 1);
        for (c, name) in tried.iter().zip(names) {
            assert!(c.is(catalogue(name)), "{c} for {name}");
        }
        let joint = tried.last().unwrap();
        assert_eq!(joint.single(), None);
        let parts: Vec<&str> = joint.parts().iter().map(|e| e.name).collect();
        assert_eq!(parts, names[..MAX_JOINT]);
        assert_eq!(joint.to_string(), "pendulum_inertia+pendulum_length+pivot_viscous_damping+theta_sensor_offset");
        // pendulum_length is a parameter of two of its parts: fitted once.
        let params: Vec<&str> = joint.params().iter().map(|p| p.name).collect();
        assert_eq!(params, ["pendulum_length", "pendulum_inertia", "pivot_damping", "theta_sensor_offset"]);
        assert_eq!(format!("[{:>30}]", EffectSet::one(catalogue("cart_mass"))), format!("[{:>30}]", "cart_mass"));
        // One proposed effect: no joint candidate; nothing proposed: the open effects in order.
        let one = Proposals { terms: Vec::new(), effects: vec!["cart_mass"] };
        assert!(candidates(&one, &open).iter().all(|c| c.single().is_some()));
        let none = candidates(&Proposals::default(), &open);
        assert!(none.iter().zip(&open).all(|(c, e)| c.is(e)) && none.len() == open.len());
        assert_eq!(EffectSet::joint(&[]), None);
    }

    #[test]
    fn effective_sample_size_shrinks_with_autocorrelation() {
        assert_eq!(effective_n(100, 0.0), 100.0);
        assert!((effective_n(100, 0.5) - 100.0 / 3.0).abs() < 1e-12);
        let smooth: Vec<f64> = (0..200).map(|i| (i as f64 * 0.05).sin()).collect();
        assert!(lag1(&smooth) > 0.9);
        let alternating: Vec<f64> = (0..200).map(|i| if i % 2 == 0 { 1.0 } else { -1.0 }).collect();
        assert!(lag1(&alternating) < -0.9);
    }
}
