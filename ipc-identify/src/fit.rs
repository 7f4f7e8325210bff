//! Levenberg-Marquardt least squares with bounds, and cluster-robust confidence intervals.

use crate::model::{ModelConfig, ParamSpec};
use crate::shooting::{dot, par_map, Experiment, MAX_OFFSET};

/// Damping of the first Levenberg-Marquardt step (relative to the diagonal).
const INITIAL_DAMPING: f64 = 1e-3;
/// Levenberg-Marquardt iterations at most.
const MAX_ITERATIONS: usize = 40;
/// Relative decrease of the cost below which the fit has converged (a change of 1e-6 of the
/// cost is far below what the noise lets one tell apart).
const MIN_IMPROVEMENT: f64 = 1e-6;

/// Solve `a x = b` (Gaussian elimination with partial pivoting); `None` if singular.
pub fn solve(a: &[Vec<f64>], b: &[f64]) -> Option<Vec<f64>> {
    let n = b.len();
    let mut m: Vec<Vec<f64>> = a.iter().zip(b).map(|(r, bi)| r.iter().copied().chain([*bi]).collect()).collect();
    for c in 0..n {
        let p = (c..n).max_by(|&i, &j| m[i][c].abs().total_cmp(&m[j][c].abs()))?;
        if m[p][c].abs() < 1e-300 {
            return None;
        }
        m.swap(c, p);
        for r in 0..n {
            if r != c {
                let f = m[r][c] / m[c][c];
                for k in c..=n {
                    m[r][k] -= f * m[c][k];
                }
            }
        }
    }
    Some((0..n).map(|i| m[i][n] / m[i][i]).collect())
}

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
    /// Residuals.
    r: Vec<f64>,
    /// Derivatives with respect to each parameter (one column each).
    jp: Vec<Vec<f64>>,
    /// Derivatives with respect to each start-state offset of the window.
    ju: Vec<Vec<f64>>,
}

fn gram(a: &[Vec<f64>], b: &[Vec<f64>]) -> Vec<Vec<f64>> {
    a.iter().map(|x| b.iter().map(|y| dot(x, y)).collect()).collect()
}

/// A window's terms for eliminating its start-state offsets from the normal equations.
struct Elimination {
    /// `B = Jp'Ju`, one row per parameter.
    b: Vec<Vec<f64>>,
    /// `D^-1 B'`, one column (stored as a row) per parameter.
    d_inv_bt: Vec<Vec<f64>>,
    /// `D^-1 gu`.
    d_inv_gu: Vec<f64>,
}

/// The window's elimination terms with `D = Ju'Ju + prior I` (damped by `lambda` on its
/// diagonal) and `gu = Ju'r + prior u`; `None` if D is singular.
fn eliminate(lin: &Linearised, u: &[f64], prior: f64, lambda: f64) -> Option<Elimination> {
    let m = lin.ju.len();
    let b = gram(&lin.jp, &lin.ju);
    let mut d = gram(&lin.ju, &lin.ju);
    for (k, row) in d.iter_mut().enumerate() {
        row[k] = (row[k] + prior) * (1.0 + lambda);
    }
    let gu: Vec<f64> = (0..m).map(|k| dot(&lin.ju[k], &lin.r) + prior * u[k]).collect();
    let d_inv_gu = if m > 0 { solve(&d, &gu)? } else { Vec::new() };
    // D^-1 B': one column per parameter.
    let d_inv_bt: Vec<Vec<f64>> =
        b.iter().map(|row| if m > 0 { solve(&d, row) } else { Some(Vec::new()) }).collect::<Option<_>>()?;
    Some(Elimination { b, d_inv_bt, d_inv_gu })
}

/// The window's linearisation without the start-state offsets that sit at their bound with the
/// descent direction pointing further out (held there for this step; a step that ignored them
/// would be cut by the bound every time and the fit would creep), the free offsets, and their
/// indices.
fn without_held(lin: &Linearised, u: &[f64], prior: f64) -> (Linearised, Vec<f64>, Vec<usize>) {
    let free: Vec<usize> = (0..u.len())
        .filter(|&c| {
            let gradient = dot(&lin.ju[c], &lin.r) + prior * u[c];
            !(u[c].abs() >= MAX_OFFSET * (1.0 - 1e-12) && u[c] * gradient < 0.0)
        })
        .collect();
    let reduced =
        Linearised { r: lin.r.clone(), jp: lin.jp.clone(), ju: free.iter().map(|&c| lin.ju[c].clone()).collect() };
    (reduced, free.iter().map(|&c| u[c]).collect(), free)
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
    let n = specs.len();
    let clamp = |i: usize, v: f64| v.clamp(specs[i].min, specs[i].max);
    let prior = exp.prior_weight();
    let windows: Vec<usize> = (0..train.len()).collect();
    let window = |k: usize| &exp.windows[train[k]];
    let mut p: Vec<f64> = start.iter().enumerate().map(|(i, v)| clamp(i, *v)).collect();
    let cfg0 = configured(base, specs, &p);
    let mut u: Vec<Vec<f64>> =
        par_map(exp.threads, &windows, |k| exp.refined_offsets(&cfg0, window(k))).into_iter().collect::<Option<_>>()?;
    let simulate_all = |cfg: &ModelConfig, u: &[Vec<f64>]| -> Option<Vec<Vec<f64>>> {
        par_map(exp.threads, &windows, |k| {
            let mut r = Vec::new();
            exp.simulate_offsets(cfg, window(k), &u[k], &mut r).map(|_| r)
        })
        .into_iter()
        .collect()
    };
    let total = |r: &[Vec<f64>], u: &[Vec<f64>]| -> f64 {
        r.iter().map(|x| dot(x, x)).sum::<f64>() + prior * u.iter().map(|x| dot(x, x)).sum::<f64>()
    };
    let mut r = simulate_all(&cfg0, &u)?;
    let mut cost = total(&r, &u);
    let linearise_all = |p: &[f64], u: &[Vec<f64>], r: &[Vec<f64>]| -> Option<Vec<Linearised>> {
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
            let mut jp = Vec::with_capacity(n);
            for (c, h) in &steps {
                let mut rq = Vec::new();
                exp.simulate_offsets(c, w, &u[k], &mut rq)?;
                jp.push(rq.iter().zip(&r[k]).map(|(a, b)| (a - b) / h).collect());
            }
            let ju = exp.offset_jacobian(&cfg, w, &u[k], &r[k])?;
            Some(Linearised { r: r[k].clone(), jp, ju })
        })
        .into_iter()
        .collect()
    };
    let mut lambda = INITIAL_DAMPING;
    let mut restarted = false;
    let mut iterations = 0;
    for it in 0..MAX_ITERATIONS {
        iterations = it + 1;
        let lins: Vec<(Linearised, Vec<f64>, Vec<usize>)> =
            linearise_all(&p, &u, &r)?.iter().zip(&u).map(|(lin, uk)| without_held(lin, uk, prior)).collect();
        let mut a = vec![vec![0.0; n]; n];
        let mut gp = vec![0.0; n];
        for (lin, _, _) in &lins {
            let jtj = gram(&lin.jp, &lin.jp);
            for i in 0..n {
                for j in 0..n {
                    a[i][j] += jtj[i][j];
                }
                gp[i] += dot(&lin.jp[i], &lin.r);
            }
        }
        let mut improved = false;
        for _ in 0..12 {
            // Reduced system for the parameter step: (A - sum B D^-1 B') dp = -gp + sum B D^-1 gu.
            let mut s = a.clone();
            for (i, row) in s.iter_mut().enumerate() {
                row[i] += lambda * a[i][i].max(1e-12 * (1.0 + a[i][i]));
            }
            let mut rhs: Vec<f64> = gp.iter().map(|g| -g).collect();
            let mut elims = Vec::with_capacity(lins.len());
            let mut singular = false;
            for (lin, uk, _) in &lins {
                let Some(Elimination { b, d_inv_bt, d_inv_gu }) = eliminate(lin, uk, prior, lambda) else {
                    singular = true;
                    break;
                };
                for i in 0..n {
                    for j in 0..n {
                        s[i][j] -= dot(&b[i], &d_inv_bt[j]);
                    }
                    rhs[i] += dot(&b[i], &d_inv_gu);
                }
                elims.push((d_inv_bt, d_inv_gu));
            }
            let dp = if singular { None } else { solve(&s, &rhs) };
            let Some(dp) = dp else {
                lambda *= 10.0;
                continue;
            };
            // Back substitution: du = -D^-1 gu - D^-1 B' dp.
            let q: Vec<f64> = p.iter().zip(&dp).enumerate().map(|(i, (a, d))| clamp(i, a + d)).collect();
            let uq: Vec<Vec<f64>> = elims
                .iter()
                .zip(&lins)
                .zip(&u)
                .map(|(((d_inv_bt, d_inv_gu), (_, _, free)), uk)| {
                    let mut next = uk.clone();
                    for (k, &c) in free.iter().enumerate() {
                        let du = -d_inv_gu[k] - (0..n).map(|i| d_inv_bt[i][k] * dp[i]).sum::<f64>();
                        next[c] = (uk[c] + du).clamp(-MAX_OFFSET, MAX_OFFSET);
                    }
                    next
                })
                .collect();
            match simulate_all(&configured(base, specs, &q), &uq) {
                Some(rq) if total(&rq, &uq) < cost => {
                    let new_cost = total(&rq, &uq);
                    improved = (cost - new_cost) / cost.max(1e-300) > MIN_IMPROVEMENT;
                    p = q;
                    u = uq;
                    r = rq;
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
    let (lins, free_u): (Vec<Linearised>, Vec<Vec<f64>>) = linearise_all(&p, &u, &r)?
        .iter()
        .zip(&u)
        .map(|(lin, uk)| {
            let (l, f, _) = without_held(lin, uk, prior);
            (l, f)
        })
        .unzip();
    let ci95 = confidence_intervals(&lins, &free_u, &p, prior);
    Some(FitResult {
        config: configured(base, specs, &p),
        names: specs.iter().map(|s| s.name).collect(),
        values: p,
        ci95,
        cost,
        iterations,
    })
}

/// 95 % intervals of the parameters, the window start states profiled out, with Student's t
/// quantile for `windows - parameters` degrees of freedom. The variance is the larger of two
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
fn confidence_intervals(lins: &[Linearised], u: &[Vec<f64>], p: &[f64], prior: f64) -> Vec<(f64, f64)> {
    let n = p.len();
    let unbounded = || p.iter().map(|_| (f64::NEG_INFINITY, f64::INFINITY)).collect();
    let mut h = vec![vec![0.0; n]; n];
    let mut shares = Vec::with_capacity(lins.len());
    for (lin, uk) in lins.iter().zip(u) {
        let Some(Elimination { b, d_inv_bt, d_inv_gu }) = eliminate(lin, uk, prior, 0.0) else { return unbounded() };
        let jtj = gram(&lin.jp, &lin.jp);
        let hw: Vec<Vec<f64>> =
            (0..n).map(|i| (0..n).map(|j| jtj[i][j] - dot(&b[i], &d_inv_bt[j])).collect()).collect();
        let score: Vec<f64> = (0..n).map(|i| dot(&lin.jp[i], &lin.r) - dot(&b[i], &d_inv_gu)).collect();
        for i in 0..n {
            for j in 0..n {
                h[i][j] += hw[i][j];
            }
        }
        shares.push((hw, score));
    }
    let g = shares.len();
    if g <= n + 1 {
        return unbounded();
    }
    let mut moves = Vec::with_capacity(g);
    for (hw, score) in &shares {
        let rest: Vec<Vec<f64>> = (0..n).map(|i| (0..n).map(|j| h[i][j] - hw[i][j]).collect()).collect();
        let Some(d) = solve(&rest, score) else { return unbounded() };
        moves.push(d);
    }
    let mean: Vec<f64> = (0..n).map(|i| moves.iter().map(|d| d[i]).sum::<f64>() / g as f64).collect();
    // Classical covariance s^2 H^-1 (residuals in noise units, white once the start states are
    // estimated): stable from record to record where the jackknife is noisy with few windows.
    let residuals: usize = lins.iter().map(|l| l.r.len()).sum();
    let unknowns = n + u.iter().map(Vec::len).sum::<usize>();
    let sse: f64 = lins.iter().map(|l| dot(&l.r, &l.r)).sum();
    let s2 = sse / (residuals.saturating_sub(unknowns)).max(1) as f64;
    let t = student_t_975((g - n) as f64);
    (0..n)
        .map(|i| {
            let jackknife = (g as f64 - 1.0) / g as f64 * moves.iter().map(|d| (d[i] - mean[i]).powi(2)).sum::<f64>();
            let mut e = vec![0.0; n];
            e[i] = 1.0;
            let classical = solve(&h, &e).map_or(f64::INFINITY, |c| s2 * c[i]);
            let half = t * jackknife.max(classical).sqrt();
            (p[i] - half, p[i] + half)
        })
        .collect()
}

/// The 97.5 % quantile of Student's t with `dof` degrees of freedom (Cornish-Fisher expansion
/// around the normal quantile; within 3e-3 of the exact value for dof >= 5).
pub fn student_t_975(dof: f64) -> f64 {
    let z: f64 = 1.959_963_984_540_054;
    let (z3, z5, z7) = (z.powi(3), z.powi(5), z.powi(7));
    z + (z3 + z) / (4.0 * dof)
        + (5.0 * z5 + 16.0 * z3 + 3.0 * z) / (96.0 * dof * dof)
        + (3.0 * z7 + 19.0 * z5 + 17.0 * z3 - 15.0 * z) / (384.0 * dof.powi(3))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_small_system() {
        let a = vec![vec![2.0, 1.0], vec![1.0, 3.0]];
        let x = solve(&a, &[3.0, 5.0]).unwrap();
        assert!((x[0] - 0.8).abs() < 1e-12 && (x[1] - 1.4).abs() < 1e-12);
    }

    #[test]
    fn t_quantiles_match_the_tables() {
        // Published two-sided 95 % critical values.
        for (dof, t) in [(5.0, 2.570582), (10.0, 2.228139), (30.0, 2.042272), (100.0, 1.983972)] {
            assert!((student_t_975(dof) - t).abs() < 3e-3, "dof {dof}: {} vs {t}", student_t_975(dof));
        }
    }
}
