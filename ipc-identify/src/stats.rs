//! Student's t distribution: its tail probability from the regularised incomplete beta
//! function, and its quantile, exact in closed form for 1 and 2 degrees of freedom and by
//! inverting the tail numerically for the rest (the intervals of a fit with few windows need
//! the exact quantile: an expansion around the normal one is 3 % too small at 2 degrees of
//! freedom).

use std::f64::consts::PI;

/// `ln Gamma(x)` for `x > 0` (Lanczos approximation, g = 7, 9 terms; relative error about
/// 1e-15), with the reflection formula below 1/2.
fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        return (PI / (PI * x).sin().abs()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let series = C[0] + (1..9).map(|i| C[i] / (x + i as f64)).sum::<f64>();
    let t = x + G + 0.5;
    0.5 * (2.0 * PI).ln() + (x + 0.5) * t.ln() - t + series.ln()
}

/// The continued fraction of the incomplete beta function (modified Lentz), converging fast
/// for `x < (a + 1) / (a + b + 2)`.
fn beta_fraction(a: f64, b: f64, x: f64) -> f64 {
    const TINY: f64 = 1e-300;
    let mut c = 1.0;
    let mut d = 1.0 - (a + b) * x / (a + 1.0);
    d = 1.0 / if d.abs() < TINY { TINY } else { d };
    let mut f = d;
    for m in 1..=500 {
        let m = m as f64;
        let even = m * (b - m) * x / ((a + 2.0 * m - 1.0) * (a + 2.0 * m));
        let odd = -(a + m) * (a + b + m) * x / ((a + 2.0 * m) * (a + 2.0 * m + 1.0));
        for coefficient in [even, odd] {
            d = 1.0 + coefficient * d;
            d = 1.0 / if d.abs() < TINY { TINY } else { d };
            c = 1.0 + coefficient / c;
            if c.abs() < TINY {
                c = TINY;
            }
            f *= c * d;
        }
        if (c * d - 1.0).abs() < 1e-16 {
            break;
        }
    }
    f
}

/// The regularised incomplete beta function `I_x(a, b)`, `a, b > 0`, `0 <= x <= 1`.
pub fn incomplete_beta(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let ln_front = ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln();
    if x < (a + 1.0) / (a + b + 2.0) {
        ln_front.exp() * beta_fraction(a, b, x) / a
    } else {
        1.0 - ln_front.exp() * beta_fraction(b, a, 1.0 - x) / b
    }
}

/// `P(T > t)` for Student's t with `dof > 0` degrees of freedom.
pub fn student_t_tail(t: f64, dof: f64) -> f64 {
    let half = 0.5 * incomplete_beta(0.5 * dof, 0.5, dof / (dof + t * t));
    if t >= 0.0 {
        half
    } else {
        1.0 - half
    }
}

/// Density of Student's t.
fn student_t_density(t: f64, dof: f64) -> f64 {
    (ln_gamma(0.5 * (dof + 1.0))
        - ln_gamma(0.5 * dof)
        - 0.5 * (dof * PI).ln()
        - 0.5 * (dof + 1.0) * (t * t / dof).ln_1p())
    .exp()
}

/// The `p` quantile of Student's t with `dof > 0` degrees of freedom (any real `dof`); NaN for
/// `p` outside (0, 1) or `dof <= 0`.
pub fn student_t_quantile(p: f64, dof: f64) -> f64 {
    if !(p > 0.0 && p < 1.0 && dof > 0.0) {
        return f64::NAN;
    }
    if p < 0.5 {
        return -student_t_quantile(1.0 - p, dof);
    }
    if dof == 1.0 {
        return (PI * (p - 0.5)).tan();
    }
    if dof == 2.0 {
        return (2.0 * p - 1.0) / (2.0 * p * (1.0 - p)).sqrt();
    }
    let q = 1.0 - p;
    // Bracket the root of tail(t) = q, then Newton steps (the tail is convex for t > 0, so
    // from the left they approach the root monotonically), bisecting whenever a step leaves
    // the bracket.
    let (mut lo, mut hi) = (0.0, 1.0);
    while student_t_tail(hi, dof) > q {
        lo = hi;
        hi *= 2.0;
        if !hi.is_finite() {
            return f64::INFINITY;
        }
    }
    let mut t = lo;
    for _ in 0..200 {
        let excess = student_t_tail(t, dof) - q;
        if excess > 0.0 {
            lo = t;
        } else {
            hi = t;
        }
        let newton = t + excess / student_t_density(t, dof);
        let next = if newton > lo && newton < hi { newton } else { 0.5 * (lo + hi) };
        if (next - t).abs() <= 4.0 * f64::EPSILON * next || hi - lo <= 4.0 * f64::EPSILON * hi {
            return next;
        }
        t = next;
    }
    t
}

/// The 97.5 % quantile of Student's t (the half-width factor of a two-sided 95 % interval).
pub fn student_t_975(dof: f64) -> f64 {
    student_t_quantile(0.975, dof)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_match_the_published_tables() {
        // Two-sided 95 % critical values (tables of Student's t, 7 significant digits).
        for (dof, t) in [
            (1.0, 12.706_20),
            (2.0, 4.302_653),
            (3.0, 3.182_446),
            (5.0, 2.570_582),
            (10.0, 2.228_139),
            (30.0, 2.042_272),
            (100.0, 1.983_972),
        ] {
            let got = student_t_975(dof);
            assert!((got - t).abs() < 6e-6 * t, "dof {dof}: {got} vs {t}");
        }
        // Other levels (one-sided 90 %, 95 %, 99.5 %).
        for (p, dof, t) in [(0.95, 5.0, 2.015_048), (0.995, 10.0, 3.169_273), (0.9, 30.0, 1.310_415)] {
            let got = student_t_quantile(p, dof);
            assert!((got - t).abs() < 6e-6 * t, "p {p}, dof {dof}: {got} vs {t}");
        }
        assert!((student_t_quantile(0.025, 10.0) + 2.228_139).abs() < 1e-5);
    }

    #[test]
    fn the_numerical_inverse_matches_the_closed_form_for_four_degrees_of_freedom() {
        // For 4 degrees of freedom: t = 2 sqrt(q - 1), q = cos(acos(sqrt(a)) / 3) / sqrt(a),
        // a = 4 p (1 - p). Not used by the quantile function, so it checks the tail and its
        // inversion.
        for p in [0.6, 0.75, 0.9, 0.975, 0.995, 0.9999] {
            let a: f64 = 4.0 * p * (1.0 - p);
            let q = (a.sqrt().acos() / 3.0).cos() / a.sqrt();
            let exact = 2.0 * (q - 1.0).sqrt();
            let got = student_t_quantile(p, 4.0);
            assert!((got - exact).abs() < 1e-11 * exact, "p {p}: {got} vs {exact}");
        }
    }

    #[test]
    fn the_tail_inverts_the_closed_forms_for_one_and_two_degrees_of_freedom() {
        for p in [0.55, 0.8, 0.975, 0.999] {
            for dof in [1.0, 2.0] {
                let t = student_t_quantile(p, dof);
                let tail = student_t_tail(t, dof);
                assert!((tail - (1.0 - p)).abs() < 1e-13, "dof {dof}, p {p}: tail {tail}");
            }
        }
    }

    /// `P(0 < T < t)` by quadrature, independent of the incomplete beta and of ln Gamma: with
    /// `t = sqrt(dof) tan(phi)` the density becomes `cos(phi)^(dof - 1)`, and with
    /// `phi = pi/2 (1 - w^2)` it is smooth at pi/2 too (for dof >= 1): Simpson's rule over `w`,
    /// normalised by the integral up to pi/2.
    fn central_probability_by_quadrature(t: f64, dof: f64) -> f64 {
        let g = |w: f64| (0.5 * PI * (1.0 - w * w)).cos().max(0.0).powf(dof - 1.0) * PI * w;
        let simpson = |a: f64, b: f64| {
            let n = 20_000;
            let h = (b - a) / n as f64;
            let inner: f64 = (1..n).map(|i| g(a + i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 }).sum();
            (g(a) + inner + g(b)) * h / 3.0
        };
        let w_t = (1.0 - 2.0 * (t / dof.sqrt()).atan() / PI).sqrt();
        0.5 * simpson(w_t, 1.0) / simpson(0.0, 1.0)
    }

    #[test]
    fn quantiles_for_non_integer_degrees_of_freedom_match_quadrature() {
        for dof in [1.5, 2.5, 3.3, 4.7, 7.5, 12.25, 48.6] {
            for p in [0.9, 0.975] {
                let t = student_t_quantile(p, dof);
                let central = central_probability_by_quadrature(t, dof);
                assert!((central - (p - 0.5)).abs() < 1e-9, "dof {dof}, p {p}: t {t}, P(0<T<t) {central}");
            }
            // Between its integer neighbours.
            let (below, above) = (student_t_975(dof.floor()), student_t_975(dof.ceil()));
            let t = student_t_975(dof);
            assert!(t < below && t > above, "dof {dof}: {t} not in ({above}, {below})");
        }
        // Below one degree of freedom (heavier tails than Cauchy's).
        assert!(student_t_975(0.5) > student_t_975(1.0));
        assert!((student_t_tail(student_t_975(0.5), 0.5) - 0.025).abs() < 1e-13);
    }

    #[test]
    fn invalid_arguments_give_nan() {
        assert!(student_t_quantile(1.0, 5.0).is_nan());
        assert!(student_t_quantile(0.975, 0.0).is_nan());
        assert!(student_t_quantile(f64::NAN, 5.0).is_nan());
    }
}
