//! The damped (Levenberg-Marquardt) least-squares step shared by the identification's two
//! fits: the parameter fit ([`crate::fit`]), whose unknowns are a few model parameters common to
//! all training windows plus each window's start-state offsets, and the refinement of one
//! window's start state ([`crate::shooting`]), the same problem with no common parameters.
//!
//! The cost is `sum_k |r_k|^2 + prior |u_k|^2` over blocks (windows) `k`, linearised as
//! `r_k + Jp_k dp + Ju_k du_k`. Its normal equations have an arrow shape: the parameter block
//! `A = sum Jp_k' Jp_k`, coupled to each window's own block `D_k = Ju_k' Ju_k + prior I` by
//! `B_k = Jp_k' Ju_k` only. Each window's offsets are eliminated (Schur complement):
//! `(A - sum B D^-1 B') dp = -gp + sum B D^-1 gu`, then `du_k = -D_k^-1 (gu_k + B_k' dp)`, with
//! `gp = sum Jp' r`, `gu_k = Ju_k' r_k + prior u_k`. A step therefore costs small dense solves
//! per window, not one of the size of all unknowns.
//!
//! Damping (Marquardt): each diagonal element `d` of the normal matrix becomes
//! `d + lambda max(d, 1e-12 (1 + d))`; the floor keeps a parameter without effect solvable.
//! Every solve is a Cholesky factorisation of a symmetric positive definite matrix; a matrix
//! that is not (numerically) positive definite makes the step `None`, and the caller raises
//! the damping.

use nalgebra::{DMatrix, DVector};

/// One window of the problem, linearised at the current unknowns.
#[derive(Clone, Debug)]
pub struct Block {
    /// Residuals.
    pub r: DVector<f64>,
    /// Derivatives of the residuals with respect to the common parameters (one column each;
    /// no columns for a window-only problem).
    pub jp: DMatrix<f64>,
    /// Derivatives with respect to the window's own unknowns (one column each).
    pub ju: DMatrix<f64>,
    /// The window's own unknowns (the prior's mean is 0).
    pub u: DVector<f64>,
}

/// A window's share of the normal equations with its own unknowns eliminated.
#[derive(Clone, Debug)]
pub struct Reduced {
    /// `Jp'Jp`.
    pub jtj: DMatrix<f64>,
    /// `Jp'r`.
    pub gp: DVector<f64>,
    /// `B D^-1 B'`.
    pub bdb: DMatrix<f64>,
    /// `B D^-1 gu`.
    pub bdg: DVector<f64>,
    /// `D^-1 B'` (own unknowns x parameters), for the back substitution.
    pub d_inv_bt: DMatrix<f64>,
    /// `D^-1 gu`.
    pub d_inv_gu: DVector<f64>,
}

impl Reduced {
    /// The window's share of the reduced (Schur) information matrix, `Jp'Jp - B D^-1 B'`.
    pub fn information(&self) -> DMatrix<f64> {
        &self.jtj - &self.bdb
    }

    /// The window's reduced score (gradient of half the cost after elimination), `Jp'r - B D^-1 gu`.
    pub fn score(&self) -> DVector<f64> {
        &self.gp - &self.bdg
    }
}

/// Marquardt damping of the diagonal of a normal matrix.
fn damp(a: &mut DMatrix<f64>, lambda: f64) {
    for i in 0..a.nrows() {
        let d = a[(i, i)];
        a[(i, i)] = d + lambda * d.max(1e-12 * (1.0 + d));
    }
}

impl Block {
    /// The window's reduced terms, its own block `D` damped by `lambda`; `None` if `D` is not
    /// positive definite.
    pub fn reduce(&self, prior: f64, lambda: f64) -> Option<Reduced> {
        let (n, m) = (self.jp.ncols(), self.ju.ncols());
        let jtj = self.jp.tr_mul(&self.jp);
        let gp = self.jp.tr_mul(&self.r);
        if m == 0 {
            return Some(Reduced {
                jtj,
                gp,
                bdb: DMatrix::zeros(n, n),
                bdg: DVector::zeros(n),
                d_inv_bt: DMatrix::zeros(0, n),
                d_inv_gu: DVector::zeros(0),
            });
        }
        let mut d = self.ju.tr_mul(&self.ju);
        for k in 0..m {
            d[(k, k)] += prior;
        }
        damp(&mut d, lambda);
        let gu = self.ju.tr_mul(&self.r) + &self.u * prior;
        let d = d.cholesky()?;
        let b = self.jp.tr_mul(&self.ju);
        let d_inv_bt = d.solve(&b.transpose());
        let d_inv_gu = d.solve(&gu);
        Some(Reduced { bdb: &b * &d_inv_bt, bdg: &b * &d_inv_gu, jtj, gp, d_inv_bt, d_inv_gu })
    }
}

/// The damped Gauss-Newton step of all unknowns: the common parameters' `dp` (length `n`) and
/// each window's `du_k`; `None` if a system is not positive definite at this damping.
pub fn damped_step(blocks: &[Block], n: usize, prior: f64, lambda: f64) -> Option<(DVector<f64>, Vec<DVector<f64>>)> {
    let reduced: Vec<Reduced> = blocks.iter().map(|b| b.reduce(prior, lambda)).collect::<Option<_>>()?;
    let mut s = DMatrix::zeros(n, n);
    let mut rhs = DVector::zeros(n);
    for w in &reduced {
        s += &w.jtj;
        rhs -= &w.gp;
    }
    damp(&mut s, lambda);
    for w in &reduced {
        s -= &w.bdb;
        rhs += &w.bdg;
    }
    let dp = if n == 0 { DVector::zeros(0) } else { s.cholesky()?.solve(&rhs) };
    let du = reduced.iter().map(|w| -(&w.d_inv_gu + &w.d_inv_bt * &dp)).collect();
    Some((dp, du))
}

/// The decrease of the cost that the linearised blocks predict for the step `(dp, du)` (one
/// `du` per block): `sum_k |r_k|^2 + prior |u_k|^2 - |r_k + Jp_k dp + Ju_k du_k|^2 - prior
/// |u_k + du_k|^2`. A damped step's prediction falls as the damping grows, so once it is below
/// what would count as progress, no trial at this or a larger damping can be expected to make
/// any: the fits stop there rather than simulate trials that are rejected one after another
/// (a fit already at its optimum spent 12 trials, each simulating every window).
pub fn predicted_reduction(blocks: &[Block], dp: &DVector<f64>, du: &[DVector<f64>], prior: f64) -> f64 {
    blocks
        .iter()
        .zip(du)
        .map(|(b, du)| {
            let mut linear = b.r.clone();
            if b.jp.ncols() > 0 {
                linear += &b.jp * dp;
            }
            if b.ju.ncols() > 0 {
                linear += &b.ju * du;
            }
            let moved = &b.u + du;
            b.r.norm_squared() + prior * b.u.norm_squared() - linear.norm_squared() - prior * moved.norm_squared()
        })
        .sum()
}

/// Solve the symmetric positive definite system `a x = b` (Cholesky); `None` if `a` is not
/// positive definite.
pub fn solve_spd(a: DMatrix<f64>, b: &DVector<f64>) -> Option<DVector<f64>> {
    Some(a.cholesky()?.solve(b))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Residuals `y - X theta` of a linear model in 2 common parameters and, per window, one
    /// own offset and a prior: the step from zero must land on the joint least-squares optimum,
    /// solved here as one stacked problem (SVD).
    #[test]
    fn eliminated_step_equals_the_joint_least_squares_solution() {
        let prior: f64 = 0.3;
        let windows = 4;
        let rows = 6;
        let mut blocks = Vec::new();
        let mut stacked = DMatrix::zeros(windows * rows + windows, 2 + windows);
        let mut rhs = DVector::zeros(windows * rows + windows);
        for k in 0..windows {
            let jp = DMatrix::from_fn(rows, 2, |i, j| ((i * 7 + j * 3 + k) % 5) as f64 - 1.5 + 0.1 * j as f64);
            let ju = DMatrix::from_fn(rows, 1, |i, _| 1.0 + 0.2 * i as f64 - 0.1 * k as f64);
            let r = DVector::from_fn(rows, |i, _| ((i * 5 + k * 11) % 7) as f64 * 0.3 - 1.0);
            for i in 0..rows {
                stacked[(k * rows + i, 0)] = jp[(i, 0)];
                stacked[(k * rows + i, 1)] = jp[(i, 1)];
                stacked[(k * rows + i, 2 + k)] = ju[(i, 0)];
                rhs[k * rows + i] = -r[i];
            }
            // The prior as an extra residual sqrt(prior) (u + du).
            stacked[(windows * rows + k, 2 + k)] = f64::sqrt(prior);
            blocks.push(Block { r, jp, ju, u: DVector::zeros(1) });
        }
        let (dp, du) = damped_step(&blocks, 2, prior, 0.0).unwrap();
        let expected = stacked.svd(true, true).solve(&rhs, 1e-12).unwrap();
        for i in 0..2 {
            assert!((dp[i] - expected[i]).abs() < 1e-10, "dp {dp} vs {expected}");
        }
        for k in 0..windows {
            assert!((du[k][0] - expected[2 + k]).abs() < 1e-10, "du {k}: {} vs {}", du[k][0], expected[2 + k]);
        }
    }

    /// With no common parameters the step is the damped Gauss-Newton step of the window alone.
    #[test]
    fn window_only_step_is_the_damped_normal_equation_step() {
        let ju = DMatrix::from_row_slice(3, 2, &[1.0, 0.5, 0.0, 2.0, 1.0, -1.0]);
        let r = DVector::from_row_slice(&[0.3, -0.2, 0.1]);
        let u = DVector::from_row_slice(&[0.5, -1.0]);
        let (prior, lambda) = (0.1, 0.5);
        let block = Block { r: r.clone(), jp: DMatrix::zeros(3, 0), ju: ju.clone(), u: u.clone() };
        let (dp, du) = damped_step(&[block], 0, prior, lambda).unwrap();
        assert_eq!(dp.len(), 0);
        // (Ju'Ju + prior I) with its diagonal times (1 + lambda), against -(Ju'r + prior u).
        let mut a = ju.transpose() * &ju + DMatrix::identity(2, 2) * prior;
        for i in 0..2 {
            a[(i, i)] *= 1.0 + lambda;
        }
        let g = -(ju.transpose() * &r + &u * prior);
        let expected = a.lu().solve(&g).unwrap();
        assert!((&du[0] - &expected).norm() < 1e-14, "{} vs {expected}", du[0]);
    }

    /// On a linear problem the prediction is the true decrease, and the undamped step's
    /// prediction is at least any damped one's.
    #[test]
    fn the_predicted_reduction_is_the_decrease_of_a_linear_problem() {
        let jp = DMatrix::from_row_slice(4, 1, &[1.0, 2.0, -1.0, 0.5]);
        let ju = DMatrix::from_row_slice(4, 1, &[0.3, 0.0, 1.0, 1.0]);
        let r = DVector::from_row_slice(&[0.4, -0.3, 0.8, 0.1]);
        let u = DVector::from_row_slice(&[0.2]);
        let prior = 0.5;
        let block = Block { r: r.clone(), jp: jp.clone(), ju: ju.clone(), u: u.clone() };
        let cost = |dp: &DVector<f64>, du: &DVector<f64>| {
            (&r + &jp * dp + &ju * du).norm_squared() + prior * (&u + du).norm_squared()
        };
        let zero = (DVector::zeros(1), DVector::zeros(1));
        let mut last = f64::INFINITY;
        for lambda in [0.0, 1e-2, 1.0, 1e2] {
            let (dp, du) = damped_step(std::slice::from_ref(&block), 1, prior, lambda).unwrap();
            let predicted = predicted_reduction(std::slice::from_ref(&block), &dp, &du, prior);
            let actual = cost(&zero.0, &zero.1) - cost(&dp, &du[0]);
            assert!((predicted - actual).abs() < 1e-12, "lambda {lambda}: {predicted} vs {actual}");
            assert!(predicted > 0.0 && predicted <= last + 1e-15, "lambda {lambda}: {predicted} after {last}");
            last = predicted;
        }
    }

    #[test]
    fn an_indefinite_system_gives_no_step() {
        // A parameter column that duplicates another: Jp'Jp singular, no damping to fix it.
        let jp = DMatrix::from_row_slice(3, 2, &[1.0, 1.0, 2.0, 2.0, 3.0, 3.0]);
        let block =
            Block { r: DVector::from_row_slice(&[1.0, 0.0, 1.0]), jp, ju: DMatrix::zeros(3, 0), u: DVector::zeros(0) };
        assert!(damped_step(std::slice::from_ref(&block), 2, 0.0, 0.0).is_none());
        assert!(damped_step(&[block], 2, 0.0, 1e-3).is_some());
    }
}
