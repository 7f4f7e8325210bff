//! The first-order drive lag `tau dF/dt = F_map - F` checked independently: against its closed
//! form, against a 5-state integration of the lag as an ODE by another method, against the
//! momentum and energy balances of the frictionless plant, against the closed-form breakaway
//! instant of a stuck cart, and together with the delay. Every expected value comes from the
//! physics written here, not from the code under test.

use ipc_physics::{Actuator, ActuatorParams, Mode, Plant, PlantParams, RailFriction, State};

const CART_MASS: f64 = 2.1;
const PEND_MASS: f64 = 0.65;
const PEND_LEN: f64 = 0.3729;
const GRAV: f64 = 9.81;

fn lagged(tau: f64) -> ActuatorParams {
    ActuatorParams { time_constant: tau, ..ActuatorParams::IDEAL }
}

fn coulomb(level: f64) -> RailFriction {
    RailFriction { position_dependent: false, f0: 0.0, a: 0.0, b: 0.0, k: 0.0, coulomb: level }
}

/// A block: the pendulum's mass is negligible, so `M x'' = F + rail force`.
fn block(rail_friction: RailFriction) -> PlantParams {
    PlantParams { pendulum_mass: 1e-12, rail_friction, ..PlantParams::PAPER }
}

/// Mechanical energy from the Cartesian velocities of cart and bob (not `PlantParams::energy`).
fn energy(s: &State) -> f64 {
    let (c, sn) = (s.theta.cos(), s.theta.sin());
    let vx = s.x_dot + PEND_LEN * c * s.theta_dot;
    let vy = -PEND_LEN * sn * s.theta_dot;
    0.5 * CART_MASS * s.x_dot * s.x_dot + 0.5 * PEND_MASS * (vx * vx + vy * vy) + PEND_MASS * GRAV * PEND_LEN * c
}

/// Horizontal momentum of cart and bob.
fn momentum(s: &State) -> f64 {
    CART_MASS * s.x_dot + PEND_MASS * (s.x_dot + PEND_LEN * s.theta.cos() * s.theta_dot)
}

/// With the lag at 0 the applied force is the static map of the command in effect, bit for
/// bit, and the plant moves exactly as under that force held over the step.
#[test]
fn without_lag_the_applied_force_is_the_static_map() {
    let drive = ActuatorParams { gain: 0.8, deadzone: 1.5, force_limit: 9.0, ..ActuatorParams::IDEAL };
    let p = PlantParams { rail_friction: RailFriction::PAPER, ..PlantParams::PAPER };
    let start = State { theta: 0.2, ..State::default() };
    let mut through_drive = Plant::new(p, None, 1e-10, start, drive.force(3.0)).unwrap();
    let mut direct = through_drive.clone();
    let mut act = Actuator::new(drive, 0.0, 3.0);
    assert_eq!(act.applied_force(), drive.force(3.0));
    let h = 4e-3;
    for k in 0..300 {
        let command = 14.0 * (k as f64 * 0.05).sin();
        act.drive(&mut through_drive, k as f64 * h, h, command).unwrap();
        // The map written out here: gain after the dead zone, then the clamp.
        let beyond = (command.abs() - 1.5).max(0.0);
        let map = (0.8 * beyond * command.signum()).clamp(-9.0, 9.0);
        assert_eq!(act.applied_force(), map, "step {k}");
        // The drive steps to the communication point `t + h`, i.e. by `(t + h) - t`.
        let t = k as f64 * h;
        direct.step(map, (t + h) - t).unwrap();
        assert_eq!(through_drive, direct, "step {k}");
    }
}

/// (1) A constant command from the lag at rest at 0: `F(t) = F_map (1 - exp(-t/tau))`, for any
/// communication step, with the force limit applied to the lag's input.
#[test]
fn constant_command_from_rest_follows_the_closed_form() {
    for (gain, deadzone, limit, command, map) in
        [(1.0, 0.0, 0.0, 7.5, 7.5), (0.8, 1.0, 0.0, -10.0, -7.2), (1.0, 0.0, 18.0, 50.0, 18.0)]
    {
        for (tau, h) in [(0.02f64, 1e-3f64), (0.02, 7e-3), (0.3, 1e-2), (1e-4, 1e-3)] {
            let drive =
                ActuatorParams { gain, deadzone, force_limit: limit, time_constant: tau, ..ActuatorParams::IDEAL };
            let mut plant = Plant::new(block(RailFriction::NONE), None, 1e-10, State::default(), 0.0).unwrap();
            let mut act = Actuator::new(drive, 0.0, 0.0);
            let mut largest: f64 = 0.0;
            for k in 0..(0.6 / h).round() as usize {
                act.drive(&mut plant, k as f64 * h, h, command).unwrap();
                let t = (k + 1) as f64 * h;
                let expected = map * (1.0 - (-t / tau).exp());
                assert!(
                    (act.applied_force() - expected).abs() < 1e-9,
                    "tau {tau} h {h} t {t}: {} vs {expected}",
                    act.applied_force()
                );
                largest = largest.max(act.applied_force().abs());
            }
            if limit > 0.0 {
                assert!(largest <= limit, "the lagged force {largest} exceeds the limit {limit}");
            }
        }
    }
}

/// The frictionless cart-pendulum with viscous friction and pivot damping, and the lag as a
/// fifth state, integrated by the classical fixed-step RK4 (a method the plant does not use).
fn rk4_reference(p: &PlantParams, tau: f64, y0: [f64; 5], commands: &[f64], h: f64, substeps: usize) -> Vec<[f64; 5]> {
    let f = |y: &[f64; 5], target: f64| {
        let cart_force = y[4] - p.cart_viscous_friction * y[1];
        // Accelerations from the Lagrangian of the point mass, written out here.
        let (s, c) = y[2].sin_cos();
        let (m, mc, l, g) = (PEND_MASS, CART_MASS, PEND_LEN, GRAV);
        let torque = p.pivot_damping * y[3];
        // [M+m, m l c; m l c, m l^2] [x'', th''] = [F + m l th'^2 s, m g l s - torque]
        let (a11, a12, a22) = (mc + m, m * l * c, m * l * l);
        let (b1, b2) = (cart_force + m * l * y[3] * y[3] * s, m * g * l * s - torque);
        let det = a11 * a22 - a12 * a12;
        let xa = (b1 * a22 - a12 * b2) / det;
        let ta = (a11 * b2 - a12 * b1) / det;
        [y[1], xa, y[3], ta, (target - y[4]) / tau]
    };
    let dt = h / substeps as f64;
    let mut y = y0;
    let mut out = Vec::new();
    for &target in commands {
        for _ in 0..substeps {
            let k1 = f(&y, target);
            let k2 = f(&std::array::from_fn(|i| y[i] + 0.5 * dt * k1[i]), target);
            let k3 = f(&std::array::from_fn(|i| y[i] + 0.5 * dt * k2[i]), target);
            let k4 = f(&std::array::from_fn(|i| y[i] + dt * k3[i]), target);
            y = std::array::from_fn(|i| y[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
        }
        out.push(y);
    }
    out
}

fn step_commands(n: usize) -> Vec<f64> {
    (0..n)
        .map(|k| {
            if k < 20 {
                15.0
            } else if k < 45 {
                -8.0
            } else {
                3.0
            }
        })
        .collect()
}

/// The lagged plant, stepped with `commands` (one per step of `h`), as `[x, x_dot, theta, theta_dot, F]`.
fn lagged_run(p: PlantParams, tau: f64, tol: f64, start: State, commands: &[f64], h: f64) -> Vec<[f64; 5]> {
    let mut plant = Plant::new(p, None, tol, start, 0.0).unwrap();
    let mut act = Actuator::new(lagged(tau), 0.0, 0.0);
    (0..commands.len())
        .map(|k| {
            act.drive(&mut plant, k as f64 * h, h, commands[k]).unwrap();
            let s = plant.state();
            [s.x, s.x_dot, s.theta, s.theta_dot, act.applied_force()]
        })
        .collect()
}

fn max_difference(a: &[[f64; 5]], b: &[[f64; 5]]) -> f64 {
    a.iter().zip(b).flat_map(|(u, v)| (0..5).map(move |i| (u[i] - v[i]).abs())).fold(0.0, f64::max)
}

/// (2) The step response of the whole plant converges against a tight-tolerance reference
/// (1e-12 vs 1e-10 vs 1e-8), with stick-slip on; and, friction off, it agrees with the lag
/// integrated as a fifth ODE state by RK4.
#[test]
fn step_response_converges_and_matches_the_lag_as_an_ode() {
    let (h, tau) = (1e-2, 0.04);
    let commands = step_commands(70);
    let start = State { theta: 0.25, ..State::default() };
    let rough = PlantParams { rail_friction: coulomb(4.0), pivot_damping: 0.01, ..PlantParams::PAPER };
    let reference = lagged_run(rough, tau, 1e-12, start, &commands, h);
    let e8 = max_difference(&lagged_run(rough, tau, 1e-8, start, &commands, h), &reference);
    let e10 = max_difference(&lagged_run(rough, tau, 1e-10, start, &commands, h), &reference);
    assert!(e8 < 1e-5 && e10 < e8 / 4.0, "errors against tol 1e-12: {e8:e} (1e-8), {e10:e} (1e-10)");

    // The independent reference has no stick-slip: viscous friction and pivot damping only.
    let smooth = PlantParams { cart_viscous_friction: 0.7, pivot_damping: 0.01, ..PlantParams::PAPER };
    let plant = lagged_run(smooth, tau, 1e-12, start, &commands, h);
    let ode = rk4_reference(&smooth, tau, [0.0, 0.0, 0.25, 0.0, 0.0], &commands, h, 400);
    let d = max_difference(&plant, &ode);
    assert!(d < 1e-9, "plant vs RK4 of the 5-state ODE: {d:e}");
    // The lag matters at this scale: without it the trajectory is far from the ODE's.
    let unlagged = lagged_run(smooth, 0.0, 1e-12, start, &commands, h);
    assert!(max_difference(&unlagged, &ode) > 1e-2);
}

/// Integral of the lagged force over `[0, s]` from `F(0) = start` towards `target`.
fn impulse(start: f64, target: f64, tau: f64, s: f64) -> f64 {
    target * s + tau * (start - target) * (1.0 - (-s / tau).exp())
}

/// (3) Friction off: the momentum gained equals the impulse of the lagged force (exact, from
/// its closed form), and the energy gained equals the work of the applied force,
/// `integral F x_dot dt`, by Simpson's rule on a fine grid (F smooth: one constant command).
#[test]
fn momentum_and_energy_balance_the_lagged_force() {
    let (tau, command, start_force) = (0.05, 9.0, -3.0);
    let p = PlantParams::PAPER;
    let s0 = State { theta: 0.3, theta_dot: -0.5, ..State::default() };
    let mut plant = Plant::new(p, None, 1e-12, s0, start_force).unwrap();
    let mut act = Actuator::new(lagged(tau), 0.0, start_force);
    let h = 2e-4;
    let n = 2000; // 0.4 s, even for Simpson
    let (mut power, mut states) = (vec![start_force * s0.x_dot], vec![s0]);
    for k in 0..n {
        act.drive(&mut plant, k as f64 * h, h, command).unwrap();
        let s = plant.state();
        power.push(act.applied_force() * s.x_dot);
        states.push(s);
    }
    for (k, s) in states.iter().enumerate() {
        let gained = momentum(s) - momentum(&s0);
        let expected = impulse(start_force, command, tau, k as f64 * h);
        assert!((gained - expected).abs() < 1e-10, "t {}: momentum {gained} vs impulse {expected}", k as f64 * h);
    }
    let work = h / 3.0
        * (power[0] + power[n] + (1..n).map(|i| if i % 2 == 1 { 4.0 * power[i] } else { 2.0 * power[i] }).sum::<f64>());
    let gained = energy(&states[n]) - energy(&s0);
    assert!((gained - work).abs() < 1e-9, "energy gained {gained} vs work {work}");
    assert!(work.abs() > 1.0, "the check is not trivial: work {work} J");
}

/// (4) A cart stuck under a staircase ramp of the command, lagged: it breaks away exactly
/// when the lagged force reaches the static friction level (closed form of the lag on each
/// stair), and slides as the closed form of `M x'' = F(t) - F_s` says from then on.
#[test]
fn stuck_cart_breaks_away_when_the_lagged_force_reaches_the_static_limit() {
    let (level, tau, h, rate) = (5.0, 0.03, 5e-3, 40.0); // command rises 40 N/s, in stairs of h
    let p = block(coulomb(level));
    let mut plant = Plant::new(p, None, 1e-12, State::default(), 0.0).unwrap();
    let mut act = Actuator::new(lagged(tau), 0.0, 0.0);
    let command = |k: usize| rate * k as f64 * h;
    // Closed form: on stair k the force is T + (F_k - T) exp(-s/tau), T = command(k).
    let mut force = 0.0;
    let mut breakaway = None;
    // Velocity and position of the block by the closed form once it slides.
    let (mut v, mut x) = (0.0, 0.0);
    for k in 0..60 {
        let target = command(k);
        let decay = |s: f64| (-s / tau).exp();
        let at = |s: f64| target + (force - target) * decay(s);
        // Integrals of F - level over [a, b] of this stair, once and twice (relative to a).
        let once = |a: f64, b: f64| impulse(at(a), target, tau, b - a) - level * (b - a);
        let twice = |a: f64, b: f64| {
            let d = b - a;
            let f0 = at(a);
            target * d * d / 2.0 + tau * (f0 - target) * (d - tau * (1.0 - decay(d))) - level * d * d / 2.0
        };
        match breakaway {
            None if at(h) > level => {
                // F reaches the level inside this stair: s* = -tau ln((T - level) / (T - F_k)).
                let s_star = -tau * ((target - level) / (target - force)).ln();
                breakaway = Some(k as f64 * h + s_star);
                v = once(s_star, h) / CART_MASS;
                x = twice(s_star, h) / CART_MASS;
            }
            None => {}
            Some(_) => {
                x += v * h + twice(0.0, h) / CART_MASS;
                v += once(0.0, h) / CART_MASS;
            }
        }
        force = at(h);
        act.drive(&mut plant, k as f64 * h, h, target).unwrap();
        let s = plant.state();
        assert!((act.applied_force() - force).abs() < 1e-11, "stair {k}: force {} vs {force}", act.applied_force());
        match breakaway {
            None => {
                assert_eq!((s.x, s.x_dot), (0.0, 0.0), "stair {k}: moved before the breakaway");
                assert!(matches!(plant.mode(), Mode::Stuck { .. }), "stair {k}");
            }
            Some(_) => {
                assert!((s.x_dot - v).abs() < 1e-12, "stair {k}: v {} vs {v}", s.x_dot);
                assert!((s.x - x).abs() < 1e-13, "stair {k}: x {} vs {x}", s.x);
            }
        }
    }
    let t_star = breakaway.expect("the cart never broke away");
    // The lag delays the breakaway by about tau against the static map's instant.
    let unlagged = level / rate;
    assert!(t_star - unlagged > 0.5 * tau, "breakaway at {t_star} s vs {unlagged} s without lag");
}

/// (5) Lag and delay: the lag starts exactly `delay` after the command, whatever the
/// communication step; the block moves by the double integral of the lagged force from then.
#[test]
fn the_lag_starts_exactly_after_the_delay() {
    let (force, tau) = (4.2, 0.02);
    for (h, delay) in [(1e-3f64, 0.0123f64), (1e-2, 0.0123), (5e-3, 0.005), (3e-3, 0.0)] {
        let p = block(RailFriction::NONE);
        let mut plant = Plant::new(p, None, 1e-12, State::default(), 0.0).unwrap();
        let mut act = Actuator::new(ActuatorParams { delay, time_constant: tau, ..ActuatorParams::IDEAL }, 0.0, 0.0);
        for k in 0..(0.15 / h).round() as usize {
            act.drive(&mut plant, k as f64 * h, h, force).unwrap();
            let t = (k + 1) as f64 * h;
            let s = (t - delay).max(0.0);
            let applied = force * (1.0 - (-s / tau).exp());
            let x = force / CART_MASS * (s * s / 2.0 - tau * (s - tau * (1.0 - (-s / tau).exp())));
            assert!(
                (act.applied_force() - applied).abs() < 1e-12,
                "h {h} delay {delay} t {t}: {} vs {applied}",
                act.applied_force()
            );
            assert!((plant.state().x - x).abs() < 1e-13, "h {h} delay {delay} t {t}: x {} vs {x}", plant.state().x);
        }
    }
}

/// The drive alone (`warm_up`, no plant) ends with the lag and the pending commands exactly
/// where `drive` leaves them: a simulation started after a warm-up continues as one driven
/// from the start (the force on the cart and the plant afterwards bit for bit).
#[test]
fn warm_up_leaves_the_drive_as_driving_the_plant_does() {
    let params = ActuatorParams { delay: 0.0123, time_constant: 0.04, gain: 0.9, ..ActuatorParams::IDEAL };
    let command = |k: usize| 10.0 * (k as f64 * 0.11).sin() + if k % 9 < 3 { 4.0 } else { 0.0 };
    let h = 5e-3;
    let p = PlantParams { cart_viscous_friction: 0.5, ..PlantParams::PAPER };
    let mut plant = Plant::new(p, None, 1e-10, State::default(), 0.0).unwrap();
    let mut driven = Actuator::new(params, 0.0, 1.0);
    let mut warmed = Actuator::new(params, 0.0, 1.0);
    for k in 0..80 {
        driven.drive(&mut plant, k as f64 * h, h, command(k)).unwrap();
        warmed.warm_up(k as f64 * h, h, command(k)).unwrap();
        assert_eq!(warmed.applied_force(), driven.applied_force(), "step {k}");
    }
    assert_eq!(warmed, driven);
    // From here both drive a copy of the same plant.
    let mut other = plant.clone();
    for k in 80..120 {
        driven.drive(&mut plant, k as f64 * h, h, command(k)).unwrap();
        warmed.drive(&mut other, k as f64 * h, h, command(k)).unwrap();
    }
    assert_eq!((plant, driven.applied_force()), (other, warmed.applied_force()));
}
