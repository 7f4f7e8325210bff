//! Independent verification of the hybrid cart-pendulum plant.
//!
//! Every expected value here is computed from the physics in this file (the paper's eq. 3 as
//! printed, integrated by a fixed-step classic RK4 written here; closed forms of the work done
//! by the rail friction; the impulse balance of an end-stop impact), never from the crate's own
//! formulas or integrator, and never copied from the crate's output.

use ipc_physics::plant::StepError;
use ipc_physics::{EndStops, Mode, Plant, PlantParams, RailFriction, State};

// ---------------------------------------------------------------------------------------------
// Paper values (Table 3 and section 5), written out here rather than taken from the crate.
// ---------------------------------------------------------------------------------------------

const CART_MASS: f64 = 2.1;
const PEND_MASS: f64 = 0.65;
const PEND_LEN: f64 = 0.3729;
const GRAV: f64 = 9.81;

const FR_F0: f64 = 11.1216;
const FR_A: f64 = -2.8256;
const FR_B: f64 = -2.57;
const FR_K: f64 = 32.34;

fn no_friction() -> RailFriction {
    RailFriction { position_dependent: false, f0: 0.0, a: 0.0, b: 0.0, k: 0.0, coulomb: 0.0 }
}

fn paper_friction() -> RailFriction {
    RailFriction { position_dependent: true, f0: FR_F0, a: FR_A, b: FR_B, k: FR_K, coulomb: 0.0 }
}

fn params(pendulum_mass: f64, rail_friction: RailFriction) -> PlantParams {
    PlantParams {
        cart_mass: CART_MASS,
        pendulum_mass,
        pendulum_length: PEND_LEN,
        gravity: GRAV,
        cart_viscous_friction: 0.0,
        pivot_damping: 0.0,
        rail_friction,
        ..PlantParams::PAPER
    }
}

fn st(x: f64, x_dot: f64, theta: f64, theta_dot: f64) -> State {
    State { x, x_dot, theta, theta_dot }
}

fn arr(s: &State) -> [f64; 4] {
    [s.x, s.x_dot, s.theta, s.theta_dot]
}

fn max_abs_diff(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    (0..4).map(|i| (a[i] - b[i]).abs()).fold(0.0, f64::max)
}

/// Rail friction level of the paper, written here.
fn fs_paper(x: f64) -> f64 {
    FR_F0 + FR_A * (FR_K * x).cos() + FR_B * (FR_K * x).sin()
}

/// Antiderivative of `fs_paper`: the work the rail takes from a cart sliding from 0 to x.
fn g_paper(x: f64) -> f64 {
    FR_F0 * x + FR_A / FR_K * (FR_K * x).sin() - FR_B / FR_K * (FR_K * x).cos()
}

/// Mechanical energy from the Lagrangian, written here (bob at (x + L sin th, L cos th)).
fn energy_of(m_cart: f64, m: f64, l: f64, g: f64, s: &State) -> f64 {
    let (c, sn) = (s.theta.cos(), s.theta.sin());
    let vx = s.x_dot + l * c * s.theta_dot;
    let vy = -l * sn * s.theta_dot;
    0.5 * m_cart * s.x_dot * s.x_dot + 0.5 * m * (vx * vx + vy * vy) + m * g * l * c
}

fn paper_energy(m: f64, s: &State) -> f64 {
    energy_of(CART_MASS, m, PEND_LEN, GRAV, s)
}

/// Horizontal momentum of cart and bob.
fn momentum(m: f64, s: &State) -> f64 {
    (CART_MASS + m) * s.x_dot + m * PEND_LEN * s.theta.cos() * s.theta_dot
}

/// Horizontal force the rail must exert to keep the cart at rest (x'' = 0) with drive `f`,
/// from the bob's horizontal momentum balance: R + F = m d2/dt2 (L sin th) with
/// L th'' = g sin th (cart at rest, no pivot damping).
fn holding_force(m: f64, th: f64, w: f64, f: f64) -> f64 {
    let th_acc = GRAV * th.sin() / PEND_LEN;
    m * PEND_LEN * (th.cos() * th_acc - th.sin() * w * w) - f
}

fn new_plant(p: PlantParams, stops: Option<EndStops>, tol: f64, s: State, f: f64) -> Plant {
    Plant::new(p, stops, tol, s, f).expect("valid parameters must be accepted")
}

fn step(plant: &mut Plant, f: f64, h: f64) {
    plant.step(f, h).unwrap_or_else(|e| panic!("step({f}, {h}) failed: {e}"));
}

// ---------------------------------------------------------------------------------------------
// Reference: the paper's eq. 3 as printed, fixed-step classic RK4.
// ---------------------------------------------------------------------------------------------

fn eq3(y: &[f64; 4], f: f64) -> [f64; 4] {
    let (mc, m, l, g) = (CART_MASS, PEND_MASS, PEND_LEN, GRAV);
    let (th, w) = (y[2], y[3]);
    let (s, c) = (th.sin(), th.cos());
    let d = mc + m * s * s;
    let xa = (f - m * g * c * s + m * l * w * w * s) / d;
    let ta = ((mc + m) * g * s - m * l * w * w * c * s - c * f) / (d * l);
    [y[1], xa, w, ta]
}

/// Classic RK4 with step `h` for `n` steps; returns all `n + 1` states.
fn rk4_eq3(y0: [f64; 4], f: f64, h: f64, n: usize) -> Vec<[f64; 4]> {
    let add = |y: &[f64; 4], k: &[f64; 4], c: f64| [y[0] + c * k[0], y[1] + c * k[1], y[2] + c * k[2], y[3] + c * k[3]];
    let mut out = Vec::with_capacity(n + 1);
    let mut y = y0;
    out.push(y);
    for _ in 0..n {
        let k1 = eq3(&y, f);
        let k2 = eq3(&add(&y, &k1, 0.5 * h), f);
        let k3 = eq3(&add(&y, &k2, 0.5 * h), f);
        let k4 = eq3(&add(&y, &k3, h), f);
        for i in 0..4 {
            y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        out.push(y);
    }
    out
}

const REF_H: f64 = 1e-5;
const FALL_T: f64 = 0.8;
const FALL_TH0: f64 = 0.1;

fn fall_reference() -> Vec<[f64; 4]> {
    let n = (FALL_T / REF_H).round() as usize;
    rk4_eq3([0.0, 0.0, FALL_TH0, 0.0], 0.0, REF_H, n)
}

/// Run the frictionless plant from the free-fall initial state with communication step `hc`,
/// returning the largest deviation from the reference over all communication points.
fn fall_error(reference: &[[f64; 4]], tol: f64, hc: f64) -> f64 {
    let n = (FALL_T / hc).round() as usize;
    assert!((n as f64 * hc - FALL_T).abs() < 1e-12);
    let stride = (hc / REF_H).round() as usize;
    assert!((stride as f64 * REF_H - hc).abs() < 1e-15 * stride as f64 + 1e-18);
    let mut plant = new_plant(params(PEND_MASS, no_friction()), None, tol, st(0.0, 0.0, FALL_TH0, 0.0), 0.0);
    let mut worst: f64 = 0.0;
    for k in 1..=n {
        step(&mut plant, 0.0, hc);
        let e = max_abs_diff(&arr(&plant.state()), &reference[k * stride]);
        worst = worst.max(e);
    }
    worst
}

#[test]
fn t1a_reference_rk4_is_converged() {
    let fine = fall_reference();
    let n = (FALL_T / (2.0 * REF_H)).round() as usize;
    let coarse = rk4_eq3([0.0, 0.0, FALL_TH0, 0.0], 0.0, 2.0 * REF_H, n);
    let mut worst: f64 = 0.0;
    for k in 0..=n {
        worst = worst.max(max_abs_diff(&coarse[k], &fine[2 * k]));
    }
    // RK4: the error at 2h is ~16 times that at h, so this bounds the reference error by ~worst/15.
    assert!(worst < 1e-11, "RK4 h=1e-5 vs 2e-5 differ by {worst:e}");
    // The motion must be a real fall, not a trivially small one (so the test is demanding).
    let end = fine.last().unwrap();
    assert!(end[2].abs() > 1.5 && end[3].abs() > 5.0, "end state {end:?}");
}

#[test]
fn t1b_free_fall_matches_reference_for_any_communication_step() {
    let reference = fall_reference();
    for &hc in &[1e-4, 1e-3, 1e-2, 0.1, 0.8] {
        let e = fall_error(&reference, 1e-10, hc);
        assert!(e < 1e-8, "communication step {hc}: max deviation from reference {e:e}");
    }
}

#[test]
fn t1c_error_decreases_with_tolerance() {
    let reference = fall_reference();
    for &hc in &[1e-2, 0.1, 0.8] {
        let errs: Vec<f64> = [1e-6, 1e-8, 1e-10].iter().map(|&tol| fall_error(&reference, tol, hc)).collect();
        for (i, &tol) in [1e-6, 1e-8, 1e-10].iter().enumerate() {
            assert!(errs[i] < 100.0 * tol, "hc {hc}: tol {tol:e} gives error {:e} (all: {errs:?})", errs[i]);
        }
        // A communication step shorter than the step the error control wants caps the internal
        // step, so the error can saturate at small hc; it must never grow with a tighter tolerance
        // and must fall strictly when the communication step does not limit the integrator.
        assert!(errs[0] >= errs[1] && errs[1] >= errs[2], "hc {hc}: errors grow: {errs:?}");
        if hc >= 0.1 {
            assert!(errs[0] > 10.0 * errs[1] && errs[1] > 10.0 * errs[2], "hc {hc}: errors do not decrease: {errs:?}");
        }
    }
}

// ---------------------------------------------------------------------------------------------
// 2-4. Conservation and dissipation.
// ---------------------------------------------------------------------------------------------

#[test]
fn t2_energy_conserved_free_swinging() {
    let s0 = st(0.0, 0.0, 2.5, 0.0);
    let mut plant = new_plant(params(PEND_MASS, no_friction()), None, 1e-10, s0, 0.0);
    let e0 = paper_energy(PEND_MASS, &s0);
    assert!((plant.energy() - e0).abs() < 1e-14, "crate energy {} vs {e0}", plant.energy());
    let mut worst: f64 = 0.0;
    for _ in 0..500 {
        step(&mut plant, 0.0, 0.01);
        let s = plant.state();
        worst = worst.max(((paper_energy(PEND_MASS, &s) - e0) / e0).abs());
        assert!((plant.energy() - paper_energy(PEND_MASS, &s)).abs() < 1e-12);
    }
    assert!(worst < 1e-8, "relative energy drift {worst:e} over 5 s");
    // The cart must have moved (the swing drives it), else energy would be trivially constant.
    assert!(plant.state().x.abs() > 1e-3 || plant.state().x_dot.abs() > 1e-3);
}

#[test]
fn t3_damping_dissipates_energy_monotonically() {
    let (b, c) = (0.8, 0.004);
    let mut p = params(PEND_MASS, no_friction());
    p.cart_viscous_friction = b;
    p.pivot_damping = c;
    let s0 = st(0.0, 0.3, 2.5, 0.0);
    let mut plant = new_plant(p, None, 1e-10, s0, 0.0);
    let h = 1e-3;
    let n = 3000;
    let e0 = paper_energy(PEND_MASS, &s0);
    let mut prev = e0;
    let power = |s: &State| b * s.x_dot * s.x_dot + c * s.theta_dot * s.theta_dot;
    let mut powers = vec![power(&s0)];
    for k in 1..=n {
        step(&mut plant, 0.0, h);
        let s = plant.state();
        let e = paper_energy(PEND_MASS, &s);
        assert!(e < prev, "energy rose at t = {} s: {prev} -> {e}", k as f64 * h);
        prev = e;
        powers.push(power(&s));
    }
    // Power balance: E(0) - E(T) = integral of (b x'^2 + c th'^2) dt (Simpson on the samples).
    let mut simpson = powers[0] + powers[n];
    for (k, pw) in powers.iter().enumerate().take(n).skip(1) {
        simpson += if k % 2 == 1 { 4.0 * pw } else { 2.0 * pw };
    }
    let dissipated = simpson * h / 3.0;
    let lost = e0 - prev;
    assert!(lost > 0.05, "too little dissipation to be a test: {lost}");
    assert!(((lost - dissipated) / lost).abs() < 1e-7, "energy lost {lost} vs dissipated {dissipated}");
}

#[test]
fn t4_horizontal_momentum_conserved() {
    for &c in &[0.0, 0.03] {
        let mut p = params(PEND_MASS, no_friction());
        p.pivot_damping = c; // internal torque: must not change the horizontal momentum
        let s0 = st(0.2, 0.4, 2.5, -1.0);
        let p0 = momentum(PEND_MASS, &s0);
        let mut plant = new_plant(p, None, 1e-10, s0, 0.0);
        let mut worst: f64 = 0.0;
        for _ in 0..500 {
            step(&mut plant, 0.0, 0.01);
            worst = worst.max((momentum(PEND_MASS, &plant.state()) - p0).abs());
        }
        assert!(worst < 1e-9, "pivot damping {c}: momentum drift {worst:e} (P0 = {p0})");
        // The cart velocity itself must vary (else the test would be trivial).
        let v = plant.state().x_dot;
        assert!((v - s0.x_dot).abs() > 1e-2 || c > 0.0, "cart velocity did not change: {v}");
    }
}

// ---------------------------------------------------------------------------------------------
// 5. Stick-slip of a block on the paper's rail against closed forms.
// ---------------------------------------------------------------------------------------------

const TINY: f64 = 1e-9; // pendulum mass of the "block" cases

#[test]
fn t5_block_stick_slip_closed_form() {
    let push = 20.0;
    let x0 = 0.0;
    let h = 1e-3;
    let mut plant = new_plant(params(TINY, paper_friction()), None, 1e-11, st(x0, 0.0, 0.0, 0.0), 0.0);
    assert!(plant.is_stuck(), "block at rest with no force must be stuck");
    let e_tot0 = paper_energy(TINY, &plant.state());
    let mut worst_block: f64 = 0.0;
    let mut worst_total: f64 = 0.0;
    for _ in 0..300 {
        step(&mut plant, push, h);
        let s = plant.state();
        assert!(s.x_dot > 0.0, "the 20 N push exceeds the highest friction level; cart must slide");
        let work = push * (s.x - x0) - (g_paper(s.x) - g_paper(x0));
        let kin = 0.5 * CART_MASS * s.x_dot * s.x_dot;
        // The 1e-9 kg bob carries at most ~1e-8 J: bound for the block-only balance.
        worst_block = worst_block.max((kin - work).abs() / (1.0 + work.abs()));
        // Full balance with the bob included (my own energy expression).
        worst_total = worst_total.max((paper_energy(TINY, &s) - e_tot0 - work).abs());
    }
    assert!(worst_block < 1e-8, "block energy balance off by {worst_block:e} (relative)");
    assert!(worst_total < 1e-9, "total energy balance off by {worst_total:e} J");
    let s1 = plant.state();
    let (x1, v1) = (s1.x, s1.x_dot);
    assert!(x1 > 0.1 && v1 > 0.5, "push too weak to test anything: {s1:?}");

    // Where it must stop: G(x_stop) - G(x1) = 0.5 M v1^2, by bisection.
    let target = 0.5 * CART_MASS * v1 * v1;
    let (mut lo, mut hi) = (x1, x1 + target / 7.0 + 1e-3);
    assert!(g_paper(hi) - g_paper(x1) > target);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if g_paper(mid) - g_paper(x1) < target {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo < 1e-15 {
            break;
        }
    }
    let x_stop = 0.5 * (lo + hi);

    let mut t = 0.0;
    while !plant.is_stuck() {
        step(&mut plant, 0.0, h);
        t += h;
        assert!(t < 5.0, "block never stopped: {:?}", plant.state());
        if !plant.is_stuck() {
            assert!(plant.state().x_dot > 0.0, "block reversed without stopping: {:?}", plant.state());
        }
    }
    let s = plant.state();
    assert!((s.x - x_stop).abs() < 1e-8, "stopped at {} instead of {x_stop} (diff {:e})", s.x, s.x - x_stop);
    assert_eq!(s.x_dot, 0.0);
    // Stays stuck for another second, without any creep.
    for _ in 0..1000 {
        step(&mut plant, 0.0, h);
        let q = plant.state();
        assert!(plant.is_stuck());
        assert_eq!(q.x_dot, 0.0);
        assert_eq!(q.x, s.x);
        // The rail holds only the reaction of the 1e-9 kg swinging bob.
        let r = holding_force(TINY, q.theta, q.theta_dot, 0.0);
        assert!(
            (plant.friction_force() - r).abs() < 1e-15 && r.abs() < 1e-7,
            "friction {} vs {r}",
            plant.friction_force()
        );
    }
    // 5 N is far below the friction level: holds, friction is -5 N (plus the bob's share).
    for _ in 0..100 {
        step(&mut plant, 5.0, h);
        let q = plant.state();
        assert!(plant.is_stuck());
        assert_eq!((q.x, q.x_dot), (s.x, 0.0));
        assert!((plant.friction_force() + 5.0).abs() < 1e-7, "friction {}", plant.friction_force());
    }
}

/// The exact parts of item 5 where they can be exact: a block that never moved, with the bob
/// exactly upright at rest, has zero holding force with no drive and exactly -F with drive F.
#[test]
fn t5b_block_at_rest_friction_force_exact() {
    let mut plant = new_plant(params(TINY, paper_friction()), None, 1e-10, st(0.3, 0.0, 0.0, 0.0), 0.0);
    step(&mut plant, 0.0, 0.5);
    assert!(plant.is_stuck());
    assert_eq!(plant.friction_force(), 0.0);
    step(&mut plant, 5.0, 0.5);
    assert!(plant.is_stuck());
    assert_eq!(plant.friction_force(), -5.0);
    assert_eq!(plant.state(), st(0.3, 0.0, 0.0, 0.0));
    step(&mut plant, -5.0, 0.5);
    assert_eq!(plant.friction_force(), 5.0);
    assert_eq!(plant.state(), st(0.3, 0.0, 0.0, 0.0));
}

// ---------------------------------------------------------------------------------------------
// 6. Full pendulum on the paper's rail: holding and breakaway.
// ---------------------------------------------------------------------------------------------

/// Position of the lowest friction level, found numerically (grid + golden section).
fn argmin_fs() -> f64 {
    let period = std::f64::consts::TAU / FR_K;
    let n = 20_000;
    let mut best = 0.0;
    for i in 0..n {
        let x = period * i as f64 / n as f64;
        if fs_paper(x) < fs_paper(best) {
            best = x;
        }
    }
    let (mut a, mut b) = (best - period / n as f64, best + period / n as f64);
    let r = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..100 {
        let c = b - r * (b - a);
        let d = a + r * (b - a);
        if fs_paper(c) < fs_paper(d) {
            b = d;
        } else {
            a = c;
        }
    }
    0.5 * (a + b)
}

#[test]
fn t6_pendulum_held_by_rail_friction() {
    let p = params(PEND_MASS, paper_friction());
    let xmin = argmin_fs();
    let fmin = fs_paper(xmin);
    assert!(fmin > 7.29 && fmin < 7.31, "lowest friction level {fmin}");
    // 5 N and 7 N are below the level everywhere: the cart stays exactly where it is.
    for &x0 in &[-0.7, -0.31, 0.0, 0.05, 0.123, 0.5, xmin, 0.9] {
        for &f in &[5.0, -5.0, 7.0] {
            let mut plant = new_plant(p, None, 1e-10, st(x0, 0.0, 0.0, 0.0), f);
            assert!(plant.is_stuck());
            for _ in 0..20 {
                step(&mut plant, f, 0.1);
                let s = plant.state();
                assert!(s.x == x0 && s.x_dot == 0.0, "x0 {x0}, F {f}: moved to {s:?}");
            }
            assert_eq!(plant.state(), st(x0, 0.0, 0.0, 0.0));
        }
    }
    // At the weakest spot, 7.25 N holds and 7.35 N breaks away.
    let mut plant = new_plant(p, None, 1e-10, st(xmin, 0.0, 0.0, 0.0), 0.0);
    for _ in 0..20 {
        step(&mut plant, 7.25, 0.1);
        assert_eq!(plant.state(), st(xmin, 0.0, 0.0, 0.0));
    }
    for &f in &[7.35, -7.35] {
        let mut plant = new_plant(p, None, 1e-11, st(xmin, 0.0, 0.0, 0.0), 0.0);
        let t = 0.01;
        step(&mut plant, f, t);
        let s = plant.state();
        assert!(!plant.is_stuck(), "F {f} exceeds Fs(xmin) = {fmin}: must slide");
        assert!(s.x_dot * f > 0.0 && (s.x - xmin) * f > 0.0, "F {f}: {s:?}");
        // Upright bob at rest does not load the cart at first: x'' = (F - Fs)/M (cart mass only).
        let acc = (f.abs() - fmin) / CART_MASS;
        let expect = 0.5 * acc * t * t;
        assert!(((s.x - xmin).abs() - expect).abs() < 0.01 * expect, "F {f}: moved {} vs {expect}", s.x - xmin);
        assert!((s.x_dot.abs() - acc * t).abs() < 0.01 * acc * t, "F {f}: v {} vs {}", s.x_dot, acc * t);
    }
    // The threshold is sharp: 1e-6 N under the level holds, 1e-6 N over breaks away.
    let mut plant = new_plant(p, None, 1e-10, st(xmin, 0.0, 0.0, 0.0), 0.0);
    step(&mut plant, fmin - 1e-6, 0.2);
    assert!(plant.is_stuck() && plant.state() == st(xmin, 0.0, 0.0, 0.0));
    step(&mut plant, fmin + 1e-6, 0.2);
    assert!(!plant.is_stuck() && plant.state().x_dot > 0.0, "{:?}", plant.state());
}

// ---------------------------------------------------------------------------------------------
// 7. Communication-step independence through stick-slip.
// ---------------------------------------------------------------------------------------------

const PROFILE: [f64; 20] = [
    5.0, 15.0, 0.0, -18.0, 6.0, 25.0, -4.0, -30.0, 2.0, 12.0, 0.0, -9.0, 20.0, -6.0, 7.0, -25.0, 3.0, 16.0, -1.0, 10.0,
];

/// Run the profile with communication step `ms` milliseconds; return the state (and the stuck
/// flag) at every 10 ms point.
fn run_profile(ms: usize, s0: State) -> (Vec<[f64; 4]>, Vec<bool>) {
    let mut plant = new_plant(params(PEND_MASS, paper_friction()), None, 1e-10, s0, PROFILE[0]);
    let h = ms as f64 * 1e-3;
    let mut states = vec![arr(&s0)];
    let mut stuck = vec![plant.is_stuck()];
    let total_ms = 100 * PROFILE.len();
    for k in 0..total_ms / ms {
        let f = PROFILE[k * ms / 100];
        step(&mut plant, f, h);
        if ((k + 1) * ms) % 10 == 0 {
            states.push(arr(&plant.state()));
            stuck.push(plant.is_stuck());
        }
    }
    (states, stuck)
}

#[test]
fn t7_communication_step_independence_with_stick_slip() {
    for &th0 in &[0.02, 2.0] {
        let s0 = st(0.1, 0.0, th0, 0.0);
        let (fine, fine_stuck) = run_profile(1, s0);
        let (coarse, coarse_stuck) = run_profile(10, s0);
        assert_eq!(fine.len(), coarse.len());
        let mut worst: f64 = 0.0;
        let mut at = 0;
        for k in 0..fine.len() {
            let d = max_abs_diff(&fine[k], &coarse[k]);
            if d > worst {
                worst = d;
                at = k;
            }
        }
        // The run must really stick and slip, in both directions.
        let n_stuck = fine_stuck.iter().filter(|&&b| b).count();
        let n_pos = fine.iter().filter(|s| s[1] > 0.0).count();
        let n_neg = fine.iter().filter(|s| s[1] < 0.0).count();
        assert!(n_stuck > 5 && n_pos > 5 && n_neg > 5, "theta0 {th0}: stuck {n_stuck}, +v {n_pos}, -v {n_neg}");
        assert!(
            worst < 1e-8,
            "theta0 {th0}: 1 ms and 10 ms runs differ by {worst:e} at t = {} s\n 1 ms: {:?} stuck {}\n10 ms: {:?} stuck {}",
            at as f64 * 0.01,
            fine[at],
            fine_stuck[at],
            coarse[at],
            coarse_stuck[at]
        );
    }
}

// ---------------------------------------------------------------------------------------------
// 8. End stops.
// ---------------------------------------------------------------------------------------------

/// Step `plant` with `f` in `hc` steps until `hit` says the impact has happened; then bisect
/// within that step (on clones) for the states just before and just after the impact.
fn bracket_impact(plant: &mut Plant, f: f64, hc: f64, hit: impl Fn(&Plant) -> bool) -> (State, State) {
    let mut t = 0.0;
    loop {
        let before = plant.clone();
        step(plant, f, hc);
        t += hc;
        assert!(t < 10.0, "no impact");
        if hit(plant) {
            let (mut lo, mut hi) = (0.0, hc);
            while hi - lo > 1e-11 {
                let mid = 0.5 * (lo + hi);
                let mut p = before.clone();
                step(&mut p, f, mid);
                if hit(&p) {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            let mut a = before.clone();
            if lo > 0.0 {
                step(&mut a, f, lo);
            }
            let mut b = before.clone();
            step(&mut b, f, hi);
            return (a.state(), b.state());
        }
    }
}

#[test]
fn t8a_plastic_stop_with_pendulum() {
    let stops = Some(EndStops { half_length: 1.0, restitution: 0.0 });
    let p = params(PEND_MASS, no_friction());
    let f = 10.0;
    let mut plant = new_plant(p, stops, 1e-11, st(0.9, 0.0, 2.8, 0.0), f);
    let (a, b) = bracket_impact(&mut plant, f, 1e-3, |p| p.state().x_dot <= 0.0 || p.state().x >= 1.0);
    assert!(a.x < 1.0 && a.x > 1.0 - 1e-9 && a.x_dot > 0.3, "just before: {a:?}");
    assert_eq!(b.x, 1.0);
    assert_eq!(b.x_dot, 0.0);
    let dv = b.x_dot - a.x_dot;
    let expect_dw = -a.theta.cos() * dv / PEND_LEN;
    assert!(((b.theta_dot - a.theta_dot) - expect_dw).abs() < 1e-7, "dw {} vs {expect_dw}", b.theta_dot - a.theta_dot);
    assert!((b.theta - a.theta).abs() < 1e-9);
    // Plastic impact of the cart alone: it loses 0.5 (M + m sin^2 th) v^2.
    let lost = paper_energy(PEND_MASS, &a) - paper_energy(PEND_MASS, &b);
    let expect = 0.5 * (CART_MASS + PEND_MASS * a.theta.sin().powi(2)) * a.x_dot * a.x_dot;
    assert!((lost - expect).abs() < 1e-8, "energy lost {lost} vs {expect}");

    // Stays at the stop while pushed, exactly, whatever the bob does.
    assert!(matches!(plant.mode(), Mode::Stuck { stop: Some(s) } if s > 0.0), "{:?}", plant.mode());
    for _ in 0..1000 {
        step(&mut plant, f, 1e-3);
        let s = plant.state();
        assert!(s.x == 1.0 && s.x_dot == 0.0, "left the stop: {s:?}");
        // The stop is able to hold: the bob's pull never beats the push here.
        assert!(holding_force(PEND_MASS, s.theta, s.theta_dot, f) < 0.0);
    }
    // Pull: it leaves the stop inwards.
    step(&mut plant, -10.0, 0.05);
    let s = plant.state();
    assert!(s.x < 1.0 && s.x_dot < 0.0, "did not leave the stop: {s:?}");
}

#[test]
fn t8b_plastic_stop_never_overshoots() {
    let stops = Some(EndStops { half_length: 1.0, restitution: 0.0 });
    let p = params(PEND_MASS, paper_friction());
    let mut plant = new_plant(p, stops, 1e-10, st(0.0, 0.0, 0.3, 0.0), 0.0);
    for k in 0..2000 {
        let f = if k < 1000 { 40.0 } else { -40.0 };
        step(&mut plant, f, 1e-3);
        let s = plant.state();
        assert!(s.x.abs() <= 1.0, "beyond the stop: {s:?}");
    }
}

#[test]
fn t8c_elastic_stop_block() {
    let stops = Some(EndStops { half_length: 1.0, restitution: 0.5 });
    let mut plant = new_plant(params(TINY, no_friction()), stops, 1e-11, st(0.0, 0.8, 0.0, 0.0), 0.0);
    let (a, b) = bracket_impact(&mut plant, 0.0, 0.01, |p| p.state().x_dot < 0.0);
    assert!((a.x_dot - 0.8).abs() < 1e-12, "before: {a:?}");
    assert!((b.x_dot + 0.5 * a.x_dot).abs() < 1e-9, "after: {b:?}");
    assert!((b.x - 1.0).abs() < 1e-9);
    let dv = b.x_dot - a.x_dot;
    let expect_dw = -a.theta.cos() * dv / PEND_LEN;
    assert!(((b.theta_dot - a.theta_dot) - expect_dw).abs() < 1e-7, "dw {} vs {expect_dw}", b.theta_dot - a.theta_dot);
    // Afterwards it runs back at 0.4 m/s: impact at t = 1.25 s, so x(2 s) = 1 - 0.4 * 0.75.
    let mut fresh = new_plant(params(TINY, no_friction()), stops, 1e-11, st(0.0, 0.8, 0.0, 0.0), 0.0);
    for _ in 0..200 {
        step(&mut fresh, 0.0, 0.01);
    }
    let s = fresh.state();
    assert!((s.x - 0.7).abs() < 1e-8 && (s.x_dot + 0.4).abs() < 1e-8, "at 2 s: {s:?}");
}

// ---------------------------------------------------------------------------------------------
// 9. Refused parameters and steps.
// ---------------------------------------------------------------------------------------------

#[test]
fn t9_bad_parameters_and_steps_refused() {
    let s0 = st(0.0, 0.0, 0.1, 0.0);
    let mut p = params(PEND_MASS, no_friction());
    p.cart_mass = -1.0;
    let e = Plant::new(p, None, 1e-8, s0, 0.0).expect_err("negative cart mass accepted");
    assert_eq!(e.parameter, "cart_mass", "{e}");

    let mut p = params(PEND_MASS, no_friction());
    p.pendulum_length = 0.0;
    let e = Plant::new(p, None, 1e-8, s0, 0.0).expect_err("zero length accepted");
    assert_eq!(e.parameter, "pendulum_length", "{e}");

    let fr = RailFriction { position_dependent: true, f0: 1.0, a: 3.0, b: 0.0, k: FR_K, coulomb: 0.0 };
    let e = Plant::new(params(PEND_MASS, fr), None, 1e-8, s0, 0.0).expect_err("negative friction level accepted");
    assert!(e.parameter.starts_with("friction"), "{e}");

    let mut plant = new_plant(params(PEND_MASS, paper_friction()), None, 1e-8, s0, 0.0);
    let before = plant.clone();
    for h in [0.0, f64::NAN, -1e-3, f64::INFINITY] {
        assert!(matches!(plant.step(0.0, h), Err(StepError::InvalidStepSize(_))), "h = {h} accepted");
    }
    for f in [f64::NAN, f64::INFINITY] {
        assert!(matches!(plant.step(f, 1e-3), Err(StepError::InvalidForce(_))), "force {f} accepted");
    }
    assert_eq!(plant, before, "a refused step changed the plant");
}
