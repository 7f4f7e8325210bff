//! Equations of motion of the cart-pendulum.
//!
//! Generalised coordinates `q = (x, theta)` (theta from the upright). The pendulum has mass `m`,
//! its centre of mass at distance `l` (`pendulum_length`) from the pivot and inertia `J`
//! (`pendulum_inertia`) about that centre of mass; `J = 0` is the paper's point mass. With the
//! cart mass `M` and the inertia about the pivot `I = J + m l^2`, the Lagrangian
//!
//! ```text
//! T = 1/2 (M+m) x'^2 + m l cos(th) x' th' + 1/2 I th'^2
//! V = m g l cos(th) + 1/2 k (x - x_rest)^2
//! ```
//!
//! gives (Euler-Lagrange, generalised forces on the right)
//!
//! ```text
//! [ M+m         m l cos(th) ] [x'' ]   [ Fc + m l th'^2 sin(th) ]
//! [ m l cos(th) I           ] [th''] = [ m g l sin(th) - tau    ]
//! ```
//!
//! where `Fc` is the horizontal force on the cart other than the spring's (drive, rail friction,
//! viscous and quadratic drag, constant force; the spring `-k (x - x_rest)` comes from `V` and is
//! added to `Fc` in the code) and `tau` the pivot torque opposing the rotation (viscous,
//! regularised Coulomb, quadratic drag). For `J = 0`, eliminating `th''` gives eq. 3 of the paper
//! (checked in the tests against the printed form; the general form against finite differences
//! of this Lagrangian in `tests/physics_extended.rs`).

use crate::friction::RailFriction;

/// Physical parameters of the plant, SI units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantParams {
    /// Cart mass `M` [kg].
    pub cart_mass: f64,
    /// Pendulum mass `m` [kg].
    pub pendulum_mass: f64,
    /// Distance `l` from the pivot to the pendulum's centre of mass [m] (for the paper's point
    /// mass, the pivot-to-mass distance `L`).
    pub pendulum_length: f64,
    /// Inertia `J` of the pendulum about its centre of mass [kg.m2]; 0 = point mass. A uniform
    /// rod of length `L_rod`: `pendulum_length = L_rod/2`, `pendulum_inertia = m L_rod^2 / 12`.
    pub pendulum_inertia: f64,
    /// Gravitational acceleration `g` [m/s2].
    pub gravity: f64,
    /// Viscous friction between cart and rail `b` [N.s/m].
    pub cart_viscous_friction: f64,
    /// Quadratic (air) drag on the cart `c_x`: force `-c_x |x'| x'` [N.s2/m2].
    pub cart_quadratic_drag: f64,
    /// Stiffness `k` of a spring pulling the cart to `cart_spring_rest_position`: force
    /// `-k (x - x_rest)` [N/m].
    pub cart_spring_stiffness: f64,
    /// Rest position `x_rest` of the cart spring [m].
    pub cart_spring_rest_position: f64,
    /// Constant force on the cart towards `+x` (tilted rail, cable drag) [N].
    pub cart_constant_force: f64,
    /// Stribeck friction `F_s`: static friction above the kinetic level `F_k` of `rail_friction`
    /// [N]. Sliding friction has magnitude `F_k + F_s exp(-(v/v_s)^2)`; the cart sticks while the
    /// holding force is at most `F_k + F_s`.
    pub cart_stribeck_friction: f64,
    /// Stribeck velocity `v_s` of that decay [m/s].
    pub cart_stribeck_velocity: f64,
    /// Viscous damping at the pivot `c` [N.m.s/rad].
    pub pivot_damping: f64,
    /// Dry (Coulomb) friction torque at the pivot `tau_c` [N.m], regularised as
    /// `tau_c * w / sqrt(w^2 + w_eps^2)`: the pendulum creeps instead of sticking exactly.
    pub pivot_coulomb_friction: f64,
    /// Regularisation rate `w_eps` of the pivot Coulomb friction [rad/s].
    pub pivot_friction_velocity: f64,
    /// Quadratic (air) drag of the pendulum `c_th`: torque `-c_th |w| w` at the pivot [N.m.s2].
    pub pendulum_quadratic_drag: f64,
    /// The cart is clamped to the rail (it never moves; the rail takes any force).
    pub cart_fixed: bool,
    /// Dry friction between cart and rail (the kinetic level `F_k`).
    pub rail_friction: RailFriction,
}

impl PlantParams {
    /// The paper's Table 3 plant, without friction. Every effect beyond the paper is off.
    pub const PAPER: PlantParams = PlantParams {
        cart_mass: 2.1,
        pendulum_mass: 0.65,
        pendulum_length: 0.3729,
        pendulum_inertia: 0.0,
        gravity: 9.81,
        cart_viscous_friction: 0.0,
        cart_quadratic_drag: 0.0,
        cart_spring_stiffness: 0.0,
        cart_spring_rest_position: 0.0,
        cart_constant_force: 0.0,
        cart_stribeck_friction: 0.0,
        cart_stribeck_velocity: 0.01,
        pivot_damping: 0.0,
        pivot_coulomb_friction: 0.0,
        pivot_friction_velocity: 1e-3,
        pendulum_quadratic_drag: 0.0,
        cart_fixed: false,
        rail_friction: RailFriction::NONE,
    };

    /// Friction torque at the pivot opposing the pendulum's rotation [N.m] (viscous + dry +
    /// quadratic drag).
    #[inline]
    pub fn pivot_torque(&self, theta_dot: f64) -> f64 {
        let mut torque = self.pivot_damping * theta_dot;
        if self.pivot_coulomb_friction != 0.0 {
            let w = self.pivot_friction_velocity;
            torque += self.pivot_coulomb_friction * theta_dot / (theta_dot * theta_dot + w * w).sqrt();
        }
        // Each optional term only when on, so that the default plant computes exactly as before.
        if self.pendulum_quadratic_drag != 0.0 {
            torque += self.pendulum_quadratic_drag * theta_dot.abs() * theta_dot;
        }
        torque
    }

    /// Forces on the cart that do not depend on its velocity, besides the rail [N]: the drive
    /// `drive`, the spring and the constant force. This is what static friction must hold.
    #[inline]
    pub fn applied_cart_force(&self, x: f64, drive: f64) -> f64 {
        let mut f = drive;
        if self.cart_spring_stiffness != 0.0 {
            f -= self.cart_spring_stiffness * (x - self.cart_spring_rest_position);
        }
        if self.cart_constant_force != 0.0 {
            f += self.cart_constant_force;
        }
        f
    }

    /// Whether any dry friction can act between rail and cart (stick-slip logic is needed).
    #[inline]
    pub fn dry_friction_active(&self) -> bool {
        self.rail_friction.is_active() || self.cart_stribeck_friction > 0.0
    }

    /// Largest holding force static friction gives at `x`: `F_k(x) + F_s` [N].
    #[inline]
    pub fn static_friction_level(&self, x: f64) -> f64 {
        let level = self.rail_friction.level(x);
        if self.cart_stribeck_friction != 0.0 {
            level + self.cart_stribeck_friction
        } else {
            level
        }
    }

    /// Magnitude of the dry friction while sliding at `v`: `F_k(x) + F_s exp(-(v/v_s)^2)` [N].
    /// It tends to the static level as `v -> 0`, so sticking and sliding join continuously.
    #[inline]
    pub fn sliding_friction_level(&self, x: f64, v: f64) -> f64 {
        let level = self.rail_friction.level(x);
        if self.cart_stribeck_friction != 0.0 {
            let r = v / self.cart_stribeck_velocity;
            level + self.cart_stribeck_friction * (-r * r).exp()
        } else {
            level
        }
    }

    /// Velocity-dependent rail force on a sliding cart in direction `d` (`0` on a frictionless
    /// rail): dry (Coulomb/paper curve + Stribeck) plus viscous friction [N]. Drag excluded.
    #[inline]
    pub fn rail_force(&self, d: f64, x: f64, v: f64) -> f64 {
        -d * self.sliding_friction_level(x, v) - self.cart_viscous_friction * v
    }

    /// Quadratic air drag on the cart at velocity `v` [N].
    #[inline]
    pub fn cart_drag(&self, v: f64) -> f64 {
        if self.cart_quadratic_drag != 0.0 {
            -self.cart_quadratic_drag * v.abs() * v
        } else {
            0.0
        }
    }

    /// Total horizontal force on a cart sliding in direction `d`, for the drive force `drive` [N].
    #[inline]
    pub fn sliding_cart_force(&self, d: f64, x: f64, v: f64, drive: f64) -> f64 {
        let rail = self.rail_force(d, x, v);
        let total = self.applied_cart_force(x, drive) + rail;
        if self.cart_quadratic_drag != 0.0 {
            total + self.cart_drag(v)
        } else {
            total
        }
    }

    /// Inertia of the pendulum about the pivot, `J + m l^2` [kg.m2].
    #[inline]
    pub fn pivot_inertia(&self) -> f64 {
        self.pendulum_inertia + self.pendulum_mass * self.pendulum_length * self.pendulum_length
    }

    /// Mechanical energy [J]: kinetic + gravitational (zero at the pivot height) + spring. The
    /// constant force is an external force, not part of it.
    pub fn energy(&self, s: &State) -> f64 {
        let (m, mc, l, g) = (self.pendulum_mass, self.cart_mass, self.pendulum_length, self.gravity);
        let cos = s.theta.cos();
        let stretch = s.x - self.cart_spring_rest_position;
        0.5 * (mc + m) * s.x_dot * s.x_dot
            + m * l * cos * s.x_dot * s.theta_dot
            + 0.5 * m * l * l * s.theta_dot * s.theta_dot
            + 0.5 * self.pendulum_inertia * s.theta_dot * s.theta_dot
            + m * g * l * cos
            + 0.5 * self.cart_spring_stiffness * stretch * stretch
    }

    /// Accelerations `(x'', th'')` for a total horizontal force `cart_force` on the cart
    /// (drive, rail friction, drag, spring and constant force already summed).
    #[inline]
    pub fn accelerations(&self, theta: f64, theta_dot: f64, cart_force: f64) -> (f64, f64) {
        let (m, mc, l, g) = (self.pendulum_mass, self.cart_mass, self.pendulum_length, self.gravity);
        let (sin, cos) = theta.sin_cos();
        if self.pendulum_inertia == 0.0 {
            // The point mass, in the form that reproduces eq. 3 (kept as it was, bit for bit).
            let pivot_torque_term = self.pivot_torque(theta_dot) / (m * l);
            let x_acc = (cart_force + m * l * theta_dot * theta_dot * sin - m * g * sin * cos
                + m * cos * pivot_torque_term)
                / (mc + m * sin * sin);
            let theta_acc = (g * sin - pivot_torque_term - cos * x_acc) / l;
            return (x_acc, theta_acc);
        }
        // Second row: th'' = (m g l sin - tau - m l cos x'') / I; substituted into the first.
        let inertia = self.pivot_inertia();
        let ml = m * l;
        let gravity_torque = ml * g * sin - self.pivot_torque(theta_dot);
        let x_acc = (cart_force + ml * theta_dot * theta_dot * sin - ml * cos * gravity_torque / inertia)
            / (mc + m - ml * ml * cos * cos / inertia);
        let theta_acc = (gravity_torque - ml * cos * x_acc) / inertia;
        (x_acc, theta_acc)
    }

    /// Pendulum acceleration while the cart is held at rest (`x'' = 0`), and the horizontal
    /// force the rail must exert on the cart to hold it there against `force`, the sum of the
    /// other velocity-independent forces ([`PlantParams::applied_cart_force`]).
    #[inline]
    pub fn held_cart(&self, theta: f64, theta_dot: f64, force: f64) -> (f64, f64) {
        let (m, l, g) = (self.pendulum_mass, self.pendulum_length, self.gravity);
        let (sin, cos) = theta.sin_cos();
        let theta_acc = if self.pendulum_inertia == 0.0 {
            (g * sin - self.pivot_torque(theta_dot) / (m * l)) / l
        } else {
            (m * g * l * sin - self.pivot_torque(theta_dot)) / self.pivot_inertia()
        };
        let holding_force = m * l * (cos * theta_acc - theta_dot * theta_dot * sin) - force;
        (theta_acc, holding_force)
    }

    /// Change of the pendulum rate for an impulse on the cart that changes its velocity by
    /// `dv`: the second row of the mass matrix carries no impulse, `m l cos dv + I d(th') = 0`.
    #[inline]
    pub fn theta_dot_jump(&self, theta: f64, dv: f64) -> f64 {
        if self.pendulum_inertia == 0.0 {
            -theta.cos() * dv / self.pendulum_length
        } else {
            -self.pendulum_mass * self.pendulum_length * theta.cos() * dv / self.pivot_inertia()
        }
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
