//! The plant FMU's declarations against `ipc_physics::PARAMETERS`, the one list of physical
//! parameters: a parameter added to one and not the other, with another unit or range, or read
//! into the wrong field fails here.

use fmi_export::values::Values;
use fmi_export::variables::{Causality, Kind, Variable};
use ipc_physics::parameters::{Bound, PARAMETERS};
use ipc_plant_model::{physical_parameters, INFO, VARIABLES};

/// Real parameters of the FMU that are not physical parameters of the table, with the reason.
const NOT_IN_TABLE: &[(&str, &str)] = &[
    ("x0", "initial state"),
    ("x_dot0", "initial state"),
    ("theta0", "initial state"),
    ("theta_dot0", "initial state"),
    ("rail_half_length", "end stops, a geometry switched on by end_stops"),
    ("end_stop_restitution", "end stops, a geometry switched on by end_stops"),
    ("x_noise_amplitude", "sensor model"),
    ("x_noise_std", "sensor model"),
    ("theta_noise_std", "sensor model"),
    ("x_resolution", "sensor model"),
    ("theta_resolution", "sensor model"),
    ("theta_sensor_offset", "sensor model"),
    ("integrator_tolerance", "numerics"),
];

fn variable(name: &str) -> Option<&'static Variable> {
    VARIABLES.iter().find(|v| v.name == name)
}

/// The FMI `min`/`max` a bound is declared with: FMI 2.0 bounds are inclusive, so an open
/// bound is not declared (its description says "must be > a (checked at initialisation)").
fn bound_value(b: Bound) -> Option<f64> {
    match b {
        Bound::Closed(a) => Some(a),
        Bound::Open(_) | Bound::Unbounded => None,
    }
}

#[test]
fn every_table_row_is_a_real_parameter_with_its_unit_and_range() {
    for row in PARAMETERS {
        let v = variable(row.name).unwrap_or_else(|| panic!("{}: in the table but not declared by IPC_Plant", row.name));
        assert!(matches!(v.kind, Kind::Real) && v.causality == Causality::Parameter, "{}: not a Real parameter", row.name);
        assert_eq!(v.unit, Some(row.unit), "{}: unit", row.name);
        assert_eq!(v.min, bound_value(row.range.min), "{}: declared min against the table's range", row.name);
        assert_eq!(v.max, bound_value(row.range.max), "{}: declared max against the table's range", row.name);
        for (bound, op) in [(row.range.min, ">"), (row.range.max, "<")] {
            if let Bound::Open(a) = bound {
                let words = format!("must be {op} {a} (checked at initialisation)");
                assert!(v.description.contains(&words), "{}: an open bound needs \"{words}\" in the description", row.name);
            }
        }
        if let Some(x) = v.start.and_then(|s| match s {
            fmi_export::variables::Start::Real(x) => Some(x),
            _ => None,
        }) {
            assert!(row.range.contains(x), "{}: start value {x} outside the table's range", row.name);
        }
    }
}

#[test]
fn every_other_real_parameter_is_accounted_for() {
    for v in VARIABLES.iter().filter(|v| matches!(v.kind, Kind::Real) && v.causality == Causality::Parameter) {
        let in_table = PARAMETERS.iter().any(|p| p.name == v.name);
        let listed = NOT_IN_TABLE.iter().any(|(n, _)| *n == v.name);
        assert!(
            in_table != listed,
            "{}: a Real parameter must be in ipc_physics::PARAMETERS or in NOT_IN_TABLE (exactly one)",
            v.name
        );
    }
}

#[test]
fn each_parameter_reaches_its_own_field_and_back() {
    let mut values = Values::from_start(&INFO);
    // A distinct admissible value per row: the table's value shifted by a row-specific amount.
    let mut expected = Vec::new();
    for (i, row) in PARAMETERS.iter().enumerate() {
        let v = variable(row.name).unwrap();
        let start = match v.start {
            Some(fmi_export::variables::Start::Real(x)) => x,
            _ => 0.0,
        };
        let value = start + 1e-3 * (i + 1) as f64;
        assert!(row.range.contains(value), "{}: test value {value} not admissible", row.name);
        values.set_real(fmi_export::values::Var::new(v.vr), value);
        expected.push(value);
    }
    let mut physical = physical_parameters(&values);
    for (row, want) in PARAMETERS.iter().zip(expected) {
        assert_eq!(*physical.field_of(row), want, "{}: read into another field", row.name);
    }
}
