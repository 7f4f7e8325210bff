//! Each parameter of the wider physics (issue 11), set through the FMI layer (fmi2SetReal in
//! initialisation mode, then fmi2DoStep), changes the trajectory exactly as the library does
//! with the same value: the FMU's outputs equal, bit for bit, an `ipc_physics` plant and drive
//! stepped here with the parameter set by name.

use fmi_export::fmi2::abi::{Integer, Real};
use fmi_export::instance::Instance;
use fmi_export::Logger;
use ipc_physics::{Actuator, ActuatorParams, PhysicalParams, Plant, PlantParams, RailFriction, State};
use ipc_plant_model::{PlantFmu, VARIABLES};

const H: f64 = 1e-2;
const STEPS: usize = 60;

fn vr(name: &str) -> u32 {
    VARIABLES.iter().find(|v| v.name == name).unwrap_or_else(|| panic!("{name} not declared")).vr
}

fn command(k: usize) -> f64 {
    30.0 * (2.5 * k as f64 * H).sin()
}

/// A scenario in which every effect acts: the paper's friction curve on, the pendulum at 0.3
/// rad, a sinusoidal command.
const THETA0: f64 = 0.3;

fn through_fmu(set: &[(&str, f64)]) -> Vec<[f64; 5]> {
    let logger = Logger::new(None, std::ptr::null_mut(), "wider_physics", false);
    let mut inst: Instance<PlantFmu> = Instance::new(logger, None);
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.set::<Real>(&[vr("theta0")], &[THETA0]).unwrap();
    for (name, value) in set {
        inst.set::<Real>(&[vr(name)], &[*value]).unwrap();
    }
    inst.set::<Integer>(&[vr("friction_model")], &[1]).unwrap();
    inst.exit_initialization_mode().unwrap();
    let outputs = [vr("x"), vr("x_dot"), vr("theta"), vr("theta_dot"), vr("F_drive")];
    (0..STEPS)
        .map(|k| {
            inst.set::<Real>(&[vr("F")], &[command(k)]).unwrap();
            inst.do_step(k as f64 * H, H).unwrap();
            let mut y = [0.0; 5];
            inst.get::<Real>(&outputs, &mut y).unwrap();
            y
        })
        .collect()
}

fn through_library(set: &[(&str, f64)]) -> Vec<[f64; 5]> {
    let mut p = PhysicalParams {
        plant: PlantParams { rail_friction: RailFriction::PAPER, ..PlantParams::PAPER },
        actuator: ActuatorParams::IDEAL,
    };
    for (name, value) in set {
        *p.field_mut(name).unwrap() = *value;
    }
    let mut plant = Plant::new(p.plant, None, 1e-10, State { theta: THETA0, ..State::default() }, 0.0).unwrap();
    let mut drive = Actuator::new(p.actuator, 0.0, 0.0);
    (0..STEPS)
        .map(|k| {
            drive.drive(&mut plant, k as f64 * H, H, command(k)).unwrap();
            let s = plant.state();
            [s.x, s.x_dot, s.theta, s.theta_dot, drive.applied_force()]
        })
        .collect()
}

#[test]
fn each_new_parameter_changes_the_fmu_trajectory_as_the_library_does() {
    let default = through_library(&[]);
    assert_eq!(through_fmu(&[]), default, "default run");
    // The rest position and the Stribeck velocity act only with their companion on, so they
    // are compared against the companion alone.
    let spring = ("cart_spring_stiffness", 40.0);
    let stribeck = ("cart_stribeck_friction", 4.0);
    let cases: [(&[(&str, f64)], &[(&str, f64)]); 11] = [
        (&[("pendulum_inertia", 0.01)], &[]),
        (&[spring], &[]),
        (&[spring, ("cart_spring_rest_position", 0.5)], &[spring]),
        (&[stribeck], &[]),
        (&[stribeck, ("cart_stribeck_velocity", 0.1)], &[stribeck]),
        (&[("cart_quadratic_drag", 20.0)], &[]),
        (&[("pendulum_quadratic_drag", 0.05)], &[]),
        (&[("cart_constant_force", 6.0)], &[]),
        (&[("actuator_force_limit", 18.0)], &[]),
        (&[("actuator_time_constant", 0.05)], &[]),
        (&[("actuator_time_constant", 0.05), ("input_delay", 0.013)], &[("input_delay", 0.013)]),
    ];
    for (set, without) in cases {
        let lib = through_library(set);
        assert_eq!(through_fmu(set), lib, "{set:?}: FMU and library differ");
        assert_ne!(lib, through_library(without), "{set:?} does not change the trajectory");
    }
}
