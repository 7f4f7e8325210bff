//! Equations of motion of the cart-pendulum.
//!
//! Generalised coordinates `q = (x, theta)`, Lagrangian with a point mass `m` at distance `L`
//! from the pivot (theta from the upright):
//!
//! ```text
//! [ M+m         m L cos(th) ] [x'' ]   [ Fc + m L th'^2 sin(th)    ]
//! [ m L cos(th) m L^2       ] [th''] = [ m g L sin(th) - c th'     ]
//! ```
//!
//! where `Fc` is the horizontal force on the cart (drive + rail) and `c th'` stands for the
//! pivot friction torque (viscous, optionally plus regularised Coulomb).
//! Eliminating `th''` gives eq. 3 of the paper for `c = 0` (checked in the tests against the
//! printed form and against finite differences of the energy).

use crate::friction::RailFriction;

/// Physical parameters of the plant, SI units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantParams {
    /// Cart mass `M` [kg].
    pub cart_mass: f64,
    /// Pendulum (point) mass `m` [kg].
    pub pendulum_mass: f64,
    /// Pivot to point-mass distance `L` [m].
    pub pendulum_length: f64,
    /// Gravitational acceleration `g` [m/s2].
    pub gravity: f64,
    /// Viscous friction between cart and rail `b` [N.s/m].
    pub cart_viscous_friction: f64,
    /// Viscous damping at the pivot `c` [N.m.s/rad].
    pub pivot_damping: f64,
    /// Dry (Coulomb) friction torque at the pivot `tau_c` [N.m], regularised as
    /// `tau_c * w / sqrt(w^2 + w_eps^2)`: the pendulum creeps instead of sticking exactly.
    pub pivot_coulomb_friction: f64,
    /// Regularisation rate `w_eps` of the pivot Coulomb friction [rad/s].
    pub pivot_friction_velocity: f64,
    /// The cart is clamped to the rail (it never moves; the rail takes any force).
    pub cart_fixed: bool,
    /// Dry friction between cart and rail.
    pub rail_friction: RailFriction,
}

impl PlantParams {
    /// The paper's Table 3 plant, without friction.
    pub const PAPER: PlantParams = PlantParams {
        cart_mass: 2.1,
        pendulum_mass: 0.65,
        pendulum_length: 0.3729,
        gravity: 9.81,
        cart_viscous_friction: 0.0,
        pivot_damping: 0.0,
        pivot_coulomb_friction: 0.0,
        pivot_friction_velocity: 1e-3,
        cart_fixed: false,
        rail_friction: RailFriction::NONE,
    };

    /// Friction torque at the pivot opposing the pendulum's rotation [N.m] (viscous + dry).
    #[inline]
    pub fn pivot_torque(&self, theta_dot: f64) -> f64 {
        let mut torque = self.pivot_damping * theta_dot;
        if self.pivot_coulomb_friction != 0.0 {
            let w = self.pivot_friction_velocity;
            torque += self.pivot_coulomb_friction * theta_dot / (theta_dot * theta_dot + w * w).sqrt();
        }
        torque
    }

    /// Mechanical energy [J] (kinetic + potential, zero potential at the pivot height).
    pub fn energy(&self, s: &State) -> f64 {
        let (m, mc, l, g) = (self.pendulum_mass, self.cart_mass, self.pendulum_length, self.gravity);
        let cos = s.theta.cos();
        0.5 * (mc + m) * s.x_dot * s.x_dot
            + m * l * cos * s.x_dot * s.theta_dot
            + 0.5 * m * l * l * s.theta_dot * s.theta_dot
            + m * g * l * cos
    }

    /// Accelerations `(x'', th'')` for a total horizontal force `cart_force` on the cart
    /// (drive, rail friction and viscous friction already summed).
    #[inline]
    pub fn accelerations(&self, theta: f64, theta_dot: f64, cart_force: f64) -> (f64, f64) {
        let (m, mc, l, g) = (self.pendulum_mass, self.cart_mass, self.pendulum_length, self.gravity);
        let (sin, cos) = theta.sin_cos();
        let pivot_torque_term = self.pivot_torque(theta_dot) / (m * l);
        let x_acc = (cart_force + m * l * theta_dot * theta_dot * sin - m * g * sin * cos
            + m * cos * pivot_torque_term)
            / (mc + m * sin * sin);
        let theta_acc = (g * sin - pivot_torque_term - cos * x_acc) / l;
        (x_acc, theta_acc)
    }

    /// Pendulum acceleration while the cart is held at rest (`x'' = 0`), and the horizontal
    /// force the rail must exert on the cart to hold it there against the drive force `force`.
    #[inline]
    pub fn held_cart(&self, theta: f64, theta_dot: f64, force: f64) -> (f64, f64) {
        let (m, l, g) = (self.pendulum_mass, self.pendulum_length, self.gravity);
        let (sin, cos) = theta.sin_cos();
        let theta_acc = (g * sin - self.pivot_torque(theta_dot) / (m * l)) / l;
        let holding_force = m * l * (cos * theta_acc - theta_dot * theta_dot * sin) - force;
        (theta_acc, holding_force)
    }
}

/// Plant state: cart position and velocity, pendulum angle (0 = upright) and rate.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct State {
    pub x: f64,
    pub x_dot: f64,
    pub theta: f64,
    pub theta_dot: f64,
}

impl State {
    pub fn to_array(self) -> [f64; 4] {
        [self.x, self.x_dot, self.theta, self.theta_dot]
    }
    pub fn from_array(a: [f64; 4]) -> Self {
        State { x: a[0], x_dot: a[1], theta: a[2], theta_dot: a[3] }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Eq. 3 of the paper as printed (frictionless, undamped).
    fn eq3(p: &PlantParams, th: f64, w: f64, f: f64) -> (f64, f64) {
        let (m, mc, l, g) = (p.pendulum_mass, p.cart_mass, p.pendulum_length, p.gravity);
        let d = mc + m * th.sin().powi(2);
        let xa = (-m * g * th.cos() * th.sin() + m * l * w * w * th.sin() + f) / d;
        let ta = ((mc + m) * g * th.sin() - m * l * w * w * th.cos() * th.sin() - th.cos() * f) / (d * l);
        (xa, ta)
    }

    #[test]
    fn matches_printed_eq3_without_damping() {
        let p = PlantParams::PAPER;
        for &(th, w, f) in &[(0.1, 0.0, 0.0), (1.2, -3.0, 7.5), (-2.9, 10.0, -40.0), (3.1, 0.3, 1.0)] {
            let (a1, b1) = p.accelerations(th, w, f);
            let (a2, b2) = eq3(&p, th, w, f);
            assert!((a1 - a2).abs() < 1e-12 && (b1 - b2).abs() < 1e-12, "{th} {w} {f}");
        }
    }

    /// Power balance: dE/dt = F x' - c th'^2, checked with a central difference of E along
    /// the exact accelerations. This checks the equations against the energy, independently
    /// of the way they were solved.
    #[test]
    fn energy_rate_equals_power_of_external_forces() {
        let p = PlantParams { pivot_damping: 0.07, cart_viscous_friction: 0.0, ..PlantParams::PAPER };
        let s = State { x: 0.2, x_dot: -0.4, theta: 0.9, theta_dot: 2.1 };
        let f = 3.3;
        let (xa, ta) = p.accelerations(s.theta, s.theta_dot, f);
        let e = 1e-6;
        let shift = |k: f64| State {
            x: s.x + k * e * s.x_dot,
            x_dot: s.x_dot + k * e * xa,
            theta: s.theta + k * e * s.theta_dot,
            theta_dot: s.theta_dot + k * e * ta,
        };
        let de = (p.energy(&shift(1.0)) - p.energy(&shift(-1.0))) / (2.0 * e);
        let power = f * s.x_dot - p.pivot_damping * s.theta_dot * s.theta_dot;
        assert!((de - power).abs() < 1e-7, "dE/dt {de} vs power {power}");
    }

    #[test]
    fn holding_force_makes_cart_acceleration_zero() {
        let p = PlantParams { pivot_damping: 0.02, ..PlantParams::PAPER };
        let (th, w, f) = (0.4, -1.3, 5.0);
        let (_, r) = p.held_cart(th, w, f);
        let (xa, _) = p.accelerations(th, w, f + r);
        assert!(xa.abs() < 1e-12, "{xa}");
    }
}
