//! The cheaper Bogacki-Shampine pair against a tight Dormand-Prince reference, on the paper's
//! plant with its position-dependent rail friction: a force held over each sample (1 kHz and
//! 50 Hz) that starts from rest, breaks the cart loose, reverses it and lets it stick again.
//! Both pairs control the same tolerance, so the deviation must follow it, the stick-slip
//! sequence must be the same, and at 1 kHz the cheaper pair must need fewer derivatives.

use ipc_physics::{Method, Plant, PlantParams, RailFriction, State};

fn paper_plant(method: Method, tolerance: f64, rail_friction: RailFriction) -> Plant {
    let params = PlantParams { rail_friction, ..PlantParams::PAPER };
    let start = State { x: 0.0, x_dot: 0.0, theta: 0.3, theta_dot: 0.0 };
    let mut plant = Plant::new(params, None, tolerance, start, 0.0).unwrap();
    plant.set_method(method);
    plant
}

/// A force that rests below the breakaway level, then swings well past it both ways and
/// falls back to zero, sampled every `dt` (zero-order hold).
fn force(t: f64) -> f64 {
    if t < 0.3 {
        5.0
    } else if t < 2.3 {
        25.0 * (std::f64::consts::TAU * 0.8 * (t - 0.3)).sin()
    } else {
        0.0
    }
}

/// States and stuck flags at every sample over 3 s, and the derivatives spent (6 per accepted
/// or rejected Dormand-Prince step, 3 per Bogacki-Shampine step).
fn run(method: Method, tolerance: f64, dt: f64) -> (Vec<State>, Vec<bool>, u64) {
    run_on(RailFriction::PAPER, method, tolerance, dt)
}

fn run_on(rail_friction: RailFriction, method: Method, tolerance: f64, dt: f64) -> (Vec<State>, Vec<bool>, u64) {
    let mut plant = paper_plant(method, tolerance, rail_friction);
    let per_step = method.derivatives_per_step();
    let (mut states, mut stuck, mut derivatives) = (Vec::new(), Vec::new(), 0);
    let n = (3.0 / dt).round() as usize;
    for i in 0..n {
        let stats = plant.step(force(i as f64 * dt), dt).unwrap();
        derivatives += per_step * u64::from(stats.internal_steps + stats.rejected_steps);
        states.push(plant.state());
        stuck.push(plant.is_stuck());
    }
    (states, stuck, derivatives)
}

fn max_deviation(a: &[State], b: &[State]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (p.x - q.x).abs().max((p.theta - q.theta).abs()).max((p.x_dot - q.x_dot).abs()))
        .fold(0.0, f64::max)
}

#[test]
fn bogacki_shampine_follows_its_tolerance_through_stick_slip() {
    for dt in [1e-3, 0.02] {
        let (reference, stuck_ref, _) = run(Method::DormandPrince54, 1e-12, dt);
        // The record must exercise stick-slip: stuck at first, sliding, stuck again at the end.
        let changes = stuck_ref.windows(2).filter(|w| w[0] != w[1]).count();
        assert!(stuck_ref[0] && changes >= 3, "dt {dt}: the force does not stick and slip ({changes} changes)");
        let mut errors = Vec::new();
        for tolerance in [1e-6, 1e-8, 1e-10] {
            let (states, stuck, _) = run(Method::BogackiShampine32, tolerance, dt);
            assert_eq!(stuck, stuck_ref, "dt {dt}, tolerance {tolerance:e}: another stick-slip sequence");
            let e = max_deviation(&states, &reference);
            // The tolerance bounds each step's local error; over these 3 s of stick-slip the global
            // deviation is 5 to 120 times it (Dormand-Prince's at 50 Hz: 8 to 30 times).
            assert!(e < 200.0 * tolerance, "dt {dt}, tolerance {tolerance:e}: deviation {e:e}");
            errors.push(e);
        }
        assert!(errors[0] > errors[1] && errors[1] > errors[2], "dt {dt}: errors do not fall: {errors:?}");
    }
}

/// Under this 25 N force a 1 kHz record costs Bogacki-Shampine 0.5 (the paper's rail, tolerance
/// 1e-6) to 0.8 (1e-8) of Dormand-Prince's derivatives: the friction curve's sin(32 x) makes its
/// steps shorter than a sample; 0.6 without the rail friction at 1e-8.
#[test]
fn bogacki_shampine_is_cheaper_where_the_samples_bound_the_step() {
    for (rail, tolerance, limit) in [(RailFriction::NONE, 1e-8, 0.65), (RailFriction::PAPER, 1e-6, 0.55)] {
        let (_, _, dormand_prince) = run_on(rail, Method::DormandPrince54, tolerance, 1e-3);
        let (_, _, bogacki_shampine) = run_on(rail, Method::BogackiShampine32, tolerance, 1e-3);
        assert!(
            (bogacki_shampine as f64) < limit * dormand_prince as f64,
            "at 1 kHz ({rail:?}, {tolerance:e}): {bogacki_shampine} derivatives against Dormand-Prince's {dormand_prince}"
        );
    }
}
