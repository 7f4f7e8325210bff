//! Rail friction level: the paper's position-dependent curve plus an optional constant part.

/// Friction level between rail and cart, `Fs(x) = coulomb + F0 + a cos(k x) + b sin(k x)` [N]
/// when the paper curve is on, `coulomb` alone otherwise. The same level is used for sticking
/// (maximum static force) and sliding (kinetic force against the velocity), as in the paper.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RailFriction {
    /// Whether the paper's curve ("Uncertain System 1", section 5) is on.
    pub position_dependent: bool,
    /// Mean level `F0` [N].
    pub f0: f64,
    /// Cosine amplitude `a` [N].
    pub a: f64,
    /// Sine amplitude `b` [N].
    pub b: f64,
    /// Spatial frequency `k` [rad/m].
    pub k: f64,
    /// Constant Coulomb level added to the curve [N].
    pub coulomb: f64,
}

impl RailFriction {
    /// The curve fitted on the paper's rig: `11.1216 - 2.8256 cos(32.34 x) - 2.57 sin(32.34 x)` N.
    pub const PAPER: RailFriction =
        RailFriction { position_dependent: true, f0: 11.1216, a: -2.8256, b: -2.57, k: 32.34, coulomb: 0.0 };

    /// No rail friction at all.
    pub const NONE: RailFriction = RailFriction { position_dependent: false, ..Self::PAPER };

    /// Friction level at cart position `x` [m], in N.
    #[inline]
    pub fn level(&self, x: f64) -> f64 {
        if self.position_dependent {
            let (s, c) = (self.k * x).sin_cos();
            self.coulomb + self.f0 + self.a * c + self.b * s
        } else {
            self.coulomb
        }
    }

    /// Lowest level over all positions; a negative value is unphysical.
    pub fn min_level(&self) -> f64 {
        if self.position_dependent {
            self.coulomb + self.f0 - self.a.hypot(self.b)
        } else {
            self.coulomb
        }
    }

    /// True when friction can act anywhere on the rail (stick-slip logic is needed).
    pub fn is_active(&self) -> bool {
        if self.position_dependent {
            self.coulomb + self.f0 + self.a.hypot(self.b) > 0.0
        } else {
            self.coulomb > 0.0
        }
    }
}
