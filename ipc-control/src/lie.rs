//! The output `y = h(x)` of eq. 8 and its Lie derivatives along the frictionless model written
//! with the virtual input `v` (eq. 5): `f = [x2, 0, x4, g sin x3 / L]`, `g = [0, 1, 0, -cos x3 / L]`.
//! Closed forms of eq. 9-14 with the corrections of NOTES.md (eq. 10: `x4^2`); checked against
//! finite differences of `h` along `f` and `g` in the tests.

/// The plant parameters a model-based controller uses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantModel {
    pub cart_mass: f64,
    pub pendulum_mass: f64,
    pub pendulum_length: f64,
    pub gravity: f64,
}

impl PlantModel {
    pub const PAPER: PlantModel =
        PlantModel { cart_mass: 2.1, pendulum_mass: 0.65, pendulum_length: 0.3729, gravity: 9.81 };
}

/// `y` and its derivatives (the neglected `L_g L_f^2 h v` term left out of `y3`), `f_z`, `g_z`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LieTerms {
    pub y: f64,
    pub y1: f64,
    pub y2: f64,
    pub y3: f64,
    /// `L_g L_f^2 h = -2 x4 tan x3`, the term eq. 11 neglects (reported, not used).
    pub lg_lf2_h: f64,
    pub f_z: f64,
    pub g_z: f64,
}

/// Evaluate at `x = [x1, x2, x3, x4]` (cart position, velocity, angle from upright, rate).
#[inline]
pub fn lie_terms(m: &PlantModel, x: [f64; 4]) -> LieTerms {
    let (l, g) = (m.pendulum_length, m.gravity);
    let [x1, x2, x3, x4] = x;
    let (sin, cos) = x3.sin_cos();
    let sec = 1.0 / cos;
    let tan = sin * sec;
    let sec2 = sec * sec;
    let sec3 = sec2 * sec;
    let x4_2 = x4 * x4;
    LieTerms {
        y: x1 + l * (tan + sec).ln(),
        y1: x2 + l * x4 * sec,
        y2: tan * (g + l * x4_2 * sec),
        y3: (2.0 * sec3 - sec) * l * x4_2 * x4 + (3.0 * g * sec2 - 2.0 * g) * x4,
        lg_lf2_h: -2.0 * x4 * tan,
        f_z: l * x4_2 * x4_2 * (6.0 * sin * sec2 * sec2 - sin * sec2)
            + 6.0 * g * sin * sec3 * x4_2
            + 3.0 * x4_2 * (2.0 * g * sin * sec3 - g * sin * sec)
            + g * sin / l * (3.0 * g * sec2 - 2.0 * g),
        g_z: -6.0 * x4_2 * sec2 + 3.0 * x4_2 - 3.0 * g / (l * cos) + 2.0 * g * cos / l,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Directional derivative of `phi` along `field` at `x`, central differences.
    fn lie(phi: &dyn Fn([f64; 4]) -> f64, field: &dyn Fn([f64; 4]) -> [f64; 4], x: [f64; 4], e: f64) -> f64 {
        let d = field(x);
        let shift = |k: f64| [x[0] + k * e * d[0], x[1] + k * e * d[1], x[2] + k * e * d[2], x[3] + k * e * d[3]];
        (phi(shift(1.0)) - phi(shift(-1.0))) / (2.0 * e)
    }

    #[test]
    fn closed_forms_match_finite_differences_of_h() {
        let m = PlantModel::PAPER;
        let (l, g) = (m.pendulum_length, m.gravity);
        let f = move |x: [f64; 4]| [x[1], 0.0, x[3], g * x[2].sin() / l];
        let gv = move |x: [f64; 4]| [0.0, 1.0, 0.0, -x[2].cos() / l];
        // h alone, then each level built numerically from the closed form one level down: this
        // checks every printed formula (as corrected) against the definition of a Lie derivative.
        let h = move |x: [f64; 4]| x[0] + l * (x[2].tan() + 1.0 / x[2].cos()).ln();
        let e = 1e-6;
        for x in [[0.7, 0.0, 0.1396, 0.0], [0.1, -0.3, -0.4, 1.7], [-0.5, 0.8, 0.9, -2.5], [0.0, 0.0, 0.02, 0.3]] {
            let t = lie_terms(&m, x);
            let y1 = |x| lie_terms(&m, x).y1;
            let y2 = |x| lie_terms(&m, x).y2;
            let y3 = |x| lie_terms(&m, x).y3;
            let checks = [
                ("y", t.y, h(x)),
                ("L_f h", t.y1, lie(&h, &f, x, e)),
                ("L_g h", 0.0, lie(&h, &gv, x, e)),
                ("L_f^2 h", t.y2, lie(&y1, &f, x, e)),
                ("L_g L_f h", 0.0, lie(&y1, &gv, x, e)),
                ("L_f^3 h", t.y3, lie(&y2, &f, x, e)),
                ("L_g L_f^2 h", t.lg_lf2_h, lie(&y2, &gv, x, e)),
                ("f_z = L_f^4 h", t.f_z, lie(&y3, &f, x, e)),
                ("g_z = L_g L_f^3 h", t.g_z, lie(&y3, &gv, x, e)),
            ];
            for (name, closed, numeric) in checks {
                assert!(
                    (closed - numeric).abs() <= 1e-6 * (1.0 + numeric.abs()),
                    "{name} at {x:?}: closed form {closed}, finite difference {numeric}"
                );
            }
        }
    }

    #[test]
    fn g_z_is_negative_near_the_upright() {
        let m = PlantModel::PAPER;
        let t = lie_terms(&m, [0.0; 4]);
        assert!((t.g_z + m.gravity / m.pendulum_length).abs() < 1e-12, "g_z(0) = {}", t.g_z);
    }
}
