//! Model discovery from measured data.
//!
//! 1. Cut the record into prediction windows (multiple shooting, [`shooting`]): each window is
//!    simulated from the measured state at its start, over a short horizon.
//! 2. Measure how badly the nominal model predicts; describe it in physical terms ([`describe`]).
//! 3. Fit every applicable effect of the [`model::CATALOGUE`] on the training data, compare on
//!    the held-out data (every other episode when the record has 4 or more, else every other
//!    window); name the best only when its gain is significant ([`decision`]).
//! 4. Greedily try a further effect on top, accepted under the same rule.
//! 5. Report each fitted parameter with a 95 % confidence interval.

pub mod checks;
pub mod data;
pub mod decision;
pub mod describe;
pub mod episodes;
pub mod error;
pub mod fit;
pub mod identifiability;
pub mod lack_of_fit;
pub mod lsq;
pub mod model;
pub mod pipeline;
pub mod proposals;
pub mod report;
pub mod shooting;
pub mod stats;
pub mod stop;
pub mod summary;

pub use data::{parse_csv, Dataset, ReadOptions, Segment};
pub use describe::{long_replay, swing_peaks};
pub use error::{IdentifyError, ReadError, UnknownParameter};
pub use model::{Effect, ModelConfig, Needs, ParamSpec, CATALOGUE};
pub use proposals::EffectSet;
pub use shooting::Experiment;
pub use stop::{Stop, StopReason};

use fit::{levenberg_marquardt_from, FitResult};

/// Options of the identification.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options {
    /// Prediction horizon [s]; `None` chooses 0.3 s near the upright, 1 s hanging down.
    pub horizon: Option<f64>,
    /// Effects accepted at most (the first is the cause).
    pub max_effects: usize,
    /// Smallest held-out RMSE ratio that counts as a gain.
    pub min_gain: f64,
    /// Significance level of the held-out comparison ([`decision::compare`]).
    pub alpha: f64,
    /// Threads that simulate prediction windows in parallel; `None`: one per core. The results
    /// do not depend on it.
    pub threads: Option<usize>,
}

/// Default bound of accepted effects: not a modelling cap (the held-out test decides how many
/// the data support), only a bound on the rounds' cost.
pub const MAX_EFFECTS: usize = 8;

impl Default for Options {
    fn default() -> Self {
        Options { horizon: None, max_effects: MAX_EFFECTS, min_gain: 1.1, alpha: 0.01, threads: None }
    }
}

/// One candidate effect tried in one round.
#[derive(Clone, Debug)]
pub struct Candidate {
    pub effect: EffectSet,
    /// Not fitted: no scanned value of its parameters lowered the training cost by
    /// [`SCREEN_DECREASE`]; the best lowered it by this fraction.
    pub screened: Option<f64>,
    pub fit: Option<FitResult>,
    /// Held-out RMSE (normalised residuals).
    pub rmse: f64,
    /// Held-out RMSE of the round's base model divided by this candidate's.
    pub gain: f64,
    /// One-sided p value of "no better than the base model on the held-out data"
    /// ([`decision::compare`]: a t test over the held-out windows of the log MSE ratio).
    pub p_value: f64,
    /// The held-out comparison (`None` when the candidate could not be fitted or simulated).
    pub comparison: Option<decision::Comparison>,
    /// Penalised held-out score (lower is better): n ln(mse) + k ln(n), n = the held-out
    /// samples' worth in independent ones under the round's base model.
    pub score: f64,
    pub significant: bool,
    /// Every 95 % interval of the fit is finite and none puts a positive-only quantity (a
    /// mass, a length, a gain) at or below zero; otherwise its numbers mean nothing.
    pub identifiable: bool,
    /// It passed the held-out test, but the record does not separate its parameters (from
    /// each other or from an accepted one), so it was not accepted ([`identifiability`]).
    pub confounded: bool,
}

/// An accepted effect.
#[derive(Clone, Debug)]
pub struct Accepted {
    pub effect: &'static Effect,
    pub fit: FitResult,
    pub gain: f64,
    /// See [`Candidate::identifiable`].
    pub identifiable: bool,
}

/// Where a long identification is (for a progress display).
#[derive(Clone, Debug, PartialEq)]
pub struct Progress {
    /// Round (1 = the cause).
    pub round: usize,
    /// The candidate being fitted (1-based) of `candidates` in this round.
    pub candidate: usize,
    pub candidates: usize,
    /// The candidate's name ([`EffectSet`]'s).
    pub effect: String,
}

/// Whether `fit`'s intervals say anything: all finite, and none of a quantity that must be
/// positive (catalogue lower bound above zero) reaching zero.
pub fn identifiable(fit: &FitResult, specs: &[ParamSpec]) -> bool {
    fit.ci95.iter().zip(&fit.names).all(|(&(lo, hi), name)| {
        let positive = specs.iter().find(|s| s.name == *name).is_some_and(|s| s.min > 0.0);
        lo.is_finite() && hi.is_finite() && !(positive && lo <= 0.0)
    })
}

/// Everything the identification found.
#[derive(Clone, Debug)]
pub struct Identification {
    pub experiment: Experiment,
    pub horizon: f64,
    pub nominal: ModelConfig,
    pub extended: ModelConfig,
    pub train: Vec<usize>,
    pub validation: Vec<usize>,
    pub rmse_nominal: f64,
    pub rmse_extended: f64,
    /// The final model's held-out residual in noise units, the start states' degrees of
    /// freedom counted ([`noise_units`]): the lack-of-fit level.
    pub level: f64,
    /// Per channel, in physical units: (theta [rad], x [m]) held-out RMSE.
    pub channel_rmse_nominal: (f64, Option<f64>),
    pub channel_rmse_extended: (f64, Option<f64>),
    pub rounds: Vec<Vec<Candidate>>,
    pub accepted: Vec<Accepted>,
    /// Effects not tried, with the reason.
    pub skipped: Vec<(&'static str, NotApplicable)>,
    /// The disagreement of the nominal model in physical terms.
    /// (led by the lack-of-fit sentence).
    pub statement: String,
    /// What the final model leaves unexplained; `None` when its held-out residual is at the
    /// noise level and free of structure.
    pub unexplained: Option<lack_of_fit::Unexplained>,
    /// Parameter pairs of the final fit the record does not separate.
    pub confounded: Vec<identifiability::Confounded>,
    /// What the residual proposed in each round (before the candidates were fitted).
    pub proposals: Vec<proposals::Proposals>,
    /// Why the search stopped adding effects (its sentence: `stop.to_string()`).
    pub stop: Stop,
    /// Each episode's own sensor zeros, when the search accepted them ([`episodes`]); the
    /// record in [`Identification::experiment`] is then corrected to the shared zero.
    pub episode_offsets: Vec<episodes::EpisodeOffset>,
    /// The held-out data are whole episodes the fit never saw (else every other window).
    pub held_out_episodes: bool,
    /// The options it ran with.
    pub options: Options,
}

impl Identification {
    /// What the first round named: one effect, or the parts of a joint candidate joined by '+'
    /// (the drive chain, "cart_mass+actuator_gain+cart_viscous_friction"); "none".
    pub fn cause(&self) -> String {
        let Some(first) = self.accepted.first() else { return "none".to_string() };
        let parts: Vec<&str> = self
            .accepted
            .iter()
            .take_while(|a| a.gain == first.gain && a.fit.names == first.fit.names)
            .map(|a| a.effect.name)
            .collect();
        parts.join("+")
    }
}

/// RMS of residuals given one vector per window (in noise units).
fn rms_of(r: &[Vec<f64>]) -> f64 {
    let n: usize = r.iter().map(|w| w.len()).sum();
    (r.iter().flatten().map(|x| x * x).sum::<f64>() / n.max(1) as f64).sqrt()
}

/// Held-out RMSE per channel in physical units.
pub fn channel_rmse(exp: &Experiment, cfg: &ModelConfig, which: &[usize]) -> Option<(f64, Option<f64>)> {
    let (r, _) = exp.residuals(cfg, which)?;
    Some(channel_rms_of(exp, &r))
}

/// [`channel_rmse`] of residuals already simulated (concatenated over windows, in noise units).
fn channel_rms_of(exp: &Experiment, r: &[f64]) -> (f64, Option<f64>) {
    let per = if exp.data.x.is_some() { 2 } else { 1 };
    let ch = |c: usize, scale: f64| {
        let v: Vec<f64> = r.iter().skip(c).step_by(per).map(|x| x * scale).collect();
        (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt()
    };
    (ch(0, exp.theta_scale), (per == 2).then(|| ch(1, exp.x_scale)))
}

/// Values tried before the local fit of a one-parameter effect (the cost can have several
/// minima, e.g. a length that is wrong by a whole swing over the horizon; a force limit of 0 is
/// no limit, where the cost has no slope).
pub fn scan_values(spec: &ParamSpec, current: f64) -> Vec<f64> {
    let v: Vec<f64> = match spec.start {
        None => [0.25, 0.35, 0.5, 0.7, 0.85, 1.0, 1.2, 1.4, 2.0, 2.8, 4.0].iter().map(|f| current * f).collect(),
        Some(s) if spec.min >= 0.0 => {
            [0.0, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0].iter().map(|f| s + f * spec.scale).collect()
        }
        Some(s) => [-8.0, -4.0, -2.0, -1.0, 0.0, 1.0, 2.0, 4.0, 8.0].iter().map(|f| s + f * spec.scale).collect(),
    };
    v.into_iter().map(|x| x.clamp(spec.min, spec.max)).collect()
}

/// The equivalent length [m] of a pendulum that swings with the period measured in the
/// free-swing episode ([`describe::free_swing_episode`]): `g (T / 2 pi)^2`, the period first
/// corrected for the amplitude (`T0 = T / (1 + A^2 / 16)`). A start for a length fit that the
/// nominal model may be far from (a nominal period off by a factor of 3 puts the true length
/// outside any scan around the nominal one). `None` without a free swing of two periods.
pub fn length_from_period(exp: &Experiment, gravity: f64) -> Option<f64> {
    let k = describe::free_swing_episode(exp)?;
    let e = exp.data.episodes()[k].clone();
    let peaks = swing_peaks(&exp.data.time[e.start..e.end], &exp.data.theta[e.start..e.end], std::f64::consts::PI);
    if peaks.len() < 5 {
        return None;
    }
    let period = 2.0 * (peaks[peaks.len() - 1].0 - peaks[0].0) / (peaks.len() - 1) as f64;
    let amplitude = peaks.iter().map(|p| p.1).sum::<f64>() / peaks.len() as f64;
    let small_swing = period / (1.0 + amplitude * amplitude / 16.0);
    let length = gravity * (small_swing / std::f64::consts::TAU).powi(2);
    (length.is_finite() && length > 0.0).then_some(length)
}

/// The values a candidate's parameter `spec` is scanned over, from `current`: [`scan_values`],
/// and what the record itself suggests: for a force limit the record's force levels (a limit
/// acts only below the largest force, and a fixed grid of 2.5, 5, 10, 20 N falls between a limit
/// and the forces that reach it), for a pendulum length the one the measured period of a free
/// swing implies ([`length_from_period`]).
pub fn scan_values_for(exp: &Experiment, cfg: &ModelConfig, spec: &ParamSpec, current: f64) -> Vec<f64> {
    let mut values = scan_values(spec, current);
    if spec.name == "actuator_force_limit" {
        if let Some(f) = &exp.data.force {
            let mut mapped: Vec<f64> = f.iter().map(|c| cfg.actuator.force(*c).abs()).collect();
            mapped.sort_by(f64::total_cmp);
            for q in [0.5, 0.7, 0.8, 0.9, 0.95, 0.99] {
                let v = mapped[((mapped.len() - 1) as f64 * q) as usize];
                if v > 0.0 {
                    values.push(v.clamp(spec.min, spec.max));
                }
            }
        }
    }
    if spec.name == "pendulum_length" {
        if let Some(l) = length_from_period(exp, cfg.plant.gravity) {
            values.extend([0.9, 1.0, 1.1].iter().map(|f| (f * l).clamp(spec.min, spec.max)));
        }
    }
    values
}

/// Where a candidate's parameter `spec` starts: its catalogue start, else its value in `cfg`;
/// a spring's rest position starts at the record's mean cart position (in the model's frame: less
/// the cart sensor's offset, as the windows' start states are). From any other start,
/// at the stiffness's start of zero, the stiffness scan meets the spring's whole pull
/// k (x_mean - x_rest) as a constant force the record does not have and keeps k = 0, and the
/// fit cannot leave it (at k = 0 the rest position has no slope): a hidden 6 N/m spring was never
/// found alone, only beside a constant force that it cannot be told from.
pub fn start_of(exp: &Experiment, cfg: &ModelConfig, spec: &ParamSpec) -> f64 {
    if spec.name == "cart_spring_rest_position" {
        if let Some(x) = exp.data.x.as_ref().filter(|x| !x.is_empty()) {
            let mean = x.iter().sum::<f64>() / x.len() as f64 - cfg.x_offset;
            if mean.is_finite() {
                return mean.clamp(spec.min, spec.max);
            }
        }
    }
    spec.start.unwrap_or_else(|| cfg.get(spec.name).unwrap())
}

/// Why a catalogue effect is not tried on a record.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NotApplicable {
    /// It acts through the cart's motion, and the cart does not move.
    NeedsCartMotion,
    /// It acts through the drive, and there is no force input or no cart motion.
    NeedsForce,
}

impl std::fmt::Display for NotApplicable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            NotApplicable::NeedsCartMotion => "needs a moving cart (no x column, or x constant)",
            NotApplicable::NeedsForce => "needs a force input F and a moving cart",
        })
    }
}

fn applicable(effect: &Effect, data: &Dataset) -> Result<(), NotApplicable> {
    let moving = data.x.as_ref().is_some_and(|x| x.iter().any(|v| (v - x[0]).abs() > 1e-9));
    let forced = data.force.as_ref().is_some_and(|f| f.iter().any(|v| *v != 0.0));
    match effect.needs {
        Needs::Angle => Ok(()),
        Needs::CartMotion if !moving => Err(NotApplicable::NeedsCartMotion),
        Needs::Force if !moving || !forced => Err(NotApplicable::NeedsForce),
        _ => Ok(()),
    }
}

/// The parameters of the accepted effects, each once (two effects may share one).
fn accepted_params(accepted: &[Accepted]) -> Vec<ParamSpec> {
    let mut specs: Vec<ParamSpec> = Vec::new();
    for p in accepted.iter().flat_map(|a| a.effect.params.iter()) {
        if !specs.iter().any(|s| s.name == p.name) {
            specs.push(*p);
        }
    }
    specs
}

/// Least relative decrease of the training cost for which [`refit_base`] replaces the accepted
/// fit: a tenth of a percent, far below what a candidate must gain to be named (the held-out
/// `min_gain`), far above the fit's own convergence tolerance.
const BASE_REFIT_DECREASE: f64 = 1e-3;

/// The parameters of the accepted effects refitted jointly from `current`, when the accepted fit
/// ended at a bound or the iteration limit and the refit lowers the training cost by more than
/// [`BASE_REFIT_DECREASE`]; `None` otherwise (or when there is nothing to refit).
fn refit_base(exp: &Experiment, current: &ModelConfig, accepted: &[Accepted], train: &[usize]) -> Option<FitResult> {
    let specs = accepted_params(accepted);
    if specs.is_empty() {
        return None;
    }
    let start: Vec<f64> = specs.iter().map(|s| current.get(s.name).unwrap()).collect();
    // Only a fit that ended at a parameter's bound or at the iteration limit can have stopped
    // short; one that converged inside its bounds is not refitted (it would cost a round's worth
    // of linearisations for nothing).
    let last = &accepted.last()?.fit;
    let at_bound = specs.iter().zip(&start).any(|(s, v)| *v <= s.min || *v >= s.max);
    if last.iterations < fit::MAX_ITERATIONS && !at_bound {
        return None;
    }
    let offsets = exp.refined_offsets_of(current, train)?;
    let cost = exp.cost_at_offsets(current, train, &offsets)?;
    let refit = levenberg_marquardt_from(exp, current, &specs, &start, train, Some(&offsets))?;
    (refit.cost < (1.0 - BASE_REFIT_DECREASE) * cost).then_some(refit)
}

/// The accepted effects without those whose every parameter the last joint fit cannot tell from
/// its `nominal` value (each 95 % interval contains it: no friction, no lag, the nominal mass),
/// with the others refitted jointly from `current` with those at their nominal values; `None`
/// when there is none such, when all are (nothing would be left to refit), or when the refit
/// fails.
fn without_absent_effects(
    exp: &Experiment,
    nominal: &ModelConfig,
    current: &ModelConfig,
    accepted: &[Accepted],
    train: &[usize],
) -> Option<(Vec<Accepted>, ModelConfig)> {
    let fit = &accepted.last()?.fit;
    // The nominal value of a parameter; the rail-friction curve's is 0 where the nominal model
    // has none (its numbers are then the paper's, switched off, and the effect switches it on).
    let off = |name: &str| {
        let curve = ["friction_F0", "friction_a", "friction_b"].contains(&name);
        if curve && !nominal.plant.rail_friction.position_dependent {
            Some(0.0)
        } else {
            nominal.get(name)
        }
    };
    let absent = |a: &Accepted| {
        !a.effect.params.is_empty()
            && a.effect.params.iter().all(|p| {
                let Some(at) = off(p.name) else { return false };
                fit.names.iter().position(|n| *n == p.name).is_some_and(|i| fit.ci95[i].0 <= at && at <= fit.ci95[i].1)
            })
    };
    let (gone, kept): (Vec<Accepted>, Vec<Accepted>) = accepted.iter().cloned().partition(absent);
    if gone.is_empty() || !kept.iter().any(|a| !a.effect.params.is_empty()) {
        return None;
    }
    let mut cfg = *current;
    for p in gone.iter().flat_map(|a| a.effect.params.iter()) {
        cfg.set(p.name, off(p.name)?).ok()?;
    }
    let specs = accepted_params(&kept);
    let start: Vec<f64> = specs.iter().map(|s| cfg.get(s.name).unwrap()).collect();
    let offsets = exp.refined_offsets_of(&cfg, train)?;
    let refit = levenberg_marquardt_from(exp, &cfg, &specs, &start, train, Some(&offsets))?;
    let kept = kept
        .into_iter()
        .map(|a| if a.fit.names == fit.names { Accepted { fit: refit.clone(), ..a } } else { a })
        .collect();
    Some((kept, refit.config))
}

/// The members of the cart's linear drive chain (see [`drive_chain`]).
const DRIVE_CHAIN: [&str; 3] = ["actuator_gain", "cart_mass", "cart_viscous_friction"];

/// The open effects of the cart's linear drive chain, [`DRIVE_CHAIN`], fitted jointly, when two or
/// more are open; `None` otherwise (or when the catalogue offers fewer: a record without force).
fn drive_chain(open: &[&'static Effect]) -> Option<EffectSet> {
    let parts: Vec<&'static Effect> =
        DRIVE_CHAIN.iter().filter_map(|name| open.iter().copied().find(|e| e.name == *name)).collect();
    if parts.len() < 2 {
        return None;
    }
    EffectSet::joint(&parts)
}

/// Least relative decrease of the training cost that some scanned value of a candidate's
/// parameter, or the score test at the base model ([`linearised_decrease`]), must give before
/// the candidate is fitted. A candidate that the held-out test could
/// accept must predict at least `min_gain` (1.1) better, some 17 % of the cost; one whose best
/// scanned value gains under 1 % on the training windows (their start states held at the base
/// model's) is not worth a fit. The screen is far below the test's bar on purpose: the scan
/// holds the start states and the other parameters, so it understates what a fit can reach.
pub const SCREEN_DECREASE: f64 = 0.01;
/// How many times the base model's training cost the best scanned value of a candidate may cost
/// for the candidate to be fitted at all ([`try_effect`]).
pub const HOPELESS_START: f64 = 1e3;

/// The base model linearised on the training windows, once per round, for the screen's score
/// test: each window's residuals and their derivatives with respect to its start state.
struct BaseLinearisation {
    residuals: Vec<Vec<f64>>,
    /// The integrator's steps of each window, replayed by the perturbed models.
    grids: Vec<ipc_physics::StepGrid>,
    offset_jacobians: Vec<nalgebra::DMatrix<f64>>,
}

fn linearise_base(exp: &Experiment, base: &ModelConfig, train: &[usize], offsets: &[Vec<f64>]) -> Option<BaseLinearisation> {
    let idx: Vec<usize> = (0..train.len()).collect();
    let per: Vec<((Vec<f64>, ipc_physics::StepGrid), nalgebra::DMatrix<f64>)> = shooting::par_map(exp.threads, &idx, |k| {
        let w = &exp.windows[train[k]];
        let (r, grid) = exp.simulate_recorded(base, w, &offsets[k])?;
        let ju = exp.offset_jacobian(base, w, &offsets[k], &r, &grid)?;
        Some(((r, grid), ju))
    })
    .into_iter()
    .collect::<Option<_>>()?;
    let (runs, offset_jacobians): (Vec<_>, _) = per.into_iter().unzip();
    let (residuals, grids) = runs.into_iter().unzip();
    Some(BaseLinearisation { residuals, grids, offset_jacobians })
}

/// The score test of one parameter at the base model: the decrease of the training cost that
/// one Gauss-Newton step in `spec` would give, the windows' start states re-fitted with it
/// (eliminated, as in the fit), over the base cost. Unlike the scan it sees a parameter whose
/// effect the base model's start states had leaned against (a drive gain that the base model's
/// fitted start velocities partly imitate).
fn linearised_decrease(
    exp: &Experiment,
    cfg: &ModelConfig,
    spec: &ParamSpec,
    train: &[usize],
    offsets: &[Vec<f64>],
    lin: &BaseLinearisation,
    base_cost: f64,
) -> Option<f64> {
    let p0 = cfg.get(spec.name)?;
    let h = 1e-4 * spec.scale.max(p0.abs() * 1e-2);
    let h = if p0 + h > spec.max { -h } else { h };
    let mut stepped = *cfg;
    stepped.set(spec.name, p0 + h).ok()?;
    let idx: Vec<usize> = (0..train.len()).collect();
    let shares: Vec<(f64, f64)> = shooting::par_map(exp.threads, &idx, |k| {
        let w = &exp.windows[train[k]];
        let r = &lin.residuals[k];
        let mut rq = Vec::with_capacity(r.len());
        exp.simulate_offsets_on(&stepped, w, &offsets[k], ipc_physics::Steps::Replay(&lin.grids[k]), &mut rq)?;
        let jp = nalgebra::DMatrix::from_iterator(r.len(), 1, rq.iter().zip(r).map(|(a, b)| (a - b) / h));
        let block = lsq::Block {
            r: nalgebra::DVector::from_column_slice(r),
            jp,
            ju: lin.offset_jacobians[k].clone(),
            u: nalgebra::DVector::from_column_slice(&offsets[k]),
        };
        let reduced = block.reduce(exp.prior_weight(), 0.0)?;
        Some((reduced.information()[(0, 0)], reduced.score()[0]))
    })
    .into_iter()
    .collect::<Option<_>>()?;
    let (information, score) = shares.iter().fold((0.0, 0.0), |(a, b), (i, s)| (a + i, b + s));
    (information > 0.0).then(|| score * score / information / base_cost)
}

/// The training cost of `cfg` for the scan: from the start states fitted for the base model, or
/// from the windows' first-guess start states, whichever is lower. The base model's start states
/// suit models near it; where the base is far off (a drive that saturates at 3 N while the base
/// has no limit) they suit no other model, and the first guess tells the values apart. `None`
/// when neither is below `bound` (the best cost so far: the windows past it are not simulated).
pub fn scan_cost(
    exp: &Experiment,
    cfg: &ModelConfig,
    train: &[usize],
    offsets: &[Vec<f64>],
    first_guess: &[Vec<f64>],
    bound: f64,
) -> Option<f64> {
    let held = exp.cost_at_offsets_below(cfg, train, offsets, bound);
    let first = exp.cost_at_offsets_below(cfg, train, first_guess, held.unwrap_or(bound));
    first.or(held)
}

/// The coarse scan of one parameter `spec` from `current` ([`scan_values_for`]), the rest of
/// `cfg` held, each value's cost by [`scan_cost`]: the lowest `(cost, value)`; the cost is
/// infinite when no value could be simulated.
pub fn scan_parameter(
    exp: &Experiment,
    cfg: &ModelConfig,
    spec: &ParamSpec,
    current: f64,
    train: &[usize],
    offsets: &[Vec<f64>],
    first_guess: &[Vec<f64>],
) -> (f64, f64) {
    let mut best = (f64::INFINITY, current);
    // Nearest to `current` first, so that of equal costs the nearest is kept: where the
    // parameter has no effect at all (a spring's rest position at zero stiffness) the scan
    // leaves it where it started instead of moving it to the grid's first value.
    let mut values = scan_values_for(exp, cfg, spec, current);
    values.sort_by(|a, b| (a - current).abs().total_cmp(&(b - current).abs()));
    for v in values {
        let mut c = *cfg;
        if c.set(spec.name, v).is_err() {
            continue;
        }
        // Only a value below the best so far can change the outcome.
        if let Some(cost) = scan_cost(exp, &c, train, offsets, first_guess, best.0) {
            if cost < best.0 {
                best = (cost, v);
            }
        }
    }
    best
}

/// What became of a candidate before the held-out test.
enum Tried {
    /// Fitted (`None`: the fit or its simulation failed).
    Fitted(Option<FitResult>),
    /// Not fitted: its best scanned value lowers the training cost only by this fraction.
    Screened(f64),
}

/// Fit `effect` on top of the accepted effects (all refitted jointly), unless `screen` and no
/// scanned value of its own parameters lowers the base model's training cost `base_cost` by
/// [`SCREEN_DECREASE`].
#[allow(clippy::too_many_arguments)]
fn try_effect(
    exp: &Experiment,
    base: &ModelConfig,
    accepted: &[Accepted],
    effect: &EffectSet,
    train: &[usize],
    offsets: &[Vec<f64>],
    base_cost: f64,
    screen: Option<&BaseLinearisation>,
) -> Tried {
    let mut specs: Vec<ParamSpec> = accepted.iter().flat_map(|a| a.effect.params.iter().copied()).collect();
    let mut start: Vec<f64> = specs.iter().map(|s| base.get(s.name).unwrap()).collect();
    let mut cfg = *base;
    for part in effect.parts() {
        model::enable_effect(&mut cfg, part);
    }
    // A parameter shared with an accepted effect (e.g. pendulum_length) is fitted once.
    let own: Vec<ParamSpec> =
        effect.params().iter().copied().filter(|p| !specs.iter().any(|s| s.name == p.name)).collect();
    if own.is_empty() {
        return Tried::Fitted(None);
    }
    let mut own_start: Vec<f64> = own.iter().map(|s| start_of(exp, &cfg, s)).collect();
    // Coarse scan of each own parameter, the others at their start, the window start states held
    // at those refined for the base model (cheap: one simulation per window and value).
    let mut best_overall = f64::INFINITY;
    let first_guess = zero_offsets(exp, train);
    for i in 0..own.len() {
        let mut others = cfg;
        for (spec, value) in own.iter().zip(&own_start) {
            let _ = others.set(spec.name, *value);
        }
        let best = scan_parameter(exp, &others, &own[i], own_start[i], train, offsets, &first_guess);
        best_overall = best_overall.min(best.0);
        // Coordinate by coordinate: the next parameter is scanned from this one's best value.
        if best.0.is_finite() {
            own_start[i] = best.1;
        }
    }
    let mut decrease = 1.0 - best_overall / base_cost;
    // Every scanned value far worse than the base model: a fit from there does not come back (a
    // position-dependent friction scanned from 5 N up on a frictionless record stuck the cart at
    // every value and spent its 20 iterations 45 000 times above the base's cost). Not fitted,
    // whatever the screen; the effect is still tried from the next round's base.
    if best_overall > HOPELESS_START * base_cost {
        return Tried::Screened(0.0);
    }
    if let Some(lin) = screen.filter(|_| !(decrease >= SCREEN_DECREASE)) {
        // The scan held the base model's start states; the score test lets them move.
        let linear = linearised_decrease(exp, &cfg, &own[0], train, offsets, lin, base_cost).unwrap_or(0.0);
        decrease = decrease.max(linear);
        if !(decrease >= SCREEN_DECREASE) {
            return Tried::Screened(decrease.max(0.0));
        }
    }
    specs.extend(own);
    start.extend(own_start);
    Tried::Fitted(levenberg_marquardt_from(exp, &cfg, &specs, &start, train, Some(offsets)))
}

/// The per-episode zeros as a candidate: fitted per episode ([`episodes::fit`]), screened like
/// a one-parameter effect (their training cost must fall by [`SCREEN_DECREASE`]), then judged on
/// the held-out windows of the corrected record like every candidate. Returns the candidate and,
/// when it was tested, the zeros with the corrected record.
#[allow(clippy::too_many_arguments)]
fn try_episode_offsets(
    exp: &Experiment,
    current: &ModelConfig,
    train: &[usize],
    validation: &[usize],
    train_offsets: &[Vec<f64>],
    base_train_cost: f64,
    (current_r, current_u): (&[Vec<f64>], &[Vec<f64>]),
    channels: usize,
) -> (Candidate, Option<(Vec<episodes::EpisodeOffset>, Experiment)>) {
    let untested = Candidate {
        effect: EffectSet::one(&episodes::EFFECT),
        screened: None,
        fit: None,
        rmse: f64::INFINITY,
        gain: 0.0,
        p_value: 1.0,
        comparison: None,
        score: f64::INFINITY,
        significant: false,
        identifiable: true,
        confounded: false,
    };
    let Some((offsets, train_cost)) = episodes::fit(exp, current, train, validation) else { return (untested, None) };
    // The base cost over the same training windows (episodes with a fitted zero).
    let fitted: Vec<usize> = (0..train.len())
        .filter(|&k| offsets.iter().any(|o| !o.from_held_out && o.segment == exp.windows[train[k]].segment))
        .collect();
    let windows: Vec<usize> = fitted.iter().map(|&k| train[k]).collect();
    let start: Vec<Vec<f64>> = fitted.iter().map(|&k| train_offsets[k].clone()).collect();
    let base = exp.cost_at_offsets(current, &windows, &start).unwrap_or(f64::INFINITY);
    let decrease = (base - train_cost).max(0.0) / base_train_cost;
    if offsets.is_empty() || !(decrease >= SCREEN_DECREASE) {
        return (Candidate { screened: Some(decrease.max(0.0)), ..untested }, None);
    }
    let corrected = episodes::corrected(exp, current, &offsets);
    let Some((r, _)) = corrected.residuals_from(current, validation, current_u) else { return (untested, None) };
    let c = decision::compare(current_r, &r, channels);
    let candidate = Candidate {
        rmse: mean_square(&r).sqrt(),
        gain: c.gain,
        p_value: c.p_value,
        comparison: Some(c),
        ..untested
    };
    (candidate, Some((offsets, corrected)))
}

/// Windows wanted at least when the horizon is chosen automatically: fewer leave the fit too
/// few training windows for its intervals and the test too few held-out ones.
const MIN_WINDOWS: usize = 16;
/// Shortest automatic horizon [s] (a shorter prediction barely separates slow effects).
const MIN_AUTO_HORIZON: f64 = 0.2;

/// The horizon for `data`: the option, or 0.3 s near the upright and 1 s hanging down,
/// shortened on a short record until it gives [`MIN_WINDOWS`] windows (not below
/// [`MIN_AUTO_HORIZON`]).
fn choose_horizon(data: &Dataset, opts: &Options) -> f64 {
    if let Some(h) = opts.horizon {
        return h;
    }
    let upright = {
        let mut a: Vec<f64> = data.theta.iter().map(|t| t.rem_euclid(std::f64::consts::TAU)).collect();
        a.sort_by(f64::total_cmp);
        let median = a[a.len() / 2];
        !(std::f64::consts::FRAC_PI_2..3.0 * std::f64::consts::FRAC_PI_2).contains(&median)
    };
    let mut h: f64 = if upright { 0.3 } else { 1.0 };
    while h > MIN_AUTO_HORIZON && shooting::window_count(data, h) < MIN_WINDOWS {
        h = (h * 0.95).max(MIN_AUTO_HORIZON);
    }
    // Rounded to the millisecond, so reports quote it exactly.
    (h * 1e3).round() / 1e3
}

/// Training and held-out windows: with 4 or more episodes (that hold windows), whole episodes
/// alternate (the held-out ones are data the fit never saw, not even neighbouring samples);
/// otherwise windows alternate. Returns (train, validation, by episodes).
fn split(exp: &Experiment) -> (Vec<usize>, Vec<usize>, bool) {
    let mut used: Vec<usize> = exp.windows.iter().map(|w| w.segment).collect();
    used.dedup();
    if used.len() >= 4 {
        let held_out = |w: &shooting::Window| used.iter().position(|&s| s == w.segment).unwrap() % 2 == 1;
        let train: Vec<usize> = (0..exp.windows.len()).filter(|&i| !held_out(&exp.windows[i])).collect();
        let validation: Vec<usize> = (0..exp.windows.len()).filter(|&i| held_out(&exp.windows[i])).collect();
        return (train, validation, true);
    }
    let all = 0..exp.windows.len();
    (all.clone().filter(|i| i % 2 == 0).collect(), all.filter(|i| i % 2 == 1).collect(), false)
}

/// No start-state offsets, for each window of `which`.
pub fn zero_offsets(exp: &Experiment, which: &[usize]) -> Vec<Vec<f64>> {
    which.iter().map(|&w| vec![0.0; exp.windows[w].free.len()]).collect()
}

fn mean_square(r: &[Vec<f64>]) -> f64 {
    let n: usize = r.iter().map(|w| w.len()).sum();
    r.iter().flatten().map(|v| v * v).sum::<f64>() / n.max(1) as f64
}

/// Why nothing (more) was accepted in a round, from its candidates; `alpha` is the round's
/// significance level (the option's, divided by the candidates that reach the gain threshold on
/// held-out data).
fn why_none(round: &[Candidate], opts: &Options, alpha: f64, accepted: usize) -> Stop {
    let screened = round.iter().filter(|c| c.screened.is_some()).count();
    let stop = |reason| Stop { reason, accepted, screened };
    let Some(best) = round.iter().filter(|c| c.comparison.is_some()).max_by(|a, b| a.gain.total_cmp(&b.gain)) else {
        if screened > 0 {
            let largest = round.iter().filter_map(|c| c.screened).fold(0.0, f64::max);
            return stop(StopReason::AllScreened { largest, min_gain: opts.min_gain });
        }
        return stop(StopReason::NoneFitted);
    };
    let c = best.comparison.unwrap();
    let b = stop::Best { effect: best.effect.to_string(), gain: best.gain, p_value: best.p_value, better: c.better, windows: c.windows };
    if best.gain < opts.min_gain {
        return stop(StopReason::GainTooSmall { best: b, min_gain: opts.min_gain });
    }
    if best.p_value >= alpha {
        let data_factor = c.data_factor_for(alpha);
        return stop(StopReason::NotSignificant { best: b, alpha, option_alpha: opts.alpha, data_factor });
    }
    if best.confounded {
        return stop(StopReason::Confounded { best: b });
    }
    stop(StopReason::ScoreNotLowered { best: b })
}

/// The held-out residual in noise units with the start states' degrees of freedom counted:
/// `sqrt(SSR / (n - start-state components))` over the windows `which`; about 1 for a model
/// that explains the record ([`shooting`]'s rule).
pub fn noise_units(exp: &Experiment, cfg: &ModelConfig, which: &[usize]) -> Option<f64> {
    let (r, _) = exp.residuals(cfg, which)?;
    Some(noise_units_of(exp, &r, which))
}

/// [`noise_units`] of residuals already simulated for the windows `which`.
fn noise_units_of(exp: &Experiment, r: &[f64], which: &[usize]) -> f64 {
    (r.iter().map(|x| x * x).sum::<f64>() / exp.residual_dof(which).max(1) as f64).sqrt()
}

/// Run the whole identification (no progress display).
pub fn identify(data: Dataset, nominal: ModelConfig, opts: &Options) -> Result<Identification, IdentifyError> {
    identify_with_progress(data, nominal, opts, &|_| {})
}

/// Run the whole identification, calling `progress` before each candidate's fit.
pub fn identify_with_progress(
    data: Dataset,
    nominal: ModelConfig,
    opts: &Options,
    progress: &dyn Fn(&Progress),
) -> Result<Identification, IdentifyError> {
    data.check()?;
    let horizon = choose_horizon(&data, opts);
    if !(horizon > 0.0) {
        return Err(IdentifyError::Horizon { horizon });
    }
    let mut exp = Experiment::new(data, horizon)?;
    if let Some(n) = opts.threads {
        exp.threads = n.max(1);
    }
    // The noise yardstick less the motion the nominal model follows, where that motion reached
    // the samples' own estimate (a cart faster than the sampling).
    exp = exp.with_model_noise(&nominal, horizon)?;
    exp.choose_method(&nominal);
    let (train, validation, held_out_episodes) = split(&exp);
    let channels = if exp.data.x.is_some() { 2 } else { 1 };
    let mut skipped = Vec::new();
    let mut candidates: Vec<&'static Effect> = Vec::new();
    for e in CATALOGUE {
        match applicable(e, &exp.data) {
            Ok(()) => candidates.push(e),
            Err(why) => skipped.push((e.name, why)),
        }
    }
    let mut accepted: Vec<Accepted> = Vec::new();
    let mut current = nominal;
    let (_, first_u) = exp.residuals_from(&nominal, &validation, &zero_offsets(&exp, &validation)).ok_or(IdentifyError::NominalNotSimulable)?;
    // Refined once more from its own optimum, as each candidate's are refined from it: the
    // base gets the same head start as the candidates, so an unfinished refinement cannot
    // favour a candidate.
    let (mut current_r, mut current_u) =
        exp.residuals_from(&nominal, &validation, &first_u).ok_or(IdentifyError::NominalNotSimulable)?;
    // The nominal model's held-out errors, from these residuals (not simulated again).
    let rmse_nominal = rms_of(&current_r);
    let channel_rmse_nominal = channel_rms_of(&exp, &current_r.concat());
    let mut rounds = Vec::new();
    let mut round_proposals = Vec::new();
    let mut unresolved: Vec<identifiability::Confounded> = Vec::new();
    let mut stop_reason = None;
    let mut episode_offsets: Vec<episodes::EpisodeOffset> = Vec::new();
    while accepted.len() < opts.max_effects {
        // The accepted physics refitted jointly before the next round: a joint fit that stopped
        // short (on a bound or a ridge) would lend every candidate of the round the gain of
        // finishing it, since each candidate refits the accepted parameters with its own (on a
        // rig with a wrong cart mass, every candidate of the third round gained 5.8x that way, a
        // quadratic drag fitted to 0 among them).
        if let Some(refit) = refit_base(&exp, &current, &accepted, &train) {
            let before = accepted.last().map(|a| a.fit.names.clone());
            for a in accepted.iter_mut().filter(|a| Some(&a.fit.names) == before.as_ref()) {
                a.fit = refit.clone();
            }
            current = refit.config;
            let (_, u) = exp.residuals_from(&current, &validation, &current_u).ok_or(IdentifyError::NominalNotSimulable)?;
            (current_r, current_u) = exp.residuals_from(&current, &validation, &u).ok_or(IdentifyError::NominalNotSimulable)?;
        }
        let base_mse = mean_square(&current_r);
        let base_params: usize = accepted.iter().map(|a| a.effect.params.len()).sum();
        // The score's sample count: the held-out residual samples' worth in independent ones
        // under this round's base model (its residuals' autocorrelation time, per channel).
        let n_eff = {
            let per_channel: Vec<Vec<f64>> = (0..channels)
                .flat_map(|c| current_r.iter().map(move |w| w.iter().skip(c).step_by(channels).copied().collect()))
                .collect();
            let n: usize = per_channel.iter().map(|w| w.len()).sum();
            let taus: Vec<f64> = (0..channels)
                .map(|c| {
                    let parts = &per_channel[c * current_r.len()..(c + 1) * current_r.len()];
                    let m = parts.iter().flatten().sum::<f64>()
                        / parts.iter().map(|p| p.len()).sum::<usize>().max(1) as f64;
                    decision::integrated_autocorrelation(parts, m)
                })
                .collect();
            (n as f64 * channels as f64 / taus.iter().sum::<f64>()).max(2.0)
        };
        let score_of = |mse: f64, k: usize| n_eff * mse.max(1e-300).ln() + k as f64 * n_eff.ln();
        let base_score = score_of(base_mse, base_params);
        let open: Vec<&'static Effect> =
            candidates.iter().copied().filter(|e| !accepted.iter().any(|a| a.effect.name == e.name)).collect();
        if open.is_empty() {
            stop_reason = Some(Stop { reason: StopReason::AllAccepted, accepted: accepted.len(), screened: 0 });
            break;
        }
        // The base model's refined training offsets: the one-parameter scans' fixed states and
        // every fit's starting point (computed once per round, not once per candidate).
        let Some(train_offsets) = exp.refined_offsets_of(&current, &train) else {
            stop_reason = Some(Stop { reason: StopReason::BaseNotSimulable, accepted: accepted.len(), screened: 0 });
            break;
        };
        // In noise units with the start states' degrees of freedom counted (the lack-of-fit level).
        let base_rmse =
            (current_r.iter().flatten().map(|v| v * v).sum::<f64>() / exp.residual_dof(&validation).max(1) as f64).sqrt();
        let (mut tried, proposed) = proposals::candidates_of_round(&exp, &current, &train, &open);
        // After the first round, only what the residual proposes now or what was significant
        // in the round before (every open effect is tried once, in round 1): the later rounds
        // then cost a few fits instead of the whole catalogue's. The others are tried only if
        // these confirm nothing while the residual is still above the noise level.
        let mut rest = Vec::new();
        if let Some(previous) = rounds.last() {
            let previous: &Vec<Candidate> = previous;
            let chain = drive_chain(&open);
            let (first, later): (Vec<EffectSet>, Vec<EffectSet>) = tried.into_iter().partition(|e| {
                e.parts().iter().all(|p| proposed.effects.contains(&p.name))
                    || previous.iter().any(|c| c.significant && c.effect == *e)
                    || chain.as_ref() == Some(e)
            });
            tried = first;
            rest = later;
        }
        // The cart's linear drive chain as one candidate, whatever the residual proposes: its
        // open members among the drive's gain, the cart's mass and the viscous rail friction.
        // They enter the cart's equation together, (M + m) x'' = gain u - c x' + ..., and one at a
        // time the search takes whichever a subset of a rig's episodes favours first, then makes
        // up for the others with whatever else is open (a pendulum's inertia, a drag): another
        // subset of the same rig then names another set (issue 20 item 9).
        if let Some(chain) = drive_chain(&open) {
            let same = |e: &EffectSet| {
                e.parts().len() == chain.parts().len() && e.parts().iter().all(|p| chain.parts().iter().any(|q| q.name == p.name))
            };
            if !tried.iter().any(same) {
                tried.push(chain);
            }
        }
        let proposed_now: Vec<&'static str> = proposed.effects.clone();
        round_proposals.push(proposed);
        let base_train_cost = exp.cost_at_offsets(&current, &train, &train_offsets).unwrap_or(f64::INFINITY);
        // Without it (the base cannot be linearised) nothing is screened.
        let base_linearisation = linearise_base(&exp, &current, &train, &train_offsets);
        let mut alpha = opts.alpha;
        let mut round_pairs = Vec::new();
        let mut queue = if tried.is_empty() && base_rmse > lack_of_fit::NOISE_LEVEL_LIMIT {
            std::mem::take(&mut rest)
        } else {
            tried
        };
        let mut round = Vec::new();
        // The episodes' own sensor zeros, once per round until accepted: nuisance parameters
        // of each episode, fitted with the physics held ([`episodes`]).
        let mut offsets_tried = None;
        if episode_offsets.is_empty() && episodes::applicable(&exp) {
            progress(&Progress { round: rounds.len() + 1, candidate: 0, candidates: 0, effect: episodes::EFFECT.name.to_string() });
            let (candidate, offsets) = try_episode_offsets(
                &exp,
                &current,
                &train,
                &validation,
                &train_offsets,
                base_train_cost,
                (&current_r, &current_u),
                channels,
            );
            let k = base_params + offsets.as_ref().map_or(0, |(o, _)| o.iter().map(|e| 1 + usize::from(e.x.is_some())).sum());
            let score = if candidate.comparison.is_some() { score_of(candidate.rmse.powi(2), k) } else { f64::INFINITY };
            round.push(Candidate { score, ..candidate });
            offsets_tried = offsets;
        }
        let mut done = 0;
        while !queue.is_empty() {
            let todo = std::mem::take(&mut queue);
            let total = done + todo.len() + rest.len();
            for effect in todo {
                done += 1;
                progress(&Progress {
                    round: rounds.len() + 1,
                    candidate: done,
                    candidates: total,
                    effect: effect.to_string(),
                });
                // What the residual proposes (and joint proposals) is fitted whatever the scan says.
                // A one-parameter effect only: the coordinate scan of a joint effect (a spring's
                // stiffness with its rest position at zero) can miss what only both together do.
                let screen = (effect.params().len() == 1
                    && effect.single().is_some_and(|e| !proposed_now.contains(&e.name)))
                .then_some(base_linearisation.as_ref())
                .flatten();
                let (fit, screened) =
                    match try_effect(&exp, &current, &accepted, &effect, &train, &train_offsets, base_train_cost, screen) {
                        Tried::Fitted(fit) => (fit, None),
                        Tried::Screened(decrease) => (None, Some(decrease)),
                    };
                // Held-out start states refined from the base model's (the same optimum, sooner).
                let held =
                    fit.as_ref().and_then(|f| exp.residuals_from(&f.config, &validation, &current_u)).map(|(r, _)| r);
                let (rmse_c, gain, p_value, score, comparison) = match held {
                    Some(r) => {
                        let c = decision::compare(&current_r, &r, channels);
                        let k = base_params + effect.params().len();
                        let mse = mean_square(&r);
                        (mse.sqrt(), c.gain, c.p_value, score_of(mse, k), Some(c))
                    }
                    None => (f64::INFINITY, 0.0, 1.0, f64::INFINITY, None),
                };
                let mut specs: Vec<ParamSpec> = Vec::new();
                for p in accepted.iter().flat_map(|a| a.effect.params.iter()).chain(effect.params().iter()) {
                    if !specs.iter().any(|s| s.name == p.name) {
                        specs.push(*p);
                    }
                }
                let identifiable = fit.as_ref().is_some_and(|f| identifiable(f, &specs));
                // Decided below, once the round knows how many candidates it tested.
                let (significant, confounded) = (false, false);
                round.push(Candidate {
                    effect,
                    screened,
                    fit,
                    rmse: rmse_c,
                    gain,
                    p_value,
                    comparison,
                    score,
                    significant,
                    identifiable,
                    confounded,
                });
            }
            // Bonferroni over the candidates that could be named: tested on the held-out data (a
            // screened one, judged on training windows only, is no test) and predicting at least
            // `min_gain` better there (below it a candidate is not named whatever its p, so its p
            // decides nothing). On clean records hardly any candidate reaches the gain, and the
            // lab-rate calibration names nothing; a record where several effects would each help
            // pays for each. An effect whose parameters the record cannot separate (from each
            // other or from an accepted one) is not confirmed as it is: the pair is reported.
            let tested = round.iter().filter(|c| c.comparison.is_some() && c.gain >= opts.min_gain).count().max(1);
            alpha = opts.alpha / tested as f64;
            round_pairs.clear();
            for c in round.iter_mut() {
                c.significant = c.gain >= opts.min_gain && c.p_value < alpha && c.score < base_score;
                c.confounded = false;
                if let Some(f) = c.fit.as_ref().filter(|_| c.significant) {
                    let pairs = identifiability::assess(f, &f.config);
                    if !pairs.is_empty() && !identifiability::one_drive_structure(&pairs) {
                        c.significant = false;
                        c.confounded = true;
                        round_pairs.extend(pairs);
                    }
                }
            }
            if !round.iter().any(|c| c.significant) && base_rmse > lack_of_fit::NOISE_LEVEL_LIMIT {
                queue = std::mem::take(&mut rest);
            }
        }
        unresolved.append(&mut round_pairs);
        round.sort_by(|a, b| a.score.total_cmp(&b.score));
        let best = round.iter().find(|c| c.significant).cloned();
        if best.is_none() {
            stop_reason = Some(why_none(&round, opts, alpha, accepted.len()));
        }
        rounds.push(round);
        match best {
            Some(c) if c.effect.is(&episodes::EFFECT) => {
                let (offsets, corrected) = offsets_tried.take().expect("the episode zeros were fitted this round");
                exp = corrected;
                let (_, u) = exp.residuals_from(&current, &validation, &current_u).unwrap();
                (current_r, current_u) = exp.residuals_from(&current, &validation, &u).unwrap();
                // The physics of the joint fit so far, unchanged (the zeros are not its parameters).
                let fit = accepted.last().map_or_else(|| fit::FitResult::unchanged(&current), |a| a.fit.clone());
                accepted.push(Accepted { effect: &episodes::EFFECT, fit, gain: c.gain, identifiable: true });
                episode_offsets = offsets;
            }
            Some(c) => {
                let fit = c.fit.unwrap();
                current = fit.config;
                let (_, u) = exp.residuals_from(&current, &validation, &current_u).unwrap();
                (current_r, current_u) = exp.residuals_from(&current, &validation, &u).unwrap();
                // A joint proposal is accepted as its catalogue effects.
                for &effect in c.effect.parts() {
                    accepted.push(Accepted { effect, fit: fit.clone(), gain: c.gain, identifiable: c.identifiable });
                }
            }
            None => break,
        }
    }
    let stop = stop_reason.unwrap_or(Stop {
        reason: StopReason::MaxEffects { max: opts.max_effects },
        accepted: accepted.len(),
        screened: 0,
    });
    // Effects the final joint fit cannot tell from the nominal model are not named: a joint
    // proposal is accepted as a whole, and a member that only rode along (a drive lag fitted to
    // 0.0000 s beside the friction that did the work), or that later effects made redundant,
    // would be named with every parameter at its nominal value within its interval. The rest are
    // refitted without it; the level and the statement are the refit's.
    if let Some((kept, refit)) = without_absent_effects(&exp, &nominal, &current, &accepted, &train) {
        accepted = kept;
        current = refit;
        let (_, u) = exp.residuals_from(&current, &validation, &current_u).ok_or(IdentifyError::NominalNotSimulable)?;
        (current_r, _) = exp.residuals_from(&current, &validation, &u).ok_or(IdentifyError::NominalNotSimulable)?;
    }
    // The final model's held-out errors and level, from the residuals refined for it when it
    // was accepted (not simulated again).
    let rmse_extended = rms_of(&current_r);
    let channel_rmse_extended = channel_rms_of(&exp, &current_r.concat());
    // The best held-out gain of any first-round candidate: the statement may not call the
    // nominal model complete when some candidate predicts severalfold better.
    let best_first = rounds
        .first()
        .and_then(|r| r.iter().filter(|c| c.gain.is_finite()).max_by(|a, b| a.gain.total_cmp(&b.gain)))
        .map(|c| (c.effect.to_string(), c.gain));
    let level = noise_units_of(&exp, &current_r.concat(), &validation);
    let unexplained = lack_of_fit::assess(&exp, &current, &validation, level);
    let mut confounded = accepted.last().map_or_else(Vec::new, |a| identifiability::assess(&a.fit, &current));
    // A richer effect that was tried but not accepted may not be separable from an accepted
    // one (the pendulum's inertia from its length on a fixed pivot): say what it would need.
    let final_names: Vec<&str> = accepted.last().map_or_else(Vec::new, |a| a.fit.names.clone());
    for pair in unresolved {
        // A pair of the final model's own parameters is the final fit's to judge: an earlier
        // round's fit of them may have been confounded where the final one is not.
        let own = [&pair.parameters.0, &pair.parameters.1].iter().all(|n| final_names.contains(&n.as_str()));
        if !own && !confounded.iter().any(|p| p.parameters == pair.parameters) {
            confounded.push(pair);
        }
    }
    for c in rounds.iter().flatten().filter(|c| !c.significant) {
        let richer = accepted.iter().any(|a| {
            !c.effect.is(a.effect)
                && !a.effect.params.is_empty()
                && a.effect.params.iter().all(|p| c.effect.params().iter().any(|q| q.name == p.name))
        });
        if let (true, Some(fit)) = (richer, &c.fit) {
            for pair in identifiability::assess(fit, &fit.config) {
                if !confounded.iter().any(|p| p.parameters == pair.parameters) {
                    confounded.push(pair);
                }
            }
        }
    }
    // The lack of fit first, then what cannot be separated, then the nominal model's error.
    let mut statement = lack_of_fit::sentence(unexplained.as_ref(), level);
    if !confounded.is_empty() {
        statement += " ";
        statement += &identifiability::sentence(&confounded);
    }
    if !episode_offsets.is_empty() {
        statement += " ";
        statement += &episodes::sentence(&episode_offsets);
    }
    statement += " ";
    let best_first = best_first.as_ref().map(|(name, gain)| (name.as_str(), *gain));
    statement += &describe::describe(&exp, &nominal, &current, horizon, channel_rmse_nominal, best_first);
    if accepted.is_empty() {
        let mut why = stop.to_string();
        why[..1].make_ascii_uppercase();
        statement += &format!(" {why}.");
    }
    Ok(Identification {
        experiment: exp,
        horizon,
        nominal,
        extended: current,
        train,
        validation,
        rmse_nominal,
        rmse_extended,
        level,
        channel_rmse_nominal,
        channel_rmse_extended,
        rounds,
        accepted,
        skipped,
        statement,
        stop,
        episode_offsets,
        held_out_episodes,
        options: *opts,
        unexplained,
        confounded,
        proposals: round_proposals,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn swing(samples: usize) -> Dataset {
        let time: Vec<f64> = (0..samples).map(|i| i as f64 * 1e-3).collect();
        let theta = time.iter().map(|t| std::f64::consts::PI - 0.3 * (5.0 * t).cos()).collect();
        Dataset { time, theta, ..Default::default() }
    }

    #[test]
    fn data_that_cannot_be_identified_is_refused_with_the_reason() {
        let opts = Options::default();
        let run = |data: Dataset, opts: &Options| identify(data, ModelConfig::nominal(), opts).map(|_| ()).unwrap_err();
        assert_eq!(run(swing(5), &opts), IdentifyError::TooFewSamples { samples: 5 });
        // A horizon asked for is kept; a chosen one is shortened down to 0.2 s for a short record.
        let one_second = Options { horizon: Some(1.0), ..Options::default() };
        let e = run(swing(2000), &one_second);
        assert_eq!(e, IdentifyError::TooFewWindows { windows: 1, horizon: 1.0 });
        assert!(e.to_string().contains("shorter --horizon"), "{e}");
        assert_eq!(run(swing(700), &opts), IdentifyError::TooFewWindows { windows: 3, horizon: 0.2 });
        let chosen = identify(swing(2000), ModelConfig::nominal(), &opts).unwrap();
        assert!(chosen.horizon < 1.0 && chosen.experiment.windows.len() >= 8, "{} s", chosen.horizon);
        let negative = Options { horizon: Some(-0.1), ..Options::default() };
        assert_eq!(run(swing(2000), &negative), IdentifyError::Horizon { horizon: -0.1 });
        let ragged = Dataset { theta_dot: Some(vec![0.0; 1999]), ..swing(2000) };
        assert!(matches!(run(ragged, &opts), IdentifyError::SignalLength { signal: "theta_dot", .. }));
    }

    #[test]
    fn windows_stay_inside_their_episode() {
        let mut d = swing(6000);
        d.segments = vec![
            Segment { name: "a".into(), start: 0, end: 2500 },
            Segment { name: "b".into(), start: 2500, end: 6000 },
        ];
        let exp = Experiment::new(d.clone(), 0.5).unwrap();
        let eps = d.episodes();
        assert!(exp.windows.iter().any(|w| w.segment == 1));
        for w in &exp.windows {
            let e = &eps[w.segment];
            assert!(w.start > e.start && w.end < e.end, "{w:?} outside {e:?}");
        }
        d.segments[1].start = 2400;
        assert!(matches!(d.check(), Err(IdentifyError::Segments { .. })));
    }

    #[test]
    fn an_unknown_parameter_is_named_with_the_known_ones() {
        let e = ModelConfig::nominal().set("pendulum_lenght", 0.3).unwrap_err();
        assert_eq!(e.name, "pendulum_lenght");
        assert!(e.to_string().contains("'pendulum_lenght'") && e.to_string().contains("pendulum_length"), "{e}");
    }
}
