//! Discovery beyond the catalogue: lack of fit, proposals from the residual, identifiability.
//! Synthetic records with sensor noise and encoder quantisation; the tool sees only the
//! samples (and the logged force). Short records keep each identification to seconds.

mod common;

use common::{record_through, DT};
use ipc_identify::{identify, Dataset, ModelConfig, Options};
use ipc_physics::{Actuator, Plant, SensorModel, State};

/// Closed-loop forced record of `truth`, `seconds` long.
fn forced(truth: &ModelConfig, seed: u64, seconds: f64) -> Dataset {
    record_through(truth, 3.0, seed, seconds, DT, &mut |_, _, u| u)
}

/// A free swing of the hanging pendulum on a fixed cart from `amplitude` rad, 1 kHz.
fn free_swing(truth: &ModelConfig, amplitude: f64, seed: u64, seconds: f64) -> Dataset {
    let sensor = SensorModel {
        x_noise_amplitude: 0.0,
        x_noise_std: 0.0,
        theta_noise_std: 5e-4,
        seed,
        x_resolution: 0.0,
        theta_resolution: std::f64::consts::TAU / 4096.0,
        theta_offset: 0.0,
    };
    let mut params = truth.plant;
    params.cart_fixed = true;
    let start = State { x: 0.0, x_dot: 0.0, theta: std::f64::consts::PI - amplitude, theta_dot: 0.0 };
    let mut plant = Plant::new(params, None, 1e-10, start, 0.0).unwrap();
    let mut drive = Actuator::new(truth.actuator, 0.0, 0.0);
    let n = (seconds / DT).round() as usize;
    let (mut time, mut theta) = (vec![], vec![]);
    for i in 0..=n {
        let t = i as f64 * DT;
        let s = plant.state();
        time.push(t);
        theta.push(sensor.measure(t, s.x, s.theta).1);
        if i < n {
            drive.drive(&mut plant, t, DT, 0.0).unwrap();
        }
    }
    Dataset { time, theta, ..Default::default() }
}

/// Identify `data` as `ipc identify` does by default; forced records (with a cart position)
/// with 0.3 s windows, as near the upright, so that a 10 s record has some 30 windows.
fn run(data: Dataset) -> ipc_identify::Identification {
    let horizon = data.x.is_some().then_some(0.3);
    let id = identify(data, ModelConfig::nominal(), &Options { horizon, ..Options::default() })
        .expect("identification runs");
    let names: Vec<&str> = id.accepted.iter().map(|a| a.effect.name).collect();
    println!(
        "accepted {names:?}; level {:.3}; unexplained {:?}; proposals {:?}",
        id.rmse_extended,
        id.unexplained.as_ref().map(|u| (u.level, &u.correlates_with)),
        id.proposals.iter().map(|p| &p.effects).collect::<Vec<_>>()
    );
    if std::env::var("S2_VERBOSE").is_ok() {
        for (r, round) in id.rounds.iter().enumerate() {
            for c in round {
                println!(
                    "  round {r} {:40} gain {:.3} p {:.1e} score {:.1} sig {} {:?}",
                    c.effect,
                    c.gain,
                    c.p_value,
                    c.score,
                    c.significant,
                    c.fit.as_ref().map(|f| &f.values)
                );
            }
        }
        println!("  details {:?}", id.unexplained.as_ref().map(|u| &u.details));
    }
    id
}

#[test]
fn a_correct_model_leaves_noise_only() {
    for seed in [1, 2] {
        let id = run(forced(&ModelConfig::nominal(), seed, 8.0));
        assert!(id.accepted.is_empty(), "seed {seed}: named {:?}", id.cause());
        assert!(id.unexplained.is_none(), "seed {seed}: {:?}", id.unexplained);
        assert!(id.statement.starts_with("The final model explains the record"), "{}", id.statement);
    }
    let id = run(free_swing(&ModelConfig::nominal(), 0.5, 3, 12.0));
    assert!(id.unexplained.is_none(), "free swing: {:?}", id.unexplained);
}

fn with(values: &[(&str, f64)]) -> ModelConfig {
    let mut truth = ModelConfig::nominal();
    for (name, v) in values {
        truth.set(name, *v).unwrap_or_else(|e| panic!("{e}"));
    }
    truth
}

/// A uniform rod of the nominal mass and `rod` m: centre of mass at rod/2, inertia m rod^2/12.
fn uniform_rod(rod: f64) -> ModelConfig {
    let m = ModelConfig::nominal().plant.pendulum_mass;
    with(&[("pendulum_length", rod / 2.0), ("pendulum_inertia", m * rod * rod / 12.0)])
}

/// A forced record whose drive reaches the cart through a compliant belt: a motor mass
/// `motor` kg driven by the command, coupled to the cart by stiffness `k` N/m and damping
/// `c` N.s/m (outside every catalogue effect).
fn belt_record(seed: u64, seconds: f64, k: f64, c: f64, motor: f64) -> Dataset {
    let (mut xm, mut vm) = (0.0, 0.0);
    record_through(&ModelConfig::nominal(), 3.0, seed, seconds, DT, &mut |_, s: &State, u| {
        // The belt force over the next sample, the motor integrated in sub-steps against the
        // cart's state at the sample (the belt's 15 Hz mode is resolved by 1 ms samples).
        let sub = 10;
        let h = DT / sub as f64;
        let mut mean = 0.0;
        for _ in 0..sub {
            let belt = k * (xm - s.x) + c * (vm - s.x_dot);
            vm += h * (u - belt) / motor;
            xm += h * vm;
            mean += belt / sub as f64;
        }
        mean
    })
}

/// A forced record with a force `amplitude` sin(2 pi x / wavelength) N on the cart (a cogging
/// motor, a wavy rail): outside every catalogue effect and library term.
fn periodic_record(seed: u64, seconds: f64, amplitude: f64, wavelength: f64) -> Dataset {
    record_through(&ModelConfig::nominal(), 3.0, seed, seconds, DT, &mut |_, s: &State, u| {
        u + amplitude * (std::f64::consts::TAU * s.x / wavelength).sin()
    })
}

/// Fitted value of `name` in the final model.
fn fitted(id: &ipc_identify::Identification, name: &str) -> f64 {
    id.extended.get(name).unwrap()
}

/// The effect's parameters are found within `tolerance` (relative) of the truth, and the final
/// model leaves noise only.
fn finds(data: Dataset, effects: &[&str], truth: &[(&str, f64)], tolerance: f64) {
    let id = run(data);
    let names: Vec<&str> = id.accepted.iter().map(|a| a.effect.name).collect();
    for e in effects {
        assert!(names.contains(e), "{e} not named: {names:?}; {}", id.statement);
    }
    // Nothing else: an effect named beyond the hidden ones is a spurious finding.
    let spurious: Vec<&&str> = names.iter().filter(|n| !effects.contains(n)).collect();
    assert!(spurious.is_empty(), "spurious effects {spurious:?} besides {effects:?}; {}", id.statement);
    for (name, v) in truth {
        let got = fitted(&id, name);
        assert!((got - v).abs() <= tolerance * v.abs(), "{name}: {got} for {v}; {names:?}");
    }
    assert!(id.unexplained.is_none(), "{:?}; {}", id.unexplained, id.statement);
}

#[test]
fn a_cart_spring_is_named_with_its_stiffness() {
    let truth = [("cart_spring_stiffness", 6.0)];
    finds(forced(&with(&truth), 7, 10.0), &["cart_spring"], &truth, 0.1);
}

#[test]
fn a_constant_cart_force_is_named() {
    let truth = [("cart_constant_force", 1.0)];
    finds(forced(&with(&truth), 8, 8.0), &["cart_constant_force"], &truth, 0.1);
}

#[test]
fn quadratic_cart_drag_is_named() {
    let truth = [("cart_quadratic_drag", 20.0)];
    finds(forced(&with(&truth), 9, 8.0), &["cart_quadratic_drag"], &truth, 0.1);
}

#[test]
fn stribeck_friction_is_named_with_static_and_kinetic_levels() {
    let truth = [("cart_coulomb_friction", 1.5), ("cart_stribeck_friction", 1.5), ("cart_stribeck_velocity", 0.05)];
    finds(forced(&with(&truth), 7, 10.0), &["cart_coulomb_friction", "cart_stribeck_friction"], &truth, 0.1);
}

#[test]
fn quadratic_pendulum_drag_is_named() {
    let truth = [("pendulum_quadratic_drag", 2e-3)];
    finds(free_swing(&with(&truth), 0.8, 7, 15.0), &["pendulum_quadratic_drag"], &truth, 0.1);
}

#[test]
fn a_uniform_rod_on_a_moving_cart_is_named_with_its_centre_of_mass_and_inertia() {
    let rod = uniform_rod(0.75);
    let truth = [("pendulum_length", 0.375), ("pendulum_inertia", rod.get("pendulum_inertia").unwrap())];
    finds(forced(&rod, 7, 8.0), &["pendulum_inertia"], &truth, 0.05);
}

#[test]
fn two_new_effects_at_once() {
    let truth = [("cart_spring_stiffness", 6.0), ("cart_quadratic_drag", 20.0)];
    finds(forced(&with(&truth), 7, 12.0), &["cart_spring", "cart_quadratic_drag"], &truth, 0.15);
}

#[test]
fn three_effects_at_once() {
    // A uniform rod on the cart, quadratic cart drag and a constant force on the cart.
    let mut truth_model = uniform_rod(0.75);
    truth_model.set("cart_quadratic_drag", 20.0).unwrap();
    truth_model.set("cart_constant_force", 1.0).unwrap();
    let j = truth_model.get("pendulum_inertia").unwrap();
    let truth = [
        ("pendulum_length", 0.375),
        ("pendulum_inertia", j),
        ("cart_quadratic_drag", 20.0),
        ("cart_constant_force", 1.0),
    ];
    finds(
        forced(&truth_model, 7, 12.0),
        &["pendulum_inertia", "cart_quadratic_drag", "cart_constant_force"],
        &truth,
        0.15,
    );
}

/// Outside even the library: the residual is reported with its level, not given a confident
/// wrong name.
#[test]
fn a_compliant_belt_comes_out_as_unexplained() {
    let id = run(belt_record(7, 10.0, 1500.0, 3.0, 0.5));
    let u = id.unexplained.as_ref().expect("the belt is not explained");
    assert!(u.level > ipc_identify::lack_of_fit::NOISE_LEVEL_LIMIT, "{u:?}");
    assert!(id.statement.starts_with("Something is still missing"), "{}", id.statement);
}

#[test]
fn a_force_periodic_in_x_outside_the_library_comes_out_as_unexplained() {
    let id = run(periodic_record(7, 8.0, 2.0, 0.05));
    let u = id.unexplained.as_ref().expect("the periodic force is not explained");
    assert!(u.level > 2.0, "{u:?}");
}

/// On a fixed pivot a physical pendulum's inertia and centre of mass are not separable: only
/// the equivalent length is, and moving the cart would separate them.
#[test]
fn a_rod_on_a_fixed_pivot_reports_the_equivalent_length() {
    let rod = uniform_rod(0.75);
    let id = run(free_swing(&rod, 0.6, 4, 25.0));
    let (l, j, m) = (0.375, rod.get("pendulum_inertia").unwrap(), rod.plant.pendulum_mass);
    let equivalent = (j + m * l * l) / (m * l);
    // The point-mass length that swings alike: 2/3 of the rod, 0.5 m.
    assert_eq!(id.cause(), "pendulum_length", "{}", id.statement);
    assert!((fitted(&id, "pendulum_length") - equivalent).abs() < 0.005 * equivalent);
    let pair = id
        .confounded
        .iter()
        .find(|p| p.parameters.0.starts_with("pendulum_") && p.parameters.1.starts_with("pendulum_"))
        .unwrap_or_else(|| panic!("no confounded pair: {:?}", id.confounded));
    assert!(pair.separate_by.contains("move the cart"), "{pair:?}");
    assert!(id.statement.contains("equivalent length"), "{}", id.statement);
}

#[path = "../../tests/support/real_data.rs"]
mod real_data;

/// The shared real free swing: the final model's residual is reported either at the noise
/// level or with what remains.
#[test]
fn the_real_free_swing_reports_what_remains() {
    let Some(path) = real_data::real_data("single_pendulum_free_swing.csv", "the_real_free_swing_reports_what_remains") else {
        return;
    };
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let data = ipc_identify::parse_csv(&text, &ipc_identify::ReadOptions::default()).unwrap();
    let id = identify(data, ModelConfig::nominal(), &Options::default()).unwrap();
    println!("{}", id.statement);
    println!(
        "accepted {:?}; unexplained {:?}",
        id.accepted.iter().map(|a| a.effect.name).collect::<Vec<_>>(),
        id.unexplained
    );
    match &id.unexplained {
        None => assert!(id.level <= ipc_identify::lack_of_fit::NOISE_LEVEL_LIMIT),
        Some(u) => {
            assert_eq!(u.level, id.level);
            assert!(id.statement.starts_with("Something is still missing"), "{}", id.statement);
            // What remains on this rig is dry pivot friction: the pivot torque the swing needs
            // follows the sign of the angular velocity, most strongly of all signals.
            use ipc_identify::lack_of_fit::{Channel, Signal};
            let strongest = u.correlates_with.first().expect("a signal the residual follows");
            assert_eq!((strongest.channel, strongest.signal), (Channel::PivotTorque, Signal::AngularVelocitySign), "{u:?}");
            assert!(strongest.z.abs() > ipc_identify::lack_of_fit::Z_LIMIT, "{strongest:?}");
        }
    }
}
