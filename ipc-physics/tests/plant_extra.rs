//! Further independent checks of the hybrid plant against closed forms: Coulomb and viscous
//! rail friction on a block (reversal, sticking, exponential approach), the breakaway instant of
//! a cart held while its pendulum falls, friction work with the full pendulum, and the
//! accumulation of bounces at an elastic end stop. All expected values come from the physics
//! written here.

use ipc_physics::{EndStops, Mode, Plant, PlantParams, RailFriction, State};

const CART_MASS: f64 = 2.1;
const PEND_MASS: f64 = 0.65;
const PEND_LEN: f64 = 0.3729;
const GRAV: f64 = 9.81;
const TINY: f64 = 1e-9;

const FR_F0: f64 = 11.1216;
const FR_A: f64 = -2.8256;
const FR_B: f64 = -2.57;
const FR_K: f64 = 32.34;

fn coulomb(level: f64) -> RailFriction {
    RailFriction { position_dependent: false, f0: 0.0, a: 0.0, b: 0.0, k: 0.0, coulomb: level }
}

fn paper_friction() -> RailFriction {
    RailFriction { position_dependent: true, f0: FR_F0, a: FR_A, b: FR_B, k: FR_K, coulomb: 0.0 }
}

fn params(pendulum_mass: f64, rail_friction: RailFriction, viscous: f64) -> PlantParams {
    PlantParams {
        cart_mass: CART_MASS,
        pendulum_mass,
        pendulum_length: PEND_LEN,
        gravity: GRAV,
        cart_viscous_friction: viscous,
        pivot_damping: 0.0,
        rail_friction,
        ..PlantParams::PAPER
    }
}

fn st(x: f64, x_dot: f64, theta: f64, theta_dot: f64) -> State {
    State { x, x_dot, theta, theta_dot }
}

fn fs_paper(x: f64) -> f64 {
    FR_F0 + FR_A * (FR_K * x).cos() + FR_B * (FR_K * x).sin()
}

fn g_paper(x: f64) -> f64 {
    FR_F0 * x + FR_A / FR_K * (FR_K * x).sin() - FR_B / FR_K * (FR_K * x).cos()
}

fn energy(m: f64, s: &State) -> f64 {
    let (c, sn) = (s.theta.cos(), s.theta.sin());
    let vx = s.x_dot + PEND_LEN * c * s.theta_dot;
    let vy = -PEND_LEN * sn * s.theta_dot;
    0.5 * CART_MASS * s.x_dot * s.x_dot + 0.5 * m * (vx * vx + vy * vy) + m * GRAV * PEND_LEN * c
}

fn new_plant(p: PlantParams, stops: Option<EndStops>, tol: f64, s: State, f: f64) -> Plant {
    Plant::new(p, stops, tol, s, f).expect("valid parameters must be accepted")
}

fn step(plant: &mut Plant, f: f64, h: f64) {
    plant.step(f, h).unwrap_or_else(|e| panic!("step({f}, {h}) failed: {e}"));
}

/// Block moving at +1 m/s against a 20 N pull on a 5 N Coulomb rail: decelerates at 25/M,
/// stops at t = M/25, then slides back at 15/M (no sticking since 20 > 5).
#[test]
fn coulomb_block_reverses_under_strong_pull() {
    let (fc, pull, v0) = (5.0, -20.0, 1.0);
    let mut plant = new_plant(params(TINY, coulomb(fc), 0.0), None, 1e-11, st(0.0, v0, 0.0, 0.0), pull);
    assert_eq!(plant.mode(), Mode::Sliding(1.0));
    let t_stop = CART_MASS * v0 / (fc - pull);
    let x_stop = 0.5 * v0 * t_stop;
    let h = 1e-3;
    for k in 1..=300 {
        step(&mut plant, pull, h);
        let t = k as f64 * h;
        let (x, v) = if t <= t_stop {
            let a = (pull - fc) / CART_MASS;
            (v0 * t + 0.5 * a * t * t, v0 + a * t)
        } else {
            let a = (pull + fc) / CART_MASS;
            let dt = t - t_stop;
            (x_stop + 0.5 * a * dt * dt, a * dt)
        };
        let s = plant.state();
        assert!((s.x - x).abs() < 1e-8 && (s.x_dot - v).abs() < 1e-8, "t {t}: {s:?} vs x {x} v {v}");
        assert!(!plant.is_stuck(), "t {t}: stuck although the pull beats friction");
    }
}

/// Same block, weak pull (3 N < 5 N): stops at t = M/8 and stays, friction then balancing the pull.
#[test]
fn coulomb_block_stops_and_sticks_under_weak_pull() {
    let (fc, pull, v0) = (5.0, -3.0, 1.0);
    let mut plant = new_plant(params(TINY, coulomb(fc), 0.0), None, 1e-11, st(0.0, v0, 0.0, 0.0), pull);
    let decel = (fc - pull) / CART_MASS;
    let x_stop = v0 * v0 / (2.0 * decel);
    for _ in 0..1000 {
        step(&mut plant, pull, 1e-3);
    }
    let s = plant.state();
    assert!(plant.is_stuck(), "{s:?}");
    assert_eq!(s.x_dot, 0.0);
    assert!((s.x - x_stop).abs() < 1e-8, "stopped at {} instead of {x_stop}", s.x);
    assert!((plant.friction_force() + pull).abs() < 1e-7, "friction {}", plant.friction_force());
}

/// Viscous plus Coulomb friction, block from rest under 12 N: v = (F - Fc)/b (1 - exp(-b t / M)).
/// Then released: stops at t* = (M/b) ln(1 + b v1 / Fc), x* = x1 + (M v1 - Fc t*) / b.
#[test]
fn viscous_and_coulomb_block_closed_form() {
    let (fc, b, f) = (5.0, 2.0, 12.0);
    let mut plant = new_plant(params(TINY, coulomb(fc), b), None, 1e-11, st(0.0, 0.0, 0.0, 0.0), f);
    assert!(!plant.is_stuck(), "12 N beats 5 N: must break away at once");
    let tau = CART_MASS / b;
    let vinf = (f - fc) / b;
    let h = 1e-2;
    for k in 1..=100 {
        step(&mut plant, f, h);
        let t = k as f64 * h;
        let v = vinf * (1.0 - (-t / tau).exp());
        let x = vinf * (t - tau * (1.0 - (-t / tau).exp()));
        let s = plant.state();
        assert!((s.x - x).abs() < 1e-8 && (s.x_dot - v).abs() < 1e-8, "t {t}: {s:?} vs x {x} v {v}");
        assert!((plant.friction_force() - (-fc - b * s.x_dot)).abs() < 1e-9);
    }
    let s1 = plant.state();
    let t_star = tau * (1.0 + b * s1.x_dot / fc).ln();
    let x_star = s1.x + (CART_MASS * s1.x_dot - fc * t_star) / b;
    let mut t = 0.0;
    while !plant.is_stuck() {
        step(&mut plant, 0.0, 1e-3);
        t += 1e-3;
        assert!(t < 10.0);
    }
    assert!((t - t_star).abs() <= 1e-3 + 1e-9, "stopped after {t} s, expected {t_star}");
    let s = plant.state();
    assert!((s.x - x_star).abs() < 1e-8 && s.x_dot == 0.0, "{s:?} vs x* {x_star}");
}

/// Cart held by the paper's rail while the pendulum falls from near upright. With the cart at
/// rest the bob is a simple pendulum: th'^2 = 2 g / L (cos th0 - cos th), and the rail holds
/// R = m g sin th (3 cos th - 2 cos th0) - F. The cart must break away exactly when |R| first
/// reaches Fs(x0), towards -sign(R), with the pendulum state of that closed form.
#[test]
fn breakaway_when_falling_pendulum_beats_friction() {
    for &(x0, th0, f) in &[(0.0f64, 0.05f64, 0.0f64), (0.2, -0.1, 3.0), (-0.4, 0.3, -2.0)] {
        let level = fs_paper(x0);
        let r = |th: f64| PEND_MASS * GRAV * th.sin() * (3.0 * th.cos() - 2.0 * th0.cos()) - f;
        // First angle (moving away from th0) where |R| = Fs: scan then bisect.
        let dir = th0.signum();
        let n = 100_000;
        let mut prev = th0;
        let mut th_b = f64::NAN;
        for i in 1..=n {
            let th = th0 + dir * std::f64::consts::PI * i as f64 / n as f64;
            if r(th).abs() >= level {
                let (mut lo, mut hi) = (prev, th);
                for _ in 0..200 {
                    let mid = 0.5 * (lo + hi);
                    if r(mid).abs() >= level {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                th_b = 0.5 * (lo + hi);
                break;
            }
            prev = th;
        }
        assert!(th_b.is_finite(), "case {x0} {th0} {f}: no breakaway angle");
        let w_b = dir * (2.0 * GRAV / PEND_LEN * (th0.cos() - th_b.cos())).sqrt();

        let p = params(PEND_MASS, paper_friction(), 0.0);
        let mut plant = new_plant(p, None, 1e-11, st(x0, 0.0, th0, 0.0), f);
        assert!(plant.is_stuck());
        // Coarse search for the communication step in which it breaks away, then bisect in it.
        let hc = 1e-2;
        let mut t = 0.0;
        let before = loop {
            let keep = plant.clone();
            step(&mut plant, f, hc);
            t += hc;
            assert!(t < 5.0, "case {x0} {th0} {f}: never broke away");
            if !plant.is_stuck() {
                break keep;
            }
            let s = plant.state();
            assert!(s.x == x0 && s.x_dot == 0.0);
            // While held, the pendulum is a simple pendulum on a fixed pivot.
            let w2 = 2.0 * GRAV / PEND_LEN * (th0.cos() - s.theta.cos());
            assert!(
                (s.theta_dot * s.theta_dot - w2).abs() < 1e-7,
                "case {x0} {th0} {f}: th'^2 {} vs {w2}",
                s.theta_dot.powi(2)
            );
        };
        let (mut lo, mut hi) = (0.0, hc);
        while hi - lo > 1e-12 {
            let mid = 0.5 * (lo + hi);
            let mut q = before.clone();
            step(&mut q, f, mid);
            if q.is_stuck() {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let mut q = before.clone();
        step(&mut q, f, hi);
        let s = q.state();
        assert!((s.theta - th_b).abs() < 1e-8, "case {x0} {th0} {f}: broke away at th {} instead of {th_b}", s.theta);
        assert!((s.theta_dot - w_b).abs() < 1e-7, "case {x0} {th0} {f}: th' {} vs {w_b}", s.theta_dot);
        assert!(s.x_dot.abs() < 1e-9);
        // Direction of the slide: opposite to the force the rail had to give.
        let mut q2 = q.clone();
        step(&mut q2, f, 1e-4);
        assert!(
            q2.state().x_dot * -r(th_b).signum() > 0.0,
            "case {x0} {th0} {f}: slides the wrong way {:?}",
            q2.state()
        );
    }
}

/// Full pendulum (hanging) pushed along the paper's rail in one direction: the mechanical energy
/// gained equals the drive work minus the friction work, E - E0 = F dx - (G(x) - G(x0)).
#[test]
fn friction_work_with_full_pendulum() {
    let f = 25.0;
    let x0 = -0.3;
    let s0 = st(x0, 0.0, 3.0, 0.0);
    let mut plant = new_plant(params(PEND_MASS, paper_friction(), 0.0), None, 1e-11, s0, f);
    let e0 = energy(PEND_MASS, &s0);
    let mut worst: f64 = 0.0;
    for _ in 0..400 {
        step(&mut plant, f, 1e-3);
        let s = plant.state();
        assert!(s.x_dot > 0.0, "the cart must keep moving forwards for this balance: {s:?}");
        let work = f * (s.x - x0) - (g_paper(s.x) - g_paper(x0));
        worst = worst.max((energy(PEND_MASS, &s) - e0 - work).abs());
    }
    assert!(plant.state().x - x0 > 0.3);
    assert!(worst < 1e-8, "energy balance off by {worst:e} J");
}

/// Elastic stop (restitution 0.5), block pushed into it by a constant force: the bounces
/// accumulate (flight times 2 v e^n / a, sum 2 v1 e / ((1 - e) a)) and it must then rest at the
/// stop, without stalling on the infinitely many bounces.
#[test]
fn bounces_at_elastic_stop_accumulate_and_stop() {
    let e = 0.5;
    let stops = Some(EndStops { half_length: 1.0, restitution: e });
    let f = 10.0;
    let x0 = 0.9;
    let a = f / CART_MASS; // the upright 1e-9 kg bob does not load the cart measurably
    let v1 = (2.0 * a * (1.0 - x0)).sqrt();
    let t1 = v1 / a;
    let t_rest = t1 + 2.0 * v1 * e / ((1.0 - e) * a);
    let mut plant = new_plant(params(TINY, coulomb(0.0), 0.0), stops, 1e-11, st(x0, 0.0, 0.0, 0.0), f);
    let h = 1e-3;
    let mut t_stuck = f64::NAN;
    for k in 1..=1500 {
        step(&mut plant, f, h);
        let s = plant.state();
        assert!(s.x <= 1.0, "beyond the stop: {s:?}");
        if plant.is_stuck() && t_stuck.is_nan() {
            t_stuck = k as f64 * h;
        }
    }
    assert!(matches!(plant.mode(), Mode::Stuck { stop: Some(s) } if s > 0.0), "{:?}", plant.mode());
    assert_eq!((plant.state().x, plant.state().x_dot), (1.0, 0.0));
    assert!(t_stuck >= t_rest - 1e-6 && t_stuck <= t_rest + h + 1e-6, "at rest from {t_stuck} s, expected {t_rest} s");
}
