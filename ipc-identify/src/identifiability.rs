//! Identifiability said plainly: which fitted parameters the data cannot separate, the
//! combination they do determine, and the experiment that would separate them.
//!
//! From the final fit's reduced information matrix `H` (window start states profiled out):
//! scaled to unit diagonal, its inverse is the parameters' correlation matrix. A pair with
//! |correlation| above [`CORRELATION_LIMIT`] is not separated by the record; the direction the
//! data do determine is the eigenvector of the pair's scaled information block with the larger
//! eigenvalue.

use crate::fit::FitResult;
use crate::model::ModelConfig;
use nalgebra::{DMatrix, SymmetricEigen};

/// |correlation| of two estimates above which the record does not separate them.
pub const CORRELATION_LIMIT: f64 = 0.99;

/// Eigenvalue of the unit-diagonal information matrix below which its direction is not
/// determined at all (a correlation of 1 - 1e-8 or closer).
const SINGULAR: f64 = 1e-8;

/// The two parameters with the largest shares in each singular direction of the scaled
/// information matrix.
pub fn singular_groups(information: &DMatrix<f64>) -> Vec<(usize, usize)> {
    let n = information.nrows();
    let d: Vec<f64> = (0..n).map(|i| information[(i, i)].max(0.0).sqrt()).collect();
    if d.iter().any(|v| v.is_nan() || *v <= 0.0) {
        return Vec::new();
    }
    let eig = SymmetricEigen::new(DMatrix::from_fn(n, n, |i, j| information[(i, j)] / (d[i] * d[j])));
    let mut out = Vec::new();
    for k in 0..n {
        if eig.eigenvalues[k] <= SINGULAR {
            let v = eig.eigenvectors.column(k);
            let mut idx: Vec<usize> = (0..n).collect();
            idx.sort_by(|&a, &b| v[b].abs().total_cmp(&v[a].abs()));
            let pair = (idx[0].min(idx[1]), idx[0].max(idx[1]));
            if !out.contains(&pair) {
                out.push(pair);
            }
        }
    }
    out
}

/// Two parameters the record does not separate.
#[derive(Clone, Debug, PartialEq)]
pub struct Confounded {
    pub parameters: (String, String),
    pub correlation: f64,
    /// The combination the record determines, in words with its value.
    pub determined: String,
    /// The experiment that would separate them.
    pub separate_by: String,
}

/// The parameters' correlation matrix from the information matrix (`None` when a parameter has
/// no information at all, or the matrix cannot be inverted even after scaling).
pub fn correlation_matrix(information: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = information.nrows();
    let d: Vec<f64> = (0..n).map(|i| information[(i, i)].max(0.0).sqrt()).collect();
    if d.iter().any(|v| v.is_nan() || *v <= 0.0) {
        return None;
    }
    let scaled = DMatrix::from_fn(n, n, |i, j| information[(i, j)] / (d[i] * d[j]));
    // Pseudo-inverse through the eigen-decomposition, without the singular directions (those
    // are reported by [`singular_groups`]; kept, they would make every parameter with a
    // small share in them look fully correlated).
    let eig = SymmetricEigen::new(scaled);
    let mut cov = DMatrix::zeros(n, n);
    for k in 0..n {
        if eig.eigenvalues[k] > SINGULAR {
            let v = eig.eigenvectors.column(k);
            cov += (v * v.transpose()) / eig.eigenvalues[k];
        }
    }
    let s: Vec<f64> = (0..n).map(|i| cov[(i, i)].sqrt()).collect();
    Some(DMatrix::from_fn(n, n, |i, j| cov[(i, j)] / (s[i] * s[j])))
}

fn pair_is(a: &str, b: &str, x: &str, y: &str) -> bool {
    (a == x && b == y) || (a == y && b == x)
}

/// What is determined and how to separate, for a known pair; a generic statement otherwise.
fn explain(a: &str, b: &str, fit: &FitResult, cfg: &ModelConfig, information: &DMatrix<f64>) -> (String, String) {
    let value = |n: &str| fit.names.iter().position(|x| *x == n).map(|i| fit.values[i]).or_else(|| cfg.get(n));
    if pair_is(a, b, "pendulum_length", "pendulum_inertia") {
        let (l, j, m) =
            (value("pendulum_length").unwrap(), value("pendulum_inertia").unwrap(), cfg.plant.pendulum_mass);
        return (
            format!(
                "only the equivalent length (J + m l^2)/(m l) = {:.4} m is determined (J = pendulum_inertia, l = \
                 pendulum_length, m = {m} kg)",
                (j + m * l * l) / (m * l)
            ),
            "move the cart: a forced cart feels the pendulum's mass moment m l, which a swing on a fixed pivot does \
             not show"
                .into(),
        );
    }
    let friction = ["cart_viscous_friction", "cart_coulomb_friction", "cart_stribeck_friction", "cart_quadratic_drag"];
    if friction.contains(&a) && friction.contains(&b) {
        return (
            format!("only the friction force at the speeds the cart ran is determined ({a} and {b} trade off)"),
            "a record in which the cart slows down, stops and reverses over a range of speeds (slower or stepped \
             drive commands), so that the force's dependence on the speed is seen"
                .into(),
        );
    }
    if [a, b].iter().all(|n| ["cart_constant_force", "cart_spring_rest_position", "friction_F0"].contains(n))
        || pair_is(a, b, "cart_constant_force", "cart_spring_rest_position")
    {
        return (
            format!("only their combined constant force is determined ({a} and {b} act alike)"),
            "a record at different mean cart positions with the spring's stiffness known, or fix one of them".into(),
        );
    }
    // Generic: the direction the pair's scaled information determines.
    let (ia, ib) = (fit.names.iter().position(|x| *x == a).unwrap(), fit.names.iter().position(|x| *x == b).unwrap());
    let (da, db) = (information[(ia, ia)].sqrt(), information[(ib, ib)].sqrt());
    let block = DMatrix::from_row_slice(
        2,
        2,
        &[1.0, information[(ia, ib)] / (da * db), information[(ia, ib)] / (da * db), 1.0],
    );
    let eig = SymmetricEigen::new(block);
    let k = if eig.eigenvalues[0] > eig.eigenvalues[1] { 0 } else { 1 };
    let (ca, cb) = (eig.eigenvectors[(0, k)] * da, eig.eigenvectors[(1, k)] * db);
    // In units of the larger coefficient: "a + r b = v", numbers as people read them.
    let (a, b, ca, cb, ia, ib) = if ca.abs() >= cb.abs() { (a, b, ca, cb, ia, ib) } else { (b, a, cb, ca, ib, ia) };
    let (r, combo) = (cb / ca, fit.values[ia] + cb / ca * fit.values[ib]);
    let sign = if r < 0.0 { "-" } else { "+" };
    let (r, combo) = (ipc_report::format::short(r.abs(), 3), ipc_report::format::short(combo, 4));
    (
        format!("only the combination {a} {sign} {r} × {b} = {combo} is determined"),
        format!("an experiment that excites {a} and {b} differently (other amplitudes, speeds or a moving cart)"),
    )
}

/// The pairs of the final fit that the record does not separate.
pub fn assess(fit: &FitResult, cfg: &ModelConfig) -> Vec<Confounded> {
    let h = &fit.information;
    let n = fit.names.len();
    if n < 2 || h.nrows() != n {
        return Vec::new();
    }
    let Some(c) = correlation_matrix(h) else { return Vec::new() };
    let singular = singular_groups(h);
    let mut out = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            let single = singular.contains(&(i, j));
            if single || c[(i, j)].abs() > CORRELATION_LIMIT {
                let correlation = if single { c[(i, j)].signum() } else { c[(i, j)] };
                let (a, b) = (fit.names[i], fit.names[j]);
                let (determined, separate_by) = explain(a, b, fit, cfg, h);
                out.push(Confounded {
                    parameters: (a.to_string(), b.to_string()),
                    correlation,
                    determined,
                    separate_by,
                });
            }
        }
    }
    out
}

/// One sentence per confounded pair.
pub fn sentence(pairs: &[Confounded]) -> String {
    pairs
        .iter()
        .map(|p| {
            format!(
                "The record does not separate {} and {} (correlation {:+.4}): {}; to separate them, {}.",
                p.parameters.0, p.parameters.1, p.correlation, p.determined, p.separate_by
            )
        })
        .collect::<Vec<_>>()
        .join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_singular_information_matrix_gives_correlation_one() {
        // Two columns of the Jacobian proportional: J = [u, 2u].
        let j = DMatrix::from_row_slice(3, 2, &[1.0, 2.0, 2.0, 4.0, -1.0, -2.0]);
        let c = correlation_matrix(&(j.transpose() * &j)).unwrap();
        assert!(c[(0, 1)].abs() > 0.999_999, "{c}");
        // Independent columns: the correlation of the least-squares estimates, by hand.
        let j = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 1.0, 1.0, 0.0, 1.0]);
        let h = j.transpose() * &j; // [[2,1],[1,2]] -> inverse [[2,-1],[-1,2]]/3 -> corr -1/2
        let c = correlation_matrix(&h).unwrap();
        assert!((c[(0, 1)] + 0.5).abs() < 1e-12, "{c}");
    }
}
