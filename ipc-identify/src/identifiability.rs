//! Identifiability said plainly: which fitted parameters the data cannot separate, the
//! combination they do determine, and the experiment that would separate them.
//!
//! From the final fit's reduced information matrix `H` (window start states profiled out):
//! scaled to unit diagonal, its inverse is the parameters' correlation matrix. A pair with
//! |correlation| above [`CORRELATION_LIMIT`] is not separated by the record unless both are
//! determined to within [`DETERMINED_WITHIN`] of their values all the same; the direction the
//! data do determine is the eigenvector of the pair's scaled information block with the larger
//! eigenvalue.

use crate::fit::{Covariance, FitResult};
use crate::model::ModelConfig;
use nalgebra::{DMatrix, SymmetricEigen};

/// |correlation| of two estimates above which the record may not separate them.
pub const CORRELATION_LIMIT: f64 = 0.99;
/// Half-width of a 95 % interval, relative to its value, within which a parameter is determined
/// whatever its correlations: a correlation says how far the pair trades off relative to what
/// each would be known to alone, not whether the record pins it. A rig's drive gain and cart
/// mass correlated at 0.991 were each known to 0.2 % (the interval is the marginal one, the
/// correlation counted), and calling them confounded rejected the model that was the truth.
pub const DETERMINED_WITHIN: f64 = 0.1;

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
    /// The fitted model the pair comes from (its values for a joint statement).
    pub config: ModelConfig,
    /// That fit's parameters and their covariance (the intervals of a joint statement's ratios).
    pub names: Vec<&'static str>,
    pub covariance: Option<Covariance>,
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
    if pair_is(a, b, "cart_constant_force", "cart_spring_rest_position") {
        // -k (x - x_rest) + F = -k x + (k x_rest + F): one constant force on every record.
        let (k, rest, force) = (
            value("cart_spring_stiffness").unwrap_or(cfg.plant.cart_spring_stiffness),
            value("cart_spring_rest_position").unwrap(),
            value("cart_constant_force").unwrap(),
        );
        return (
            format!(
                "only their combined constant force k x_rest + F = {} N is determined (k = cart_spring_stiffness, the \
                 spring pulls with -k (x - x_rest) + F = -k x + (k x_rest + F))",
                ipc_report::format::short(k * rest + force, 4)
            ),
            "fix one of them (e.g. cart_constant_force = 0 with --params) and the other is determined; no record \
             can, since they are the same force at every cart position"
                .into(),
        );
    }
    if [a, b].iter().all(|n| ["cart_constant_force", "cart_spring_rest_position", "friction_F0"].contains(n)) {
        return (
            format!("only their combined constant force is determined ({a} and {b} act alike)"),
            "a record at other mean cart positions or speeds, or fix one of them".into(),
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
            // Both known to within DETERMINED_WITHIN of their values: separated, correlated or not.
            let determined = |k: usize| {
                let (lo, hi) = fit.ci95.get(k).copied().unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
                0.5 * (hi - lo) <= DETERMINED_WITHIN * fit.values[k].abs()
            };
            if single || (c[(i, j)].abs() > CORRELATION_LIMIT && !(determined(i) && determined(j))) {
                let correlation = if single { c[(i, j)].signum() } else { c[(i, j)] };
                let (a, b) = (fit.names[i], fit.names[j]);
                let (determined, separate_by) = explain(a, b, fit, cfg, h);
                out.push(Confounded {
                    parameters: (a.to_string(), b.to_string()),
                    correlation,
                    determined,
                    separate_by,
                    config: fit.config,
                    names: fit.names.clone(),
                    covariance: fit.covariance.clone(),
                });
            }
        }
    }
    out
}

/// The drive's gain, the cart's mass and the rail's friction terms: in the cart's equation of
/// motion, `(M + m) x'' + m l (...) = gain u - friction(v)`, the record shows each of them only
/// per unit of moving mass, so where they are confounded they are one structure.
const DRIVE_AND_FRICTION: [&str; 7] = [
    "actuator_gain",
    "cart_mass",
    "cart_viscous_friction",
    "cart_coulomb_friction",
    "cart_quadratic_drag",
    "cart_stribeck_friction",
    "friction_F0",
];

/// Whether `pairs` all lie within the drive-and-friction structure ([`DRIVE_AND_FRICTION`]): the
/// drive's gain, the cart's mass and the rail's friction, fitted jointly. Such a candidate is
/// named with the statement of what the record determines of them ([`drive_and_friction`], or
/// the pair's combination) rather than left out for its correlations: the search would otherwise
/// take one member alone and make up for the others with whatever else is open, and subsets of
/// one rig's episodes would name different sets.
pub fn one_drive_structure(pairs: &[Confounded]) -> bool {
    !pairs.is_empty()
        && pairs.iter().flat_map(|p| [p.parameters.0.as_str(), p.parameters.1.as_str()]).all(|n| DRIVE_AND_FRICTION.contains(&n))
}

/// What one drive-or-friction parameter contributes per unit of moving mass, in words, with the
/// ratio's 95 % interval where the fit's covariance gives one (`pair`'s fit, delta method: the
/// ratio's gradient is 1/(M + m) in the parameter and -value/(M + m)^2 in the cart's mass when
/// that is fitted too).
fn per_mass(name: &str, value: f64, mass: f64, pair: &Confounded) -> Option<String> {
    let ratio = value / mass;
    let mut r = ipc_report::format::short(ratio, 4);
    let position = |n: &str| pair.names.iter().position(|x| *x == n);
    if let (Some(c), Some(i)) = (&pair.covariance, position(name)) {
        let mut gradient = vec![0.0; pair.names.len()];
        gradient[i] = 1.0 / mass;
        if let Some(k) = position("cart_mass") {
            gradient[k] = -value / (mass * mass);
        }
        let half = c.half_width(&gradient);
        if half.is_finite() {
            r = format!(
                "{r} [{}, {}]",
                ipc_report::format::short(ratio - half, 4),
                ipc_report::format::short(ratio + half, 4)
            );
        }
    }
    Some(match name {
        "actuator_gain" => format!("the drive delivers {r} m/s² per newton commanded"),
        "cart_viscous_friction" => format!("viscous friction decelerates the cart by {r} (m/s²) per m/s"),
        "cart_coulomb_friction" => format!("dry friction decelerates it by {r} m/s²"),
        "cart_quadratic_drag" => format!("drag decelerates it by {r} (m/s²) per (m/s)²"),
        "cart_stribeck_friction" => format!("the static friction excess is {r} m/s²"),
        "friction_F0" => format!("the rail friction's mean level is {r} m/s²"),
        _ => return None,
    })
}

/// The groups of parameters that the pairs connect (each pair's two names in one group), in the
/// order they first appear.
fn groups(pairs: &[Confounded]) -> Vec<Vec<usize>> {
    let mut group_of: Vec<usize> = (0..pairs.len()).collect();
    let shares = |a: &Confounded, b: &Confounded| {
        let (x, y) = (&a.parameters, &b.parameters);
        x.0 == y.0 || x.0 == y.1 || x.1 == y.0 || x.1 == y.1
    };
    // Few pairs: merge to a fixed point.
    loop {
        let mut changed = false;
        for i in 0..pairs.len() {
            for j in 0..pairs.len() {
                if group_of[i] != group_of[j] && shares(&pairs[i], &pairs[j]) {
                    let (keep, drop) = (group_of[i].min(group_of[j]), group_of[i].max(group_of[j]));
                    group_of.iter_mut().filter(|g| **g == drop).for_each(|g| *g = keep);
                    changed = true;
                }
            }
        }
        if !changed {
            break;
        }
    }
    let mut out: Vec<(usize, Vec<usize>)> = Vec::new();
    for (i, g) in group_of.iter().enumerate() {
        match out.iter_mut().find(|(k, _)| k == g) {
            Some((_, members)) => members.push(i),
            None => out.push((*g, vec![i])),
        }
    }
    out.into_iter().map(|(_, m)| m).collect()
}

/// One statement for a confounded drive-and-friction group of three or more parameters, or of
/// the drive's gain (or the mass) with a friction term: what the record determines per unit of
/// moving mass, and what would separate them. `None` for any other group.
pub fn drive_and_friction(pairs: &[&Confounded]) -> Option<String> {
    let mut names: Vec<&str> = Vec::new();
    for p in pairs {
        for n in [p.parameters.0.as_str(), p.parameters.1.as_str()] {
            if !names.contains(&n) {
                names.push(n);
            }
        }
    }
    if !names.iter().all(|n| DRIVE_AND_FRICTION.contains(n)) {
        return None;
    }
    // Only with the mass among them is it the scaling of the whole equation; the drive's gain
    // and a friction term at a known mass trade off through the record's excitation, and the
    // pair's own combination says more.
    if !names.contains(&"cart_mass") || names.len() < 2 {
        return None;
    }
    names.sort_by_key(|n| DRIVE_AND_FRICTION.iter().position(|d| d == n));
    // The values of the fit the strongest pair comes from.
    let strongest = pairs.iter().max_by(|a, b| a.correlation.abs().total_cmp(&b.correlation.abs())).unwrap();
    let cfg = &strongest.config;
    let mass = cfg.plant.cart_mass + cfg.plant.pendulum_mass;
    let determined: Vec<String> = names.iter().filter_map(|n| per_mass(n, cfg.get(n)?, mass, strongest)).collect();
    let listed = match names.len() {
        2 => format!("{} and {}", names[0], names[1]),
        k => format!("{} and {}", names[..k - 1].join(", "), names[k - 1]),
    };
    let friction_terms = names.iter().filter(|n| !["actuator_gain", "cart_mass"].contains(n)).count();
    let mut separate = "give the cart's weighed mass with --params, or add a known mass to the cart for one run"
        .to_string();
    if friction_terms >= 2 {
        separate += "; a run at another amplitude or with slower, stepped commands separates the friction terms from each other";
    }
    Some(format!(
        "The record does not separate {listed} (largest correlation {:+.4}): the cart's motion shows the drive and \
         the friction only per unit of moving mass (M + m = {} kg in this fit), so they are fitted jointly and what is \
         determined is{}: {}. To separate them, {separate}.",
        strongest.correlation,
        ipc_report::format::short(mass, 4),
        if determined.iter().any(|d| d.contains('[')) { " (with 95 % intervals)" } else { "" },
        determined.join("; ")
    ))
}

/// The record's identifiability in words: one statement per drive-and-friction group
/// ([`drive_and_friction`]), one sentence per other confounded pair.
pub fn sentence(pairs: &[Confounded]) -> String {
    let mut out = Vec::new();
    for group in groups(pairs) {
        let members: Vec<&Confounded> = group.iter().map(|&i| &pairs[i]).collect();
        if let Some(s) = drive_and_friction(&members) {
            out.push(s);
            continue;
        }
        for p in members {
            out.push(format!(
                "The record does not separate {} and {} (correlation {:+.4}): {}; to separate them, {}.",
                p.parameters.0, p.parameters.1, p.correlation, p.determined, p.separate_by
            ));
        }
    }
    out.join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pair(a: &str, b: &str, correlation: f64, config: ModelConfig) -> Confounded {
        Confounded {
            parameters: (a.into(), b.into()),
            correlation,
            determined: format!("pairwise {a} {b}"),
            separate_by: "x".into(),
            config,
            names: Vec::new(),
            covariance: None,
        }
    }

    /// Drive gain, mass and viscous friction confounded pairwise are one statement with the
    /// ratios per moving mass; a pair outside that structure keeps its own sentence.
    #[test]
    fn a_drive_and_friction_group_is_one_statement_per_unit_mass() {
        let mut cfg = ModelConfig::nominal();
        cfg.set("actuator_gain", 2.0).unwrap();
        cfg.set("cart_mass", 1.5).unwrap();
        cfg.set("cart_viscous_friction", 20.0).unwrap();
        let mass = 1.5 + cfg.plant.pendulum_mass;
        let pairs = vec![
            pair("actuator_gain", "cart_mass", 0.999, cfg),
            pair("cart_viscous_friction", "cart_mass", 0.998, cfg),
            pair("actuator_gain", "cart_viscous_friction", 0.997, cfg),
            pair("pendulum_length", "pendulum_inertia", -0.9995, cfg),
        ];
        let s = sentence(&pairs);
        assert_eq!(s.matches("The record does not separate").count(), 2, "{s}");
        assert!(s.contains("actuator_gain, cart_mass and cart_viscous_friction"), "{s}");
        let gain = ipc_report::format::short(2.0 / mass, 4);
        let viscous = ipc_report::format::short(20.0 / mass, 4);
        assert!(s.contains(&format!("the drive delivers {gain} m/s² per newton commanded")), "{s}");
        assert!(s.contains(&format!("decelerates the cart by {viscous} (m/s²) per m/s")), "{s}");
        assert!(!s.contains("pairwise actuator_gain"), "{s}");
        assert!(s.contains("pairwise pendulum_length pendulum_inertia"), "{s}");
        // Without the mass, the drive's gain and a friction term keep their pair's combination.
        let s = sentence(&pairs[2..3]);
        assert!(s.contains("pairwise actuator_gain cart_viscous_friction"), "{s}");
    }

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
