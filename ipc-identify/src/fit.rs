//! Levenberg-Marquardt least squares with bounds, and cluster-robust confidence intervals.

use crate::model::{ModelConfig, ParamSpec};
use crate::shooting::Experiment;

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

fn invert(a: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
    let n = a.len();
    let mut cols = Vec::with_capacity(n);
    for j in 0..n {
        let e: Vec<f64> = (0..n).map(|i| (i == j) as u8 as f64).collect();
        cols.push(solve(a, &e)?);
    }
    Some((0..n).map(|i| (0..n).map(|j| cols[j][i]).collect()).collect())
}

/// A fitted parameter vector.
#[derive(Clone, Debug, PartialEq)]
pub struct FitResult {
    pub config: ModelConfig,
    pub names: Vec<&'static str>,
    pub values: Vec<f64>,
    /// 95 % confidence interval of each value.
    pub ci95: Vec<(f64, f64)>,
    /// Training cost (sum of squared normalised residuals).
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

fn cost_of(r: &[f64]) -> f64 {
    r.iter().map(|x| x * x).sum()
}

/// Fit `specs` on the windows `train`, starting from `start`.
pub fn levenberg_marquardt(
    exp: &Experiment,
    base: &ModelConfig,
    specs: &[ParamSpec],
    start: &[f64],
    train: &[usize],
) -> Option<FitResult> {
    let n = specs.len();
    let clamp = |i: usize, v: f64| v.clamp(specs[i].min, specs[i].max);
    let mut p: Vec<f64> = start.iter().enumerate().map(|(i, v)| clamp(i, *v)).collect();
    let (mut r, mut blocks) = exp.residuals(&configured(base, specs, &p), train)?;
    let mut cost = cost_of(&r);
    let mut lambda = 1e-3;
    let mut iterations = 0;
    let mut jac: Vec<Vec<f64>> = Vec::new();
    for it in 0..40 {
        iterations = it + 1;
        // Forward-difference Jacobian, one column per parameter.
        jac.clear();
        for i in 0..n {
            let h = 1e-4 * specs[i].scale.max(p[i].abs() * 1e-2);
            let mut q = p.clone();
            // Step inwards at an upper bound.
            let h = if q[i] + h > specs[i].max { -h } else { h };
            q[i] += h;
            let (rq, _) = exp.residuals(&configured(base, specs, &q), train)?;
            jac.push(rq.iter().zip(&r).map(|(a, b)| (a - b) / h).collect());
        }
        let jtj: Vec<Vec<f64>> =
            (0..n).map(|a| (0..n).map(|b| jac[a].iter().zip(&jac[b]).map(|(x, y)| x * y).sum()).collect()).collect();
        let jtr: Vec<f64> = (0..n).map(|a| jac[a].iter().zip(&r).map(|(x, y)| x * y).sum()).collect();
        let mut improved = false;
        for _ in 0..12 {
            let mut m = jtj.clone();
            for (i, row) in m.iter_mut().enumerate() {
                row[i] += lambda * (jtj[i][i].max(1e-12 * (1.0 + jtj[i][i])));
            }
            let Some(delta) = solve(&m, &jtr.iter().map(|g| -g).collect::<Vec<_>>()) else {
                lambda *= 10.0;
                continue;
            };
            let q: Vec<f64> = p.iter().zip(&delta).enumerate().map(|(i, (a, d))| clamp(i, a + d)).collect();
            match exp.residuals(&configured(base, specs, &q), train) {
                Some((rq, bq)) if cost_of(&rq) < cost => {
                    let new_cost = cost_of(&rq);
                    let rel = (cost - new_cost) / cost.max(1e-300);
                    p = q;
                    r = rq;
                    blocks = bq;
                    cost = new_cost;
                    lambda = (lambda * 0.3).max(1e-9);
                    improved = rel > 1e-9;
                    break;
                }
                _ => lambda *= 10.0,
            }
        }
        if !improved {
            break;
        }
    }
    // Cluster-robust (sandwich) covariance with the windows as clusters: residuals inside a
    // window are correlated, windows are nearly independent.
    let jtj: Vec<Vec<f64>> =
        (0..n).map(|a| (0..n).map(|b| jac[a].iter().zip(&jac[b]).map(|(x, y)| x * y).sum()).collect()).collect();
    let mut meat = vec![vec![0.0; n]; n];
    let mut pos = 0;
    for b in &blocks {
        let g: Vec<f64> =
            (0..n).map(|a| jac[a][pos..pos + b].iter().zip(&r[pos..pos + b]).map(|(x, y)| x * y).sum()).collect();
        for a in 0..n {
            for c in 0..n {
                meat[a][c] += g[a] * g[c];
            }
        }
        pos += b;
    }
    let clusters = blocks.len() as f64;
    let correction = clusters / (clusters - n as f64).max(1.0);
    let ci95 = match invert(&jtj) {
        Some(inv) => (0..n)
            .map(|a| {
                let var: f64 = (0..n).map(|b| (0..n).map(|c| inv[a][b] * meat[b][c] * inv[c][a]).sum::<f64>()).sum();
                let half = 1.96 * (var.max(0.0) * correction).sqrt();
                (p[a] - half, p[a] + half)
            })
            .collect(),
        None => p.iter().map(|_| (f64::NEG_INFINITY, f64::INFINITY)).collect(),
    };
    Some(FitResult {
        config: configured(base, specs, &p),
        names: specs.iter().map(|s| s.name).collect(),
        values: p,
        ci95,
        cost,
        iterations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_small_system() {
        let a = vec![vec![2.0, 1.0], vec![1.0, 3.0]];
        let x = solve(&a, &[3.0, 5.0]).unwrap();
        assert!((x[0] - 0.8).abs() < 1e-12 && (x[1] - 1.4).abs() < 1e-12);
        let inv = invert(&a).unwrap();
        assert!((inv[0][0] - 0.6).abs() < 1e-12 && (inv[0][1] + 0.2).abs() < 1e-12);
    }
}
