//! IPC_Controller's declarations and outputs against `ipc_control::ALGORITHMS`, the one list of
//! control laws: every law's gains are Real parameters with the law's unit and paper value,
//! every other Real parameter is accounted for, and each law's state shows on its outputs
//! exactly as the law computes it (the law run here by itself, outside the FMU).

use fmi_export::fmi2::abi::{Integer, Real};
use fmi_export::instance::Instance;
use fmi_export::variables::{Causality, Kind, Start};
use fmi_export::Logger;
use ipc_control::{Controller, ControllerConfig, ALGORITHMS};
use ipc_controller_model::{vr, ControllerFmu, INFO};

/// Real parameters every law shares or the I/O needs: not gains of a law.
const NOT_GAINS: &[&str] = &[
    "gamma",
    "cart_mass",
    "pendulum_mass",
    "pendulum_length",
    "gravity",
    "friction_compensation",
    "friction_compensation_velocity",
    "F_max",
    "angle_limit",
    "io_timeout",
    "io_lateness_tolerance",
    "io_discard_after",
    // Model Exchange: the period of the sampled-data block's time events.
    "sample_period",
    "x_counts_per_rev",
    "theta_counts_per_rev",
    "pulley_radius",
    "torque_constant",
    "gear_ratio",
    "current_max",
    "estimator_cutoff",
    "x_limit",
    "theta_limit",
];

#[test]
fn every_gain_is_a_real_parameter_with_its_unit_and_paper_value() {
    for law in ALGORITHMS {
        for g in law.gains {
            let d = INFO.by_name(g.name).unwrap_or_else(|| panic!("{}: gain {} is not declared", law.name, g.name));
            assert!(matches!(d.kind, Kind::Real) && d.causality == Causality::Parameter, "{}: {d:?}", g.name);
            assert_eq!(d.unit, Some(g.unit), "{}: unit", g.name);
            assert!(
                matches!(d.start, Some(Start::Real(x)) if x == g.paper),
                "{}: start {:?}, paper {}",
                g.name,
                d.start,
                g.paper
            );
        }
    }
}

#[test]
fn every_real_parameter_is_a_gain_of_one_law_or_shared() {
    let gains: Vec<&str> = ALGORITHMS.iter().flat_map(|l| l.gains.iter().map(|g| g.name)).collect();
    for d in INFO.variables.iter().filter(|d| matches!(d.kind, Kind::Real) && d.causality == Causality::Parameter) {
        let n = gains.iter().filter(|g| **g == d.name).count() + NOT_GAINS.iter().filter(|g| **g == d.name).count();
        assert_eq!(n, 1, "{}: a gain of no law (or listed twice): add it to its law's GAINS, or to NOT_GAINS", d.name);
    }
}

#[test]
fn every_state_value_is_a_real_output_with_its_unit() {
    for law in ALGORITHMS {
        for s in law.state {
            let d =
                INFO.by_name(s.name).unwrap_or_else(|| panic!("{}: state value {} is not declared", law.name, s.name));
            assert!(matches!(d.kind, Kind::Real) && d.causality == Causality::Output, "{}: {d:?}", s.name);
            assert_eq!(d.unit, Some(s.unit), "{}: unit", s.name);
        }
    }
}

fn instance() -> Instance<ControllerFmu> {
    let mut inst: Instance<ControllerFmu> = Instance::new(Logger::new(None, std::ptr::null_mut(), "laws", false), None);
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst
}

fn real(inst: &mut Instance<ControllerFmu>, name: &str) -> f64 {
    let mut y = [0.0];
    inst.get::<Real>(&[INFO.by_name(name).unwrap().vr], &mut y).unwrap();
    y[0]
}

/// States near the upright that move every estimate and saturate now and then.
fn state_at(k: usize) -> [f64; 4] {
    let a = k as f64 * 0.01;
    [0.6 * a.cos(), 0.4 * (1.3 * a).sin(), 0.25 * (0.9 * a).sin(), 1.2 * (1.7 * a).cos()]
}

/// Each law with gains off its paper values: its state outputs follow the law run here on the
/// same inputs bit for bit, the other laws' state outputs stay at their initial state.
#[test]
fn each_law_state_shows_on_its_outputs_as_the_law_computes_it() {
    const H: f64 = 1e-3;
    for law in ALGORITHMS {
        let mut inst = instance();
        inst.set::<Integer>(&[vr::algorithm], &[law.value]).unwrap();
        let gains: Vec<f64> = law.gains.iter().map(|g| g.paper * 1.25 + if g.positive { 0.0 } else { 0.1 }).collect();
        let vrs: Vec<u32> = law.gains.iter().map(|g| INFO.by_name(g.name).unwrap().vr).collect();
        inst.set::<Real>(&vrs, &gains).unwrap();
        inst.exit_initialization_mode().unwrap();
        let mut reference = Controller::new(ControllerConfig::PAPER, law, &gains).unwrap();
        let others: Vec<_> = ALGORITHMS.iter().filter(|o| o.name != law.name).collect();
        let initial: Vec<Vec<f64>> =
            others.iter().map(|o| Controller::paper(ControllerConfig::PAPER, o).state().to_vec()).collect();
        for k in 0..400 {
            let x = state_at(k);
            inst.set::<Real>(&[vr::x, vr::x_dot, vr::theta, vr::theta_dot], &x).unwrap();
            let cmd = reference.evaluate(x);
            assert_eq!(real(&mut inst, "F"), cmd.force, "{} step {k}: F", law.name);
            inst.do_step(k as f64 * H, H).unwrap();
            reference.advance(&cmd, H);
            for (s, want) in law.state.iter().zip(reference.state()) {
                assert_eq!(real(&mut inst, s.name), *want, "{} step {k}: {}", law.name, s.name);
            }
            for (o, init) in others.iter().zip(&initial) {
                for (s, want) in o.state.iter().zip(init) {
                    assert_eq!(
                        real(&mut inst, s.name),
                        *want,
                        "{} runs: {} of {} not at its start",
                        law.name,
                        s.name,
                        o.name
                    );
                }
            }
        }
        if !law.state.is_empty() {
            assert_ne!(reference.state(), Controller::new(ControllerConfig::PAPER, law, &gains).unwrap().state());
        }
    }
}

/// A serialized state mid-run restores the law's state: a fresh instance continues exactly as
/// the original, for every law.
#[test]
fn a_serialized_state_continues_identically_for_every_law() {
    const H: f64 = 1e-3;
    for law in ALGORITHMS {
        let mut a = instance();
        inst_algorithm(&mut a, law.value);
        a.exit_initialization_mode().unwrap();
        let step = |inst: &mut Instance<ControllerFmu>, k: usize| {
            inst.set::<Real>(&[vr::x, vr::x_dot, vr::theta, vr::theta_dot], &state_at(k)).unwrap();
            inst.do_step(k as f64 * H, H).unwrap();
            let names = ["F", "s"].into_iter().chain(law.state.iter().map(|s| s.name));
            names.map(|n| real(inst, n)).collect::<Vec<f64>>()
        };
        for k in 0..150 {
            step(&mut a, k);
        }
        let blob = Instance::<ControllerFmu>::serialize(&a.get_state());
        let mut b = instance();
        b.exit_initialization_mode().unwrap();
        b.set_state(&Instance::<ControllerFmu>::deserialize(&blob).unwrap()).unwrap();
        for k in 150..300 {
            assert_eq!(step(&mut a, k), step(&mut b, k), "{} step {k}", law.name);
        }
    }
}

fn inst_algorithm(inst: &mut Instance<ControllerFmu>, value: i32) {
    inst.set::<Integer>(&[vr::algorithm], &[value]).unwrap();
}
