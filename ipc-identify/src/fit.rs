//! Levenberg-Marquardt least squares with bounds, and cluster-robust confidence intervals.

use crate::lsq::{damped_step, predicted_reduction, solve_spd, Block};
use crate::model::{ModelConfig, ParamSpec};
use crate::shooting::{par_map, par_map_below, sum_of_squares, Experiment, MAX_OFFSET};
use crate::stats::student_t_975;
use ipc_physics::{StepGrid, Steps};
use nalgebra::{DMatrix, DVector};

/// Damping of the first Levenberg-Marquardt step (relative to the diagonal).
const INITIAL_DAMPING: f64 = 1e-3;
/// Levenberg-Marquardt iterations at most.
pub const MAX_ITERATIONS: usize = 40;
/// Relative decrease of the cost below which the fit has converged (a change of 1e-6 of the
/// cost is far below what the noise lets one tell apart).
const MIN_IMPROVEMENT: f64 = 1e-6;

/// A fitted parameter vector.
#[derive(Clone, Debug, PartialEq)]
pub struct FitResult {
    pub config: ModelConfig,
    pub names: Vec<&'static str>,
    pub values: Vec<f64>,
    /// 95 % confidence interval of each value.
    pub ci95: Vec<(f64, f64)>,
    /// Training cost: sum of squared normalised residuals plus the start-state prior.
    pub cost: f64,
    pub iterations: usize,
    /// Reduced (Schur) information matrix of the parameters, window start states profiled out,
    /// in the parameters' units (for identifiability: its near-singular directions).
    pub information: DMatrix<f64>,
    /// The estimates' covariance behind `ci95` (`None` where those are unbounded): for the
    /// interval of a quantity derived from several parameters ([`Covariance::half_width`]).
    pub covariance: Option<Covariance>,
}

/// The two covariance estimates of the parameters that [`covariance`] takes the larger
/// of, with Student's t quantile: the interval of any smooth function of the parameters follows
/// from its gradient by the same rule as each parameter's own (delta method).
#[derive(Clone, Debug, PartialEq)]
pub struct Covariance {
    jackknife: DMatrix<f64>,
    classical: Option<DMatrix<f64>>,
    t: f64,
}

impl Covariance {
    /// Half-width of the 95 % interval of a quantity whose gradient with respect to the fitted
    /// parameters (in their order) is `gradient`: t times the square root of the larger of the
    /// two variances `g' C g`. For a unit vector it is the parameter's own interval.
    pub fn half_width(&self, gradient: &[f64]) -> f64 {
        let g = DVector::from_column_slice(gradient);
        if g.len() != self.jackknife.nrows() {
            return f64::INFINITY;
        }
        let jackknife = g.dot(&(&self.jackknife * &g));
        let classical = self.classical.as_ref().map_or(f64::INFINITY, |c| g.dot(&(c * &g)));
        self.t * jackknife.max(classical).max(0.0).sqrt()
    }
}

impl FitResult {
    /// No parameter fitted: the model `cfg` as it is (an accepted effect that adds none, such as
    /// the episodes' sensor zeros, before any physics was fitted).
    pub fn unchanged(cfg: &ModelConfig) -> FitResult {
        FitResult {
            config: *cfg,
            names: Vec::new(),
            values: Vec::new(),
            ci95: Vec::new(),
            cost: f64::NAN,
            iterations: 0,
            information: DMatrix::zeros(0, 0),
            covariance: None,
        }
    }
}

fn configured(base: &ModelConfig, specs: &[ParamSpec], values: &[f64]) -> ModelConfig {
    let mut c = *base;
    for (s, v) in specs.iter().zip(values) {
        c.set(s.name, *v).expect("catalogue names are model parameters");
    }
    c
}

/// One training window linearised at the current parameters and start-state offsets.
struct Linearised {
    r: DVector<f64>,
    /// Derivatives with respect to each parameter (one column each).
    jp: DMatrix<f64>,
    /// Derivatives with respect to each start-state offset of the window.
    ju: DMatrix<f64>,
}

/// The window as a block of the damped least-squares problem, without the start-state offsets
/// that sit at their bound with the descent direction pointing further out (held there for
/// this step; a step that ignored them would be cut by the bound every time and the fit would
/// creep), and the indices of the free offsets.
fn without_held(lin: &Linearised, u: &[f64], prior: f64) -> (Block, Vec<usize>) {
    let free: Vec<usize> = (0..u.len())
        .filter(|&c| {
            let gradient = lin.ju.column(c).dot(&lin.r) + prior * u[c];
            !(u[c].abs() >= MAX_OFFSET * (1.0 - 1e-12) && u[c] * gradient < 0.0)
        })
        .collect();
    let block = Block {
        r: lin.r.clone(),
        jp: lin.jp.clone(),
        ju: lin.ju.select_columns(&free),
        u: DVector::from_iterator(free.len(), free.iter().map(|&c| u[c])),
    };
    (block, free)
}

/// Fit `specs` on the windows `train`, starting from `start`, jointly with the start-state
/// offsets of every training window (multiple shooting with the window states as unknowns,
/// their local-fit estimates as prior). The window unknowns are eliminated in each step (Schur
/// complement), so a step costs one simulation per parameter and per state offset of each
/// window, and the fit converges to the joint optimum rather than a one-step approximation.
pub fn levenberg_marquardt(
    exp: &Experiment,
    base: &ModelConfig,
    specs: &[ParamSpec],
    start: &[f64],
    train: &[usize],
) -> Option<FitResult> {
    levenberg_marquardt_from(exp, base, specs, start, train, None)
}

/// [`levenberg_marquardt`] with the window offsets' refinement at the start beginning from
/// `offsets` (one vector per training window, e.g. those refined for the base model) instead
/// of zero: the same optimum, fewer simulations.
pub fn levenberg_marquardt_from(
    exp: &Experiment,
    base: &ModelConfig,
    specs: &[ParamSpec],
    start: &[f64],
    train: &[usize],
    offsets: Option<&[Vec<f64>]>,
) -> Option<FitResult> {
    let n = specs.len();
    let clamp = |i: usize, v: f64| v.clamp(specs[i].min, specs[i].max);
    let prior = exp.prior_weight();
    let windows: Vec<usize> = (0..train.len()).collect();
    let window = |k: usize| &exp.windows[train[k]];
    let mut p: Vec<f64> = start.iter().enumerate().map(|(i, v)| clamp(i, *v)).collect();
    let cfg0 = configured(base, specs, &p);
    let mut u: Vec<Vec<f64>> = par_map(exp.threads, &windows, |k| match offsets {
        Some(o) => exp.refined_offsets_from(&cfg0, window(k), &o[k]),
        None => exp.refined_offsets(&cfg0, window(k)),
    })
    .into_iter()
    .collect::<Option<_>>()?;
    // Each window's residuals with the integrator's steps, which its finite differences replay.
    type Residuals = (Vec<Vec<f64>>, Vec<StepGrid>);
    let simulate_all = |cfg: &ModelConfig, u: &[Vec<f64>]| -> Option<Residuals> {
        let per: Vec<(Vec<f64>, StepGrid)> = par_map(exp.threads, &windows, |k| exp.simulate_recorded(cfg, window(k), &u[k]))
            .into_iter()
            .collect::<Option<_>>()?;
        Some(per.into_iter().unzip())
    };
    // A trial step's residuals, unless their cost reaches `bound` (the step is then rejected;
    // the windows past the bound are not simulated).
    let simulate_below = |cfg: &ModelConfig, u: &[Vec<f64>], bound: f64| -> Option<Residuals> {
        let per = par_map_below(exp.threads, &windows, bound, |k| {
            let (r, grid) = exp.simulate_recorded(cfg, window(k), &u[k])?;
            let cost = sum_of_squares(&r);
            Some(((r, grid), cost))
        })?;
        Some(per.into_iter().map(|(r, _)| r).unzip())
    };
    let total = |r: &[Vec<f64>], u: &[Vec<f64>]| -> f64 {
        r.iter().map(|x| sum_of_squares(x)).sum::<f64>() + prior * u.iter().map(|x| sum_of_squares(x)).sum::<f64>()
    };
    let (mut r, mut grids) = simulate_all(&cfg0, &u)?;
    let mut cost = total(&r, &u);
    let linearise_all = |p: &[f64], u: &[Vec<f64>], r: &[Vec<f64>], grids: &[StepGrid]| -> Option<Vec<Linearised>> {
        let cfg = configured(base, specs, p);
        // Forward-difference steps, inwards at an upper bound.
        let steps: Vec<(ModelConfig, f64)> = (0..n)
            .map(|i| {
                let h = 1e-4 * specs[i].scale.max(p[i].abs() * 1e-2);
                let h = if p[i] + h > specs[i].max { -h } else { h };
                let mut q = p.to_vec();
                q[i] += h;
                (configured(base, specs, &q), h)
            })
            .collect();
        par_map(exp.threads, &windows, |k| {
            let w = window(k);
            let len = r[k].len();
            let mut jp = DMatrix::zeros(len, n);
            for (i, (c, h)) in steps.iter().enumerate() {
                let mut rq = Vec::with_capacity(len);
                exp.simulate_offsets_on(c, w, &u[k], Steps::Replay(&grids[k]), &mut rq)?;
                for (j, (a, b)) in rq.iter().zip(&r[k]).enumerate() {
                    jp[(j, i)] = (a - b) / h;
                }
            }
            let ju = exp.offset_jacobian(&cfg, w, &u[k], &r[k], &grids[k])?;
            Some(Linearised { r: DVector::from_column_slice(&r[k]), jp, ju })
        })
        .into_iter()
        .collect()
    };
    let mut lambda = INITIAL_DAMPING;
    let mut restarted = false;
    let mut iterations = 0;
    for it in 0..MAX_ITERATIONS {
        iterations = it + 1;
        let (blocks, free): (Vec<Block>, Vec<Vec<usize>>) =
            linearise_all(&p, &u, &r, &grids)?.iter().zip(&u).map(|(lin, uk)| without_held(lin, uk, prior)).unzip();
        // Parameters held at their bound for this step (projected Levenberg-Marquardt): the
        // step is solved for the others only.
        let moving = parameters_free_to_move(&blocks, &p, specs, prior);
        let blocks: Vec<Block> = if moving.len() == n {
            blocks
        } else {
            blocks.into_iter().map(|b| Block { jp: b.jp.select_columns(&moving), ..b }).collect()
        };
        let mut improved = false;
        for _ in 0..12 {
            let Some((dp_moving, du)) = damped_step(&blocks, moving.len(), prior, lambda) else {
                lambda *= 10.0;
                continue;
            };
            // Converged: no step this damped can make progress (see [`predicted_reduction`]).
            if predicted_reduction(&blocks, &dp_moving, &du, prior) <= MIN_IMPROVEMENT * cost {
                break;
            }
            let mut dp = vec![0.0; n];
            for (k, &i) in moving.iter().enumerate() {
                dp[i] = dp_moving[k];
            }
            let q: Vec<f64> = p.iter().zip(&dp).enumerate().map(|(i, (a, d))| clamp(i, a + d)).collect();
            let uq: Vec<Vec<f64>> = du
                .iter()
                .zip(&free)
                .zip(&u)
                .map(|((du, free), uk)| {
                    let mut next = uk.clone();
                    for (k, &c) in free.iter().enumerate() {
                        next[c] = (uk[c] + du[k]).clamp(-MAX_OFFSET, MAX_OFFSET);
                    }
                    next
                })
                .collect();
            match simulate_below(&configured(base, specs, &q), &uq, cost - prior * uq.iter().map(|x| sum_of_squares(x)).sum::<f64>()) {
                Some((rq, gq)) if total(&rq, &uq) < cost => {
                    let new_cost = total(&rq, &uq);
                    improved = (cost - new_cost) / cost.max(1e-300) > MIN_IMPROVEMENT;
                    p = q;
                    u = uq;
                    r = rq;
                    grids = gq;
                    cost = new_cost;
                    lambda = (lambda * 0.3).max(1e-9);
                    break;
                }
                _ => lambda *= 10.0,
            }
        }
        if !improved {
            // Stalled with a large damping (short steps along the gradient on a rough cost):
            // one more try (once) from the initial damping before calling it converged. From the
            // default start the paper's rail friction otherwise stops at a cost 0.7 % above
            // the optimum, a fifth of an interval off in F0 and 1.3 intervals in a.
            if !restarted && lambda > INITIAL_DAMPING {
                restarted = true;
                lambda = INITIAL_DAMPING;
                continue;
            }
            break;
        }
    }
    let blocks: Vec<Block> =
        linearise_all(&p, &u, &r, &grids)?.iter().zip(&u).map(|(lin, uk)| without_held(lin, uk, prior).0).collect();
    let covariance = covariance(&blocks, p.len(), prior);
    let ci95 = p
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let half = covariance.as_ref().map_or(f64::INFINITY, |c| {
                let mut unit = vec![0.0; p.len()];
                unit[i] = 1.0;
                c.half_width(&unit)
            });
            (v - half, v + half)
        })
        .collect();
    let information = reduced_information(&blocks, n, prior);
    Some(FitResult {
        config: configured(base, specs, &p),
        names: specs.iter().map(|s| s.name).collect(),
        values: p,
        ci95,
        cost,
        iterations,
        information,
        covariance,
    })
}

/// The parameters the next step may move: all but those at a bound whose descent direction (the
/// reduced gradient, window offsets eliminated) points further out. A step that moved them would
/// be clamped back to the bound every time, and the other parameters' step, solved as if it were
/// not, would be cut short: the fit crept along the bound (a clean record's pendulum inertia at 0
/// took 16 iterations) instead of converging in the free subspace.
fn parameters_free_to_move(blocks: &[Block], p: &[f64], specs: &[ParamSpec], prior: f64) -> Vec<usize> {
    let mut score = DVector::zeros(p.len());
    for block in blocks {
        match block.reduce(prior, 0.0) {
            Some(reduced) => score += reduced.score(),
            // Not reducible here: hold nothing (the damped step decides).
            None => return (0..p.len()).collect(),
        }
    }
    (0..p.len())
        .filter(|&i| {
            // The cost falls along -score.
            let at_min = p[i] <= specs[i].min && score[i] > 0.0;
            let at_max = p[i] >= specs[i].max && score[i] < 0.0;
            !(at_min || at_max)
        })
        .collect()
}

/// The sum of the windows' reduced information matrices (zero where a window cannot be reduced).
fn reduced_information(blocks: &[Block], n: usize, prior: f64) -> DMatrix<f64> {
    let mut h = DMatrix::zeros(n, n);
    for block in blocks {
        if let Some(reduced) = block.reduce(prior, 0.0) {
            h += reduced.information();
        }
    }
    h
}

/// The covariance behind the 95 % intervals of the parameters, the window start states profiled
/// out, with Student's t quantile for `windows - parameters` degrees of freedom; `None` where it
/// cannot be estimated (the intervals are then unbounded). The variance is the larger of two
/// estimates:
/// - the cluster jackknife (CR3), robust to a model that does not fit (correlated residuals
///   inside a window): leaving window `w` out moves the linearised optimum by
///   `(H - H_w)^-1 s_w` (H the reduced (Schur) information matrix, `H_w` and `s_w` the window's
///   share of it and its reduced score), and the spread of these moves is the covariance;
/// - the classical `s^2 H^-1`, right for a model that fits (white residuals) and stable from
///   record to record, where the jackknife with some 30 to 50 windows scatters by a factor of 2.
///
/// The jackknife alone gave intervals too narrow for some records in the coverage study
/// (tests/calibration.rs: one z of 3.2 in 20 for viscous friction); the classical one alone
/// assumes the model fits.
fn covariance(blocks: &[Block], n: usize, prior: f64) -> Option<Covariance> {
    let mut h = DMatrix::zeros(n, n);
    let mut shares = Vec::with_capacity(blocks.len());
    for block in blocks {
        let reduced = block.reduce(prior, 0.0)?;
        let hw = reduced.information();
        h += &hw;
        shares.push((hw, reduced.score()));
    }
    let g = shares.len();
    if g <= n + 1 {
        return None;
    }
    let mut moves = Vec::with_capacity(g);
    for (hw, score) in &shares {
        moves.push(solve_spd(&h - hw, score)?);
    }
    let mean: DVector<f64> = moves.iter().sum::<DVector<f64>>() / g as f64;
    let mut jackknife = DMatrix::zeros(n, n);
    for d in &moves {
        let e = d - &mean;
        jackknife += &e * e.transpose();
    }
    jackknife *= (g as f64 - 1.0) / g as f64;
    // Classical covariance s^2 H^-1 (residuals in noise units, white once the start states are
    // estimated): stable from record to record where the jackknife is noisy with few windows.
    let residuals: usize = blocks.iter().map(|b| b.r.len()).sum();
    let unknowns = n + blocks.iter().map(|b| b.u.len()).sum::<usize>();
    let sse: f64 = blocks.iter().map(|b| b.r.norm_squared()).sum();
    let s2 = sse / (residuals.saturating_sub(unknowns)).max(1) as f64;
    let classical = h.cholesky().map(|c| c.inverse() * s2);
    Some(Covariance { jackknife, classical, t: student_t_975((g - n) as f64) })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A derived quantity's variance is g' C g, the larger of the two estimates' (worked by hand).
    #[test]
    fn the_interval_of_a_combination_follows_its_gradient() {
        let jackknife = DMatrix::from_row_slice(2, 2, &[4.0, 1.0, 1.0, 9.0]);
        let classical = DMatrix::from_row_slice(2, 2, &[5.0, -1.0, -1.0, 2.0]);
        let c = Covariance { jackknife, classical: Some(classical), t: 2.0 };
        // Each parameter alone: the larger diagonal, 5 and 9.
        assert_eq!(c.half_width(&[1.0, 0.0]), 2.0 * 5f64.sqrt());
        assert_eq!(c.half_width(&[0.0, 1.0]), 2.0 * 3.0);
        // p0 - p1: jackknife 4 + 9 - 2 = 11, classical 5 + 2 + 2 = 9.
        assert!((c.half_width(&[1.0, -1.0]) - 2.0 * 11f64.sqrt()).abs() < 1e-15);
        // p0 + 2 p1: jackknife 4 + 36 + 4 = 44, classical 5 + 8 - 4 = 9.
        assert!((c.half_width(&[1.0, 2.0]) - 2.0 * 44f64.sqrt()).abs() < 1e-14);
        // A gradient of the wrong length has no interval.
        assert_eq!(c.half_width(&[1.0]), f64::INFINITY);
        // Without the classical estimate (H not invertible) the interval is unbounded.
        let c = Covariance { classical: None, ..c };
        assert_eq!(c.half_width(&[1.0, 0.0]), f64::INFINITY);
    }
}
