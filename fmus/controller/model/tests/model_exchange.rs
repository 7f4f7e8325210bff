//! IPC_Controller in Model Exchange, a sampled-data block: with the co-simulation step equal to
//! `sample_period`, the force at each sample equals co-simulation's at the same communication
//! point, bit for bit, for every law, with and without the velocity estimator (AFSMC's
//! adaptation advances at the events). Between samples F is held, whatever the inputs do.

use fmi_export::fmi2::abi::{Integer, Real};
use fmi_export::instance::Instance;
use fmi_export::{Interface, Logger, Phase};
use ipc_controller_model::{vr, ControllerFmu};

const T: f64 = 1e-3;
const SAMPLES: usize = 400;

/// A pendulum swinging near the upright and a cart moving: the measured state at time t.
fn measured(t: f64) -> [f64; 4] {
    let w = 7.0;
    [0.05 * (2.0 * t).sin(), 0.1 * (2.0 * t).cos(), 0.08 * (w * t).sin(), 0.08 * w * (w * t).cos()]
}

const INPUTS: [u32; 4] = [vr::x, vr::x_dot, vr::theta, vr::theta_dot];

fn started(interface: Interface, algorithm: i32, estimator: i32) -> Instance<ControllerFmu> {
    let logger = Logger::new(None, std::ptr::null_mut(), "controller-me", false);
    let mut inst: Instance<ControllerFmu> = Instance::new_for(logger, None, interface);
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.set::<Integer>(&[vr::algorithm], &[algorithm]).unwrap();
    inst.set::<Integer>(&[vr::velocity_estimator], &[estimator]).unwrap();
    inst.set::<Real>(&[vr::sample_period], &[T]).unwrap();
    inst.set::<Real>(&INPUTS, &measured(0.0)).unwrap();
    inst.exit_initialization_mode().unwrap();
    inst
}

fn force(inst: &mut Instance<ControllerFmu>) -> f64 {
    let mut f = [0.0];
    inst.get::<Real>(&[vr::F], &mut f).unwrap();
    f[0]
}

/// F at each communication point, inputs set there, as a co-simulation master runs it.
fn co_simulation(algorithm: i32, estimator: i32) -> Vec<f64> {
    let mut inst = started(Interface::CoSimulation, algorithm, estimator);
    (0..SAMPLES)
        .map(|k| {
            let t = k as f64 * T;
            inst.set::<Real>(&INPUTS, &measured(t)).unwrap();
            let f = force(&mut inst);
            inst.do_step(t, T).unwrap();
            f
        })
        .collect()
}

/// F after each time event, as a Model Exchange master runs it: the inputs change continuously
/// in between (checked to leave F alone), and are set to their value at the event.
fn model_exchange(algorithm: i32, estimator: i32) -> Vec<f64> {
    let mut inst = started(Interface::ModelExchange, algorithm, estimator);
    assert_eq!(inst.phase, Phase::EventMode);
    let mut out = Vec::with_capacity(SAMPLES);
    let mut next = 0.0;
    for k in 0..SAMPLES {
        let t = k as f64 * T;
        assert!((next - t).abs() < 1e-12, "sample {k}: next time event {next} s, expected {t} s");
        inst.set::<Real>(&INPUTS, &measured(t)).unwrap();
        let info = inst.new_discrete_states().unwrap();
        assert!(!info.new_discrete_states_needed && !info.values_of_continuous_states_changed);
        let f = force(&mut inst);
        // A second update at the same time changes nothing.
        inst.new_discrete_states().unwrap();
        assert_eq!(force(&mut inst).to_bits(), f.to_bits(), "sample {k}: the event update is not idempotent");
        out.push(f);
        next = info.next_event_time.expect("a sampled-data block schedules its next sample");
        inst.enter_continuous_time_mode().unwrap();
        // Between samples: time and inputs move, the held force does not.
        let mid = t + 0.5 * T;
        inst.set_time(mid).unwrap();
        inst.set::<Real>(&INPUTS, &measured(mid)).unwrap();
        assert_eq!(force(&mut inst).to_bits(), f.to_bits(), "sample {k}: F changed between events");
        inst.set_time(next).unwrap();
        inst.enter_event_mode().unwrap();
    }
    out
}

#[test]
fn model_exchange_gives_co_simulations_force_at_every_sample() {
    for law in ipc_control::ALGORITHMS {
        for estimator in [0, 1] {
            let (cs, me) = (co_simulation(law.value(), estimator), model_exchange(law.value(), estimator));
            assert!(cs.iter().any(|f| f.abs() > 1.0), "{}: the law acts", law.name);
            for (k, (a, b)) in cs.iter().zip(&me).enumerate() {
                assert_eq!(
                    a.to_bits(),
                    b.to_bits(),
                    "{} estimator {estimator}, sample {k}: CS {a} N, ME {b} N",
                    law.name
                );
            }
        }
    }
}

#[test]
fn model_exchange_refuses_a_non_positive_sample_period_and_a_rig() {
    let logger = Logger::new(None, std::ptr::null_mut(), "controller-me-refuse", false);
    let mut inst: Instance<ControllerFmu> = Instance::new_for(logger, None, Interface::ModelExchange);
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.set::<Real>(&[vr::sample_period], &[0.0]).unwrap();
    let e = inst.exit_initialization_mode().unwrap_err();
    assert!(e.message.contains("sample_period"), "{}", e.message);

    let logger = Logger::new(None, std::ptr::null_mut(), "controller-me-rig", false);
    let mut inst: Instance<ControllerFmu> = Instance::new_for(logger, None, Interface::ModelExchange);
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.set_string(&[vr::io_backend], vec!["udp://127.0.0.1:9".into()]).unwrap();
    let e = inst.exit_initialization_mode().unwrap_err();
    assert!(e.message.contains("io_backend") && e.message.contains("Model Exchange"), "{}", e.message);
}
