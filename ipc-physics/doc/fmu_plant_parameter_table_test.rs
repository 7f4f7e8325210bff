// For the lead: append to fmu-plant/src/lib.rs (verified there: it compiles and passes), then delete this file.

/// Every physical parameter of `ipc_physics::PARAMETERS` is a Real parameter of this FMU with
/// the table's unit, `configure` puts its value into the table's field (and into no other),
/// and every other Real parameter is listed here as not physical: a parameter added on one
/// side only fails this test.
#[cfg(test)]
mod parameter_table {
    use super::*;
    use fmi2_export::variables::{Causality, Kind};
    use ipc_physics::{PhysicalParams, PARAMETERS};

    /// Real parameters that are not rows of the table (start state, end stops, sensor, numerics).
    const NOT_PHYSICAL: &[&str] = &[
        "x0",
        "x_dot0",
        "theta0",
        "theta_dot0",
        "rail_half_length",
        "end_stop_restitution",
        "x_noise_amplitude",
        "x_noise_std",
        "theta_noise_std",
        "x_resolution",
        "theta_resolution",
        "theta_sensor_offset",
        "integrator_tolerance",
    ];

    fn physical(v: &Values) -> PhysicalParams {
        let s = configure(v);
        PhysicalParams { plant: s.params, actuator: s.actuator }
    }

    #[test]
    fn every_fmu_parameter_maps_to_a_field_and_back() {
        let reals: Vec<_> =
            INFO.variables.iter().filter(|v| v.causality == Causality::Parameter && v.kind == Kind::Real).collect();
        for row in PARAMETERS {
            let var = reals
                .iter()
                .find(|v| v.name == row.name)
                .unwrap_or_else(|| panic!("{} (ipc_physics::PARAMETERS) is not a Real parameter of IPC_Plant", row.name));
            assert_eq!(var.unit, Some(row.unit), "unit of {}", row.name);
        }
        let base = physical(&Values::from_start(&INFO));
        for var in &reals {
            let Some(row) = PARAMETERS.iter().find(|r| r.name == var.name) else {
                assert!(NOT_PHYSICAL.contains(&var.name), "{}: not in ipc_physics::PARAMETERS nor in NOT_PHYSICAL", var.name);
                continue;
            };
            assert!(!NOT_PHYSICAL.contains(&var.name), "{} is in both lists", var.name);
            let mut v = Values::from_start(&INFO);
            v.set_real(var.vr, 0.375);
            let mut p = physical(&v);
            assert_eq!(*p.field_of(row), 0.375, "{} does not reach its field", row.name);
            for other in PARAMETERS.iter().filter(|o| o.name != row.name) {
                assert_eq!(p.field(other.name), base.field(other.name), "setting {} moved {}", row.name, other.name);
            }
            // And back: the FMU's start value is the field's value of the default configuration.
            assert_eq!(var.start, Some(Start::Real(base.field(row.name).unwrap())), "start of {}", row.name);
        }
    }
}
