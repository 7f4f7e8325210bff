//! The numeric physical parameters of the plant and its drive, listed once.
//!
//! Each row of [`PARAMETERS`] gives a parameter's name (the plant FMU's variable name), unit
//! (the FMU's unit string), admissible range, a short description and the field it lives in.
//! Setting and reading parameters by name ([`PlantParams::field_mut`],
//! [`ActuatorParams::field_mut`], [`PhysicalParams::field_mut`]), their range checks
//! ([`check_range`], [`check_plant`], [`ActuatorParams::check`]) and the name lists of the
//! tools that set parameters by name (the rig emulator, identification) all read this table,
//! so adding a parameter is one field and one row.
//!
//! Only numbers that describe the physics are here: switches (`friction_model`, `cart_fixed`,
//! `end_stops`), the initial state, the sensor model and the integrator tolerance are not.

use crate::actuator::ActuatorParams;
use crate::dynamics::PlantParams;

/// A parameter value that makes no physical sense, with what is wrong.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{parameter}: {message}")]
pub struct ParameterError {
    /// Name of the offending parameter (as the FMU calls it).
    pub parameter: &'static str,
    pub message: String,
}

impl ParameterError {
    pub fn new(parameter: &'static str, message: impl Into<String>) -> ParameterError {
        ParameterError { parameter, message: message.into() }
    }
}

/// One end of a parameter's admissible range. Every parameter must also be finite.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Bound {
    /// No limit on this side (other than being finite).
    Unbounded,
    /// The value itself is allowed.
    Closed(f64),
    /// Only values strictly beyond it are allowed (a mass of 0 is not a mass).
    Open(f64),
}

/// Admissible values `min .. max` of a parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    pub min: Bound,
    pub max: Bound,
}

impl Range {
    const FINITE: Range = Range { min: Bound::Unbounded, max: Bound::Unbounded };
    const POSITIVE: Range = Range { min: Bound::Open(0.0), max: Bound::Unbounded };
    const NON_NEGATIVE: Range = Range { min: Bound::Closed(0.0), max: Bound::Unbounded };

    /// Whether `value` lies in the range (NaN and infinities never do).
    pub fn contains(&self, value: f64) -> bool {
        let above = match self.min {
            Bound::Unbounded => true,
            Bound::Closed(a) => value >= a,
            Bound::Open(a) => value > a,
        };
        let below = match self.max {
            Bound::Unbounded => true,
            Bound::Closed(b) => value <= b,
            Bound::Open(b) => value < b,
        };
        value.is_finite() && above && below
    }

    /// The range in words, with the unit: "a finite value > 0 kg", "in [0, 10] s".
    fn describe(&self, unit: &str) -> String {
        // A dimensionless parameter ("1") gets no unit in the text.
        let unit = if unit == "1" { String::new() } else { format!(" {unit}") };
        let lower = |b: Bound| match b {
            Bound::Closed(a) => Some(('[', ">=", a)),
            Bound::Open(a) => Some(('(', ">", a)),
            Bound::Unbounded => None,
        };
        let upper = |b: Bound| match b {
            Bound::Closed(a) => Some((']', "<=", a)),
            Bound::Open(a) => Some((')', "<", a)),
            Bound::Unbounded => None,
        };
        match (lower(self.min), upper(self.max)) {
            (None, None) => "finite".to_string(),
            (Some((_, op, a)), None) | (None, Some((_, op, a))) => format!("a finite value {op} {a}{unit}"),
            (Some((open, _, a)), Some((close, _, b))) => format!("in {open}{a}, {b}{close}{unit}"),
        }
    }
}

/// Where a parameter's value lives.
#[derive(Clone, Copy)]
pub enum Field {
    Plant(fn(&mut PlantParams) -> &mut f64),
    Actuator(fn(&mut ActuatorParams) -> &mut f64),
}

/// One physical parameter.
#[derive(Clone, Copy)]
pub struct Parameter {
    /// The plant FMU's variable name.
    pub name: &'static str,
    /// The plant FMU's unit string ("1" for dimensionless).
    pub unit: &'static str,
    pub range: Range,
    pub description: &'static str,
    pub field: Field,
}

impl std::fmt::Debug for Parameter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Parameter")
            .field("name", &self.name)
            .field("unit", &self.unit)
            .field("range", &self.range)
            .finish_non_exhaustive()
    }
}

impl Parameter {
    /// `Ok` if `value` is admissible, else the error naming this parameter.
    pub fn check(&self, value: f64) -> Result<(), ParameterError> {
        check_range(self, value)
    }

    /// Whether it is a field of [`PlantParams`] (else of [`ActuatorParams`]).
    pub fn is_plant(&self) -> bool {
        matches!(self.field, Field::Plant(_))
    }
}

/// `Ok` if `value` lies in `parameter`'s range, else an error naming the parameter, its range
/// and the value ("cart_mass: must be a finite value > 0 kg, got -1").
pub fn check_range(parameter: &Parameter, value: f64) -> Result<(), ParameterError> {
    if parameter.range.contains(value) {
        Ok(())
    } else {
        let two_sided =
            !matches!(parameter.range.min, Bound::Unbounded) && !matches!(parameter.range.max, Bound::Unbounded);
        let must = if two_sided { "must lie" } else { "must be" };
        Err(ParameterError::new(
            parameter.name,
            format!("{must} {}, got {value}", parameter.range.describe(parameter.unit)),
        ))
    }
}

macro_rules! plant {
    ($($path:ident).+) => {
        Field::Plant(|p: &mut PlantParams| &mut p.$($path).+)
    };
}
macro_rules! actuator {
    ($field:ident) => {
        Field::Actuator(|a: &mut ActuatorParams| &mut a.$field)
    };
}

/// The table. Units and names are the plant FMU's (`ipc-plant-model`); a test there checks that
/// every row is an FMU parameter with this unit and that the FMU puts it into this field.
pub static PARAMETERS: &[Parameter] = &[
    Parameter {
        name: "cart_mass",
        unit: "kg",
        range: Range::POSITIVE,
        description: "Cart mass M",
        field: plant!(cart_mass),
    },
    Parameter {
        name: "pendulum_mass",
        unit: "kg",
        range: Range::POSITIVE,
        description: "Pendulum mass m",
        field: plant!(pendulum_mass),
    },
    // With pendulum_inertia J > 0 this is the distance l to the centre of mass, not a length
    // of the pendulum: a uniform rod of length L_rod has l = L_rod/2.
    Parameter {
        name: "pendulum_length",
        unit: "m",
        range: Range::POSITIVE,
        description: "Distance l from the pivot to the pendulum's centre of mass (the point mass for J = 0)",
        field: plant!(pendulum_length),
    },
    // Inertia about the pivot I = J + m l^2; the pendulum row of the equations of motion is
    // m l cos(th) x'' + I th'' = m g l sin(th) - tau (see `dynamics`).
    Parameter {
        name: "pendulum_inertia",
        unit: "kg.m2",
        range: Range::NON_NEGATIVE,
        description: "Inertia J of the pendulum about its centre of mass (pivot inertia J + m l^2); 0 = point mass, \
                      a uniform rod of length L_rod: pendulum_length = L_rod/2, pendulum_inertia = m L_rod^2/12",
        field: plant!(pendulum_inertia),
    },
    Parameter {
        name: "gravity",
        unit: "m/s2",
        range: Range::NON_NEGATIVE,
        description: "Gravitational acceleration g",
        field: plant!(gravity),
    },
    Parameter {
        name: "cart_viscous_friction",
        unit: "N.s/m",
        range: Range::NON_NEGATIVE,
        description: "Viscous friction coefficient b between cart and rail",
        field: plant!(cart_viscous_friction),
    },
    // F = -c |v| v: smooth (C1) at v = 0, so it needs no event.
    Parameter {
        name: "cart_quadratic_drag",
        unit: "N.s2/m2",
        range: Range::NON_NEGATIVE,
        description: "Quadratic drag c on the cart: force -c |x_dot| x_dot",
        field: plant!(cart_quadratic_drag),
    },
    // F = -k (x - x_rest); its energy 1/2 k (x - x_rest)^2 is part of PlantParams::energy.
    Parameter {
        name: "cart_spring_stiffness",
        unit: "N/m",
        range: Range::NON_NEGATIVE,
        description: "Stiffness k of a spring pulling the cart to cart_spring_rest_position: force -k (x - x_rest)",
        field: plant!(cart_spring_stiffness),
    },
    Parameter {
        name: "cart_spring_rest_position",
        unit: "m",
        range: Range::FINITE,
        description: "Rest position x_rest of the cart spring",
        field: plant!(cart_spring_rest_position),
    },
    // A constant force the static friction must also hold (like the drive and the spring).
    Parameter {
        name: "cart_constant_force",
        unit: "N",
        range: Range::FINITE,
        description: "Constant force on the cart towards +x (tilted rail, cable drag)",
        field: plant!(cart_constant_force),
    },
    Parameter {
        name: "pivot_damping",
        unit: "N.m.s/rad",
        range: Range::NON_NEGATIVE,
        description: "Viscous damping coefficient c at the pendulum pivot",
        field: plant!(pivot_damping),
    },
    Parameter {
        name: "pivot_coulomb_friction",
        unit: "N.m",
        range: Range::NON_NEGATIVE,
        description: "Dry friction torque at the pivot (regularised)",
        field: plant!(pivot_coulomb_friction),
    },
    Parameter {
        name: "pivot_friction_velocity",
        unit: "rad/s",
        range: Range::POSITIVE,
        description: "Regularisation rate of the pivot dry friction",
        field: plant!(pivot_friction_velocity),
    },
    // tau = c |w| w, added to the torque opposing the rotation.
    Parameter {
        name: "pendulum_quadratic_drag",
        unit: "N.m.s2",
        range: Range::NON_NEGATIVE,
        description: "Quadratic drag c of the pendulum: torque -c |theta_dot| theta_dot at the pivot",
        field: plant!(pendulum_quadratic_drag),
    },
    Parameter {
        name: "cart_coulomb_friction",
        unit: "N",
        range: Range::NON_NEGATIVE,
        description: "Constant dry friction level added to the rail friction",
        field: plant!(rail_friction.coulomb),
    },
    // Sliding: |F| = F_k + F_s exp(-(v/v_s)^2), F_k the Coulomb level (or paper curve) at x;
    // sticking holds while the holding force is <= F_k + F_s, the limit of the sliding level
    // at v = 0, so the two join continuously and stick-slip stays exact.
    Parameter {
        name: "cart_stribeck_friction",
        unit: "N",
        range: Range::NON_NEGATIVE,
        description: "Static friction F_s above the kinetic level F_k: sliding friction F_k + F_s exp(-(v/v_s)^2), \
                      sticking while the holding force is <= F_k + F_s",
        field: plant!(cart_stribeck_friction),
    },
    // 0.01 m/s: the middle of the 1e-3..1e-1 m/s reported for lubricated linear guides.
    Parameter {
        name: "cart_stribeck_velocity",
        unit: "m/s",
        range: Range::POSITIVE,
        description: "Stribeck velocity v_s of the decay from static to kinetic friction",
        field: plant!(cart_stribeck_velocity),
    },
    Parameter {
        name: "friction_F0",
        unit: "N",
        range: Range::FINITE,
        description: "Mean level F0 of the paper friction curve",
        field: plant!(rail_friction.f0),
    },
    Parameter {
        name: "friction_a",
        unit: "N",
        range: Range::FINITE,
        description: "Cosine amplitude a of the paper friction curve",
        field: plant!(rail_friction.a),
    },
    Parameter {
        name: "friction_b",
        unit: "N",
        range: Range::FINITE,
        description: "Sine amplitude b of the paper friction curve",
        field: plant!(rail_friction.b),
    },
    Parameter {
        name: "friction_k",
        unit: "rad/m",
        range: Range::FINITE,
        description: "Spatial frequency k of the paper friction curve",
        field: plant!(rail_friction.k),
    },
    Parameter {
        name: "actuator_gain",
        unit: "1",
        range: Range::FINITE,
        description: "Force applied per newton commanded beyond the dead zone",
        field: actuator!(gain),
    },
    Parameter {
        name: "actuator_deadzone",
        unit: "N",
        range: Range::NON_NEGATIVE,
        description: "Commands with |F| below it produce no force",
        field: actuator!(deadzone),
    },
    // Applied after gain and dead zone: F_drive = clamp(gain (|F| - deadzone) sgn F, -limit, limit).
    Parameter {
        name: "actuator_force_limit",
        unit: "N",
        range: Range::NON_NEGATIVE,
        description: "Drive saturation: the force after gain and dead zone is clamped to +/- this; 0 = no limit",
        field: actuator!(force_limit),
    },
    Parameter {
        name: "input_delay",
        unit: "s",
        range: Range { min: Bound::Closed(0.0), max: Bound::Closed(10.0) },
        description: "Transport delay from the command to the force on the cart",
        field: actuator!(delay),
    },
    // Drive chain: command -> delay -> gain, dead zone, limit -> lag -> cart. The limit acts on
    // the lag's input (a drive's current limit clamps the commanded current).
    Parameter {
        name: "actuator_time_constant",
        unit: "s",
        range: Range { min: Bound::Closed(0.0), max: Bound::Closed(10.0) },
        description: "Time constant tau of the first-order drive lag tau dF_drive/dt = F_map - F_drive, F_map the \
                      force after delay, gain, dead zone and force limit; 0 = no lag",
        field: actuator!(time_constant),
    },
];

/// The row called `name`, `None` if `name` is not a physical parameter.
pub fn parameter(name: &str) -> Option<&'static Parameter> {
    PARAMETERS.iter().find(|p| p.name == name)
}

/// The names of all rows, in table order.
pub fn names() -> impl Iterator<Item = &'static str> {
    PARAMETERS.iter().map(|p| p.name)
}

/// Plant and drive together: everything [`PARAMETERS`] reaches.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhysicalParams {
    pub plant: PlantParams,
    pub actuator: ActuatorParams,
}

impl PhysicalParams {
    /// The field of `parameter`.
    pub fn field_of(&mut self, parameter: &Parameter) -> &mut f64 {
        match parameter.field {
            Field::Plant(f) => f(&mut self.plant),
            Field::Actuator(f) => f(&mut self.actuator),
        }
    }

    /// The parameter called `name`, `None` if unknown.
    pub fn field_mut(&mut self, name: &str) -> Option<&mut f64> {
        parameter(name).map(|p| self.field_of(p))
    }

    /// Value of the parameter called `name`.
    pub fn field(&self, name: &str) -> Option<f64> {
        let mut copy = *self;
        copy.field_mut(name).map(|v| *v)
    }
}

impl PlantParams {
    /// The numeric parameter called `name` (as the plant FMU names its variable), for tools that
    /// set parameters by name (identification, the rig emulator). `None` for an unknown name
    /// and for the drive's parameters (see [`ActuatorParams::field_mut`]).
    pub fn field_mut(&mut self, name: &str) -> Option<&mut f64> {
        match parameter(name)?.field {
            Field::Plant(f) => Some(f(self)),
            Field::Actuator(_) => None,
        }
    }

    /// Value of the numeric parameter called `name` (see [`PlantParams::field_mut`]).
    pub fn field(&self, name: &str) -> Option<f64> {
        let mut copy = *self;
        copy.field_mut(name).map(|v| *v)
    }
}

impl ActuatorParams {
    /// The parameter called `name` (as the plant FMU names its variable), `None` if unknown
    /// or not a drive parameter.
    pub fn field_mut(&mut self, name: &str) -> Option<&mut f64> {
        match parameter(name)?.field {
            Field::Actuator(f) => Some(f(self)),
            Field::Plant(_) => None,
        }
    }

    /// Check every drive parameter against its range; the error names the first one outside.
    pub fn check(&self) -> Result<(), ParameterError> {
        let mut copy = *self;
        for p in PARAMETERS {
            if let Field::Actuator(f) = p.field {
                check_range(p, *f(&mut copy))?;
            }
        }
        Ok(())
    }
}

/// The range checks of the plant's own parameters, for [`crate::plant`]'s validation: every
/// [`PlantParams`] row of the table, except that the friction curve's `F0, a, b, k` count only
/// while the curve is on (`position_dependent`), and then its level must stay >= 0 everywhere.
/// Cross-checks with the initial state, the end stops and the tolerance stay in `plant.rs`.
pub fn check_plant(p: &PlantParams) -> Result<(), ParameterError> {
    let curve = ["friction_F0", "friction_a", "friction_b", "friction_k"];
    let mut copy = *p;
    for row in PARAMETERS {
        if let Field::Plant(f) = row.field {
            if curve.contains(&row.name) && !p.rail_friction.position_dependent {
                continue;
            }
            check_range(row, *f(&mut copy))?;
        }
    }
    let f = &p.rail_friction;
    if f.position_dependent && f.min_level() < -1e-12 {
        return Err(ParameterError::new(
            "friction_F0",
            format!(
                "the rail friction level F0 + a cos(kx) + b sin(kx) + cart_coulomb_friction falls to {:.6} N; \
                 a friction level must stay >= 0 (need F0 + cart_coulomb_friction >= sqrt(a^2 + b^2))",
                f.min_level()
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Plant, RailFriction, State};

    fn physical() -> PhysicalParams {
        PhysicalParams {
            plant: PlantParams { rail_friction: RailFriction::PAPER, ..PlantParams::PAPER },
            actuator: ActuatorParams::IDEAL,
        }
    }

    #[test]
    fn names_are_unique() {
        for (i, a) in PARAMETERS.iter().enumerate() {
            assert!(PARAMETERS[i + 1..].iter().all(|b| b.name != a.name), "{} listed twice", a.name);
        }
    }

    /// Writing a marker through one row's accessor changes exactly one number of the whole
    /// parameter set, and no other row sees it: every row reaches its own field.
    #[test]
    fn every_row_reaches_a_distinct_field() {
        let base = physical();
        for (i, row) in PARAMETERS.iter().enumerate() {
            let mut p = base;
            *p.field_of(row) = 1234.5;
            for (j, other) in PARAMETERS.iter().enumerate() {
                let seen = p.field(other.name).unwrap();
                let before = base.field(other.name).unwrap();
                if i == j {
                    assert_eq!(seen, 1234.5, "{}", row.name);
                } else {
                    assert_eq!(seen, before, "writing {} changed {}", row.name, other.name);
                }
            }
            // The write changed the struct (and is not a copy somewhere).
            assert_ne!(p, base, "{} reaches no field", row.name);
        }
    }

    /// The accessors reach the fields the names say, checked against the struct fields
    /// written out by hand (independently of the table).
    #[test]
    fn rows_map_to_the_named_fields() {
        let mut p = physical();
        let values: Vec<f64> = (0..PARAMETERS.len()).map(|i| 0.5 + i as f64).collect();
        for (row, v) in PARAMETERS.iter().zip(&values) {
            *p.field_mut(row.name).unwrap() = *v;
        }
        let (pl, f, a) = (&p.plant, &p.plant.rail_friction, &p.actuator);
        let by_hand = [
            ("cart_mass", pl.cart_mass),
            ("pendulum_mass", pl.pendulum_mass),
            ("pendulum_length", pl.pendulum_length),
            ("pendulum_inertia", pl.pendulum_inertia),
            ("gravity", pl.gravity),
            ("cart_viscous_friction", pl.cart_viscous_friction),
            ("cart_quadratic_drag", pl.cart_quadratic_drag),
            ("cart_spring_stiffness", pl.cart_spring_stiffness),
            ("cart_spring_rest_position", pl.cart_spring_rest_position),
            ("cart_constant_force", pl.cart_constant_force),
            ("pendulum_quadratic_drag", pl.pendulum_quadratic_drag),
            ("cart_stribeck_friction", pl.cart_stribeck_friction),
            ("cart_stribeck_velocity", pl.cart_stribeck_velocity),
            ("pivot_damping", pl.pivot_damping),
            ("pivot_coulomb_friction", pl.pivot_coulomb_friction),
            ("pivot_friction_velocity", pl.pivot_friction_velocity),
            ("cart_coulomb_friction", f.coulomb),
            ("friction_F0", f.f0),
            ("friction_a", f.a),
            ("friction_b", f.b),
            ("friction_k", f.k),
            ("actuator_gain", a.gain),
            ("actuator_deadzone", a.deadzone),
            ("actuator_force_limit", a.force_limit),
            ("input_delay", a.delay),
            ("actuator_time_constant", a.time_constant),
        ];
        assert_eq!(by_hand.len(), PARAMETERS.len(), "a row is missing from this test (or the table)");
        for (name, value) in by_hand {
            let i = PARAMETERS.iter().position(|r| r.name == name).unwrap_or_else(|| panic!("{name} not in the table"));
            assert_eq!(value, values[i], "{name}");
        }
    }

    #[test]
    fn set_get_round_trip_through_each_struct() {
        for row in PARAMETERS {
            let mut p = physical();
            *p.field_mut(row.name).unwrap() = 0.125;
            assert_eq!(p.field(row.name), Some(0.125), "{}", row.name);
            // The struct-level accessors agree with the combined one and refuse the other group.
            let (mut plant, mut act) = (p.plant, p.actuator);
            if row.is_plant() {
                assert_eq!(plant.field(row.name), Some(0.125), "{}", row.name);
                assert!(act.field_mut(row.name).is_none(), "{}", row.name);
                *plant.field_mut(row.name).unwrap() = -3.0;
                assert_eq!(plant.field(row.name), Some(-3.0));
            } else {
                assert!(plant.field_mut(row.name).is_none(), "{}", row.name);
                assert_eq!(*act.field_mut(row.name).unwrap(), 0.125, "{}", row.name);
            }
        }
        let mut p = physical();
        assert!(p.field_mut("x0").is_none() && p.field_mut("nonsense").is_none() && p.field("").is_none());
    }

    #[test]
    fn ranges_reject_nan_infinities_and_values_outside() {
        for row in PARAMETERS {
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let e = check_range(row, bad).unwrap_err();
                assert_eq!(e.parameter, row.name);
                assert!(e.message.contains("got"), "{e}");
            }
        }
        let check = |name: &str, v: f64| parameter(name).unwrap().check(v);
        assert!(check("cart_mass", 0.0).is_err() && check("cart_mass", -1.0).is_err());
        assert!(check("cart_mass", 1e-9).is_ok());
        assert!(check("gravity", 0.0).is_ok() && check("gravity", -1e-300).is_err());
        assert!(check("input_delay", 10.0).is_ok() && check("input_delay", 0.0).is_ok());
        assert!(check("input_delay", 10.000001).is_err() && check("input_delay", -1e-9).is_err());
        assert!(check("friction_a", -1e300).is_ok() && check("actuator_gain", -2.0).is_ok());
        assert_eq!(
            check("cart_mass", -1.0).unwrap_err().to_string(),
            "cart_mass: must be a finite value > 0 kg, got -1"
        );
        assert_eq!(check("input_delay", 11.0).unwrap_err().to_string(), "input_delay: must lie in [0, 10] s, got 11");
        assert_eq!(check("actuator_gain", f64::NAN).unwrap_err().to_string(), "actuator_gain: must be finite, got NaN");
    }

    #[test]
    fn actuator_check_uses_the_table() {
        assert!(ActuatorParams::IDEAL.check().is_ok());
        let bad = |a: ActuatorParams| a.check().unwrap_err().parameter;
        assert_eq!(bad(ActuatorParams { gain: f64::NAN, ..ActuatorParams::IDEAL }), "actuator_gain");
        assert_eq!(bad(ActuatorParams { deadzone: -0.1, ..ActuatorParams::IDEAL }), "actuator_deadzone");
        assert_eq!(bad(ActuatorParams { delay: 20.0, ..ActuatorParams::IDEAL }), "input_delay");
        assert_eq!(bad(ActuatorParams { time_constant: -1e-3, ..ActuatorParams::IDEAL }), "actuator_time_constant");
        assert_eq!(bad(ActuatorParams { time_constant: f64::INFINITY, ..ActuatorParams::IDEAL }), "actuator_time_constant");
    }

    /// `check_plant` accepts and refuses exactly what `Plant::new` does for the table's
    /// parameters, naming the same parameter: it can replace those checks in `plant.rs`.
    #[test]
    fn check_plant_agrees_with_the_plant_validation() {
        let probes = [-1.0, 0.0, 1e-6, 0.3, 12.0, f64::NAN, f64::INFINITY, -f64::INFINITY];
        for paper_curve in [false, true] {
            let base = PlantParams {
                rail_friction: RailFriction { position_dependent: paper_curve, ..RailFriction::PAPER },
                ..PlantParams::PAPER
            };
            for row in PARAMETERS.iter().filter(|r| r.is_plant()) {
                for v in probes {
                    let mut p = base;
                    *p.field_mut(row.name).unwrap() = v;
                    let ours = check_plant(&p).map_err(|e| e.parameter);
                    let plant = Plant::new(p, None, 1e-10, State::default(), 0.0).map(|_| ()).map_err(|e| e.parameter);
                    assert_eq!(ours, plant, "{} = {v} (paper curve {paper_curve})", row.name);
                }
            }
        }
    }
}
