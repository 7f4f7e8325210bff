//! Independent checks of the wider physics (issue 11): physical pendulum (`pendulum_inertia`),
//! cart spring, Stribeck friction, quadratic drag of cart and pendulum, constant cart force and
//! drive saturation.
//!
//! The expected values come from physics written here: the Lagrangian of the cart and a rigid
//! pendulum from the velocity of its centre of mass, differentiated numerically (Euler-Lagrange
//! by finite differences), the energy written from the same geometry, the power of the
//! dissipative forces, and closed forms / a fixed-step RK4 for a block on the rail. None of the
//! crate's formulas is used for an expected value.

use ipc_physics::{Actuator, ActuatorParams, EndStops, Plant, PlantParams, RailFriction, State};

const CART_MASS: f64 = 2.1;
const PEND_MASS: f64 = 0.65;
const GRAV: f64 = 9.81;

/// Every new effect, in the test's own names.
#[derive(Clone, Copy, Debug)]
struct Physics {
    cart_mass: f64,
    mass: f64,
    /// Pivot to centre of mass.
    l: f64,
    /// Inertia about the centre of mass.
    j: f64,
    g: f64,
    k: f64,
    x_rest: f64,
    /// Constant force towards +x.
    f_const: f64,
    /// Kinetic (Coulomb) level and Stribeck excess, velocity.
    f_kin: f64,
    f_str: f64,
    v_str: f64,
    b: f64,
    c_x: f64,
    c_piv: f64,
    tau_c: f64,
    w_eps: f64,
    c_th: f64,
}

impl Physics {
    /// A uniform rod of 0.5 m (l = 0.25 m, J = m L^2 / 12) with every effect on.
    fn all_on() -> Physics {
        Physics {
            cart_mass: CART_MASS,
            mass: PEND_MASS,
            l: 0.25,
            j: PEND_MASS * 0.5 * 0.5 / 12.0,
            g: GRAV,
            k: 25.0,
            x_rest: 0.12,
            f_const: -0.8,
            f_kin: 2.0,
            f_str: 1.5,
            v_str: 0.02,
            b: 0.7,
            c_x: 1.3,
            c_piv: 0.004,
            tau_c: 0.002,
            w_eps: 0.05,
            c_th: 0.003,
        }
    }

    fn frictionless(self) -> Physics {
        Physics { f_const: 0.0, f_kin: 0.0, f_str: 0.0, b: 0.0, c_x: 0.0, c_piv: 0.0, tau_c: 0.0, c_th: 0.0, ..self }
    }

    /// The crate's parameters, field by field.
    fn params(&self) -> PlantParams {
        PlantParams {
            cart_mass: self.cart_mass,
            pendulum_mass: self.mass,
            pendulum_length: self.l,
            pendulum_inertia: self.j,
            gravity: self.g,
            cart_viscous_friction: self.b,
            cart_quadratic_drag: self.c_x,
            cart_spring_stiffness: self.k,
            cart_spring_rest_position: self.x_rest,
            cart_constant_force: self.f_const,
            cart_stribeck_friction: self.f_str,
            cart_stribeck_velocity: self.v_str,
            pivot_damping: self.c_piv,
            pivot_coulomb_friction: self.tau_c,
            pivot_friction_velocity: self.w_eps,
            pendulum_quadratic_drag: self.c_th,
            cart_fixed: false,
            rail_friction: RailFriction { coulomb: self.f_kin, ..RailFriction::NONE },
        }
    }

    /// L = T - V from the velocity of each body's centre of mass.
    fn lagrangian(&self, q: [f64; 2], qd: [f64; 2]) -> f64 {
        let ([x, th], [v, w]) = (q, qd);
        // Pendulum centre of mass at (x + l sin th, l cos th).
        let (vx, vy) = (v + self.l * th.cos() * w, -self.l * th.sin() * w);
        let t = 0.5 * self.cart_mass * v * v + 0.5 * self.mass * (vx * vx + vy * vy) + 0.5 * self.j * w * w;
        let u = self.mass * self.g * self.l * th.cos() + 0.5 * self.k * (x - self.x_rest).powi(2);
        t - u
    }

    fn energy(&self, s: &State) -> f64 {
        let (x, th, v, w) = (s.x, s.theta, s.x_dot, s.theta_dot);
        let (vx, vy) = (v + self.l * th.cos() * w, -self.l * th.sin() * w);
        0.5 * self.cart_mass * v * v
            + 0.5 * self.mass * (vx * vx + vy * vy)
            + 0.5 * self.j * w * w
            + self.mass * self.g * self.l * th.cos()
            + 0.5 * self.k * (x - self.x_rest).powi(2)
    }

    /// Non-conservative generalised forces on a cart sliding at `v != 0` under drive `f`.
    fn generalised_forces(&self, x: f64, v: f64, w: f64, f: f64) -> [f64; 2] {
        let _ = x;
        let dry = (self.f_kin + self.f_str * (-(v / self.v_str).powi(2)).exp()) * v.signum();
        let q_x = f + self.f_const - dry - self.b * v - self.c_x * v.abs() * v;
        let torque = self.c_piv * w + self.tau_c * w / (w * w + self.w_eps * self.w_eps).sqrt() + self.c_th * w.abs() * w;
        [q_x, -torque]
    }

    /// Power of the non-conservative forces on a moving cart (spring and gravity are in E).
    fn power(&self, s: &State, f: f64) -> f64 {
        let q = self.generalised_forces(s.x, s.x_dot, s.theta_dot, f);
        q[0] * s.x_dot + q[1] * s.theta_dot
    }

    /// Accelerations from Euler-Lagrange, d/dt dL/dqd - dL/dq = Q, all derivatives of L by
    /// fourth-order central differences: M qdd = Q + dL/dq - (d2L/dqd dq) qd.
    fn euler_lagrange(&self, s: &State, f: f64) -> [f64; 2] {
        let q = [s.x, s.theta];
        let qd = [s.x_dot, s.theta_dot];
        let e = 1e-3;
        let d = |g: &dyn Fn(f64) -> f64| (g(-2.0 * e) - 8.0 * g(-e) + 8.0 * g(e) - g(2.0 * e)) / (12.0 * e);
        let add = |a: [f64; 2], i: usize, h: f64| {
            let mut b = a;
            b[i] += h;
            b
        };
        let momentum = |i: usize, q: [f64; 2], qd: [f64; 2]| d(&|h| self.lagrangian(q, add(qd, i, h)));
        let mut mass = [[0.0; 2]; 2];
        let mut rhs = self.generalised_forces(s.x, s.x_dot, s.theta_dot, f);
        for i in 0..2 {
            rhs[i] += d(&|h| self.lagrangian(add(q, i, h), qd));
            for j in 0..2 {
                mass[i][j] = d(&|h| momentum(i, q, add(qd, j, h)));
                rhs[i] -= d(&|h| momentum(i, add(q, j, h), qd)) * qd[j];
            }
        }
        let det = mass[0][0] * mass[1][1] - mass[0][1] * mass[1][0];
        [(rhs[0] * mass[1][1] - mass[0][1] * rhs[1]) / det, (mass[0][0] * rhs[1] - mass[1][0] * rhs[0]) / det]
    }
}

/// Deterministic pseudo-random numbers in [lo, hi) (no crate dependency for a test).
struct Lcg(u64);
impl Lcg {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// Accelerations of the plant itself, from its velocities after short steps (Richardson
/// extrapolation of the one-sided difference), so the whole step path is exercised.
fn plant_accelerations(p: PlantParams, s: State, f: f64) -> [f64; 2] {
    let diff = |h: f64| {
        let mut plant = Plant::new(p, None, 1e-14, s, f).unwrap();
        plant.step(f, h).unwrap();
        let e = plant.state();
        [(e.x_dot - s.x_dot) / h, (e.theta_dot - s.theta_dot) / h]
    };
    let (a, b) = (diff(2e-5), diff(1e-5));
    [2.0 * b[0] - a[0], 2.0 * b[1] - a[1]]
}

#[test]
fn equations_of_motion_match_euler_lagrange_with_every_effect() {
    let mut rng = Lcg(7);
    let (mut worst_closed, mut worst_stepped) = (0.0f64, 0.0f64);
    for (label, phys) in [
        ("physical pendulum, all effects", Physics::all_on()),
        ("point mass, all effects", Physics { j: 0.0, l: 0.3729, ..Physics::all_on() }),
        ("physical pendulum, frictionless", Physics::all_on().frictionless()),
    ] {
        let p = phys.params();
        for _ in 0..40 {
            let v = rng.uniform(0.05, 1.5) * if rng.uniform(0.0, 1.0) < 0.5 { -1.0 } else { 1.0 };
            let s = State { x: rng.uniform(-0.8, 0.8), x_dot: v, theta: rng.uniform(-3.1, 3.1), theta_dot: rng.uniform(-8.0, 8.0) };
            let f = rng.uniform(-30.0, 30.0);
            let want = phys.euler_lagrange(&s, f);
            // The crate's closed form, with the cart force the plant sums for a sliding cart.
            let d = if phys.f_kin + phys.f_str > 0.0 { v.signum() } else { 0.0 };
            let (xa, ta) = p.accelerations(s.theta, s.theta_dot, p.sliding_cart_force(d, s.x, s.x_dot, f));
            let scale = 1.0 + want[0].abs().max(want[1].abs());
            worst_closed = worst_closed.max((xa - want[0]).abs().max((ta - want[1]).abs()) / scale);
            assert!(
                (xa - want[0]).abs() < 1e-7 * scale && (ta - want[1]).abs() < 1e-7 * scale,
                "{label}, {s:?}, F {f}: plant ({xa}, {ta}) vs Euler-Lagrange {want:?}"
            );
            // And the plant's step, from its velocities.
            let got = plant_accelerations(p, s, f);
            worst_stepped = worst_stepped.max((got[0] - want[0]).abs().max((got[1] - want[1]).abs()) / scale);
            assert!(
                (got[0] - want[0]).abs() < 1e-5 * scale && (got[1] - want[1]).abs() < 1e-5 * scale,
                "{label}, {s:?}, F {f}: stepped plant {got:?} vs Euler-Lagrange {want:?}"
            );
        }
    }
    eprintln!("largest difference to Euler-Lagrange (relative): closed form {worst_closed:.1e}, stepped plant {worst_stepped:.1e}");
}

/// The sliding-mode check above needs `v != 0`; at rest the held cart's pendulum follows the
/// second Euler-Lagrange row with `x'' = 0`, and the rail force is the first row's remainder.
#[test]
fn held_cart_follows_the_pendulum_row_and_the_rail_takes_the_rest() {
    let phys = Physics { f_kin: 50.0, ..Physics::all_on() };
    let p = phys.params();
    let mut rng = Lcg(11);
    for _ in 0..20 {
        let s = State { x: rng.uniform(-0.5, 0.5), x_dot: 0.0, theta: rng.uniform(-0.5, 0.5), theta_dot: rng.uniform(-1.0, 1.0) };
        let f = rng.uniform(-10.0, 10.0);
        let mut plant = Plant::new(p, None, 1e-14, s, f).unwrap();
        assert!(plant.is_stuck(), "a 50 N rail holds {s:?} under {f} N");
        // Pendulum row with x'' = 0: I th'' = m g l sin - tau.
        let w = s.theta_dot;
        let torque = phys.c_piv * w + phys.tau_c * w / (w * w + phys.w_eps * phys.w_eps).sqrt() + phys.c_th * w.abs() * w;
        let inertia = phys.j + phys.mass * phys.l * phys.l;
        let theta_acc = (phys.mass * phys.g * phys.l * s.theta.sin() - torque) / inertia;
        // Cart row: m l (cos th'' - sin th'^2) = F + F_const - k (x - x_rest) + R.
        let rail = phys.mass * phys.l * (s.theta.cos() * theta_acc - s.theta.sin() * w * w)
            - (f + phys.f_const - phys.k * (s.x - phys.x_rest));
        assert!((plant.friction_force() - rail).abs() < 1e-12 * (1.0 + rail.abs()), "{} vs {rail}", plant.friction_force());
        let h = 1e-5;
        plant.step(f, h).unwrap();
        let got = (plant.state().theta_dot - w) / h;
        assert!((got - theta_acc).abs() < 1e-3 * (1.0 + theta_acc.abs()), "{got} vs {theta_acc}");
        assert_eq!((plant.state().x, plant.state().x_dot), (s.x, 0.0));
    }
}

#[test]
fn frictionless_physical_pendulum_on_a_spring_conserves_energy() {
    for phys in [Physics::all_on().frictionless(), Physics { j: 0.0, l: 0.3729, ..Physics::all_on().frictionless() }] {
        let s0 = State { x: -0.2, x_dot: 0.3, theta: 2.5, theta_dot: 1.0 };
        let mut plant = Plant::new(phys.params(), None, 1e-12, s0, 0.0).unwrap();
        let e0 = phys.energy(&s0);
        let (mut drift, mut x_range, mut spring_max) = (0.0f64, (0.0f64, 0.0f64), 0.0f64);
        for _ in 0..2000 {
            plant.step(0.0, 1e-2).unwrap();
            let s = plant.state();
            drift = drift.max((phys.energy(&s) - e0).abs());
            x_range = (x_range.0.min(s.x), x_range.1.max(s.x));
            spring_max = spring_max.max(0.5 * phys.k * (s.x - phys.x_rest).powi(2));
        }
        // 20 s of large swings with the spring doing real work.
        assert!(spring_max > 0.2, "spring energy only reaches {spring_max} J");
        eprintln!("J = {} kg.m2: energy drift over 20 s {drift:.1e} J of {e0:.4} J", phys.j);
        assert!(drift < 1e-8 * e0.abs().max(1.0), "J = {}: energy drift {drift:e} J of {e0} J", phys.j);
    }
}

/// Energy balance over a run with every dissipative effect but dry friction (its stick-slip
/// kinks would spoil the quadrature): E(T) - E(0) = integral of the power of drive, constant
/// force, viscous and quadratic drag, pivot damping and dry pivot friction (Simpson's rule).
#[test]
fn drag_and_damping_remove_the_energy_their_power_says() {
    let phys = Physics { f_kin: 0.0, f_str: 0.0, ..Physics::all_on() };
    let s0 = State { x: 0.0, x_dot: 1.2, theta: 0.4, theta_dot: -3.0 };
    let f = 3.0;
    let mut plant = Plant::new(phys.params(), None, 1e-12, s0, f).unwrap();
    let h = 1e-3;
    let n = 3000; // even
    let mut power = vec![phys.power(&s0, f)];
    let mut drag_work = 0.0;
    for _ in 0..n {
        plant.step(f, h).unwrap();
        let s = plant.state();
        power.push(phys.power(&s, f));
        drag_work += h * (phys.c_x * s.x_dot.abs().powi(3) + phys.c_th * s.theta_dot.abs().powi(3));
    }
    let simpson: f64 = (0..n / 2).map(|i| h / 3.0 * (power[2 * i] + 4.0 * power[2 * i + 1] + power[2 * i + 2])).sum();
    let de = phys.energy(&plant.state()) - phys.energy(&s0);
    eprintln!("energy balance: E(T) - E(0) = {de:.6} J, power integral {simpson:.6} J (difference {:.1e} J), quadratic drag work {drag_work:.4} J", de - simpson);
    assert!(drag_work > 0.05, "the quadratic drags do too little work to be checked: {drag_work} J");
    assert!((de - simpson).abs() < 1e-7, "E(T) - E(0) = {de} J, integral of the power {simpson} J");
}

/// A block (a hanging pendulum of 1e-9 kg) on a rail with Coulomb level F_k = 2 N and Stribeck
/// excess F_s = 1.5 N.
fn block(f_kin: f64, f_str: f64) -> (Physics, PlantParams) {
    let phys = Physics { mass: 1e-9, f_kin, f_str, v_str: 0.01, ..Physics::all_on().frictionless() };
    let phys = Physics { k: 0.0, x_rest: 0.0, j: 0.0, ..phys };
    (phys, phys.params())
}

fn hanging() -> State {
    State { theta: std::f64::consts::PI, ..State::default() }
}

#[test]
fn stribeck_cart_sticks_exactly_below_the_static_level_and_breaks_away_above() {
    let (_, p) = block(2.0, 1.5);
    for f in [3.49, -3.49, 2.5, 0.0] {
        let mut plant = Plant::new(p, None, 1e-12, hanging(), f).unwrap();
        for _ in 0..100 {
            plant.step(f, 1e-2).unwrap();
            assert!(plant.is_stuck(), "F = {f} N below F_k + F_s = 3.5 N");
        }
        assert_eq!((plant.state().x, plant.state().x_dot), (0.0, 0.0), "F = {f}");
        assert!((plant.friction_force() + f).abs() < 1e-12, "the rail holds {} N against {f} N", plant.friction_force());
    }
    // Above the static level, but below the kinetic one plus the excess: it breaks away.
    for f in [3.51, -3.51] {
        let mut plant = Plant::new(p, None, 1e-12, hanging(), f).unwrap();
        plant.step(f, 0.5).unwrap();
        assert!(!plant.is_stuck() && plant.state().x * f > 0.0, "F = {f}: {:?}", plant.state());
    }
    // Without the Stribeck excess the same 3.49 N moves the cart: the excess is what held it.
    let (_, p) = block(2.0, 0.0);
    let mut plant = Plant::new(p, None, 1e-12, hanging(), 3.49).unwrap();
    plant.step(3.49, 0.5).unwrap();
    assert!(plant.state().x > 0.0);
}

/// After breakaway the velocity follows (M+m) v' = F - F_k - F_s exp(-(v/v_s)^2), integrated
/// here by RK4 with 1 us steps, and the friction output is the Stribeck curve at v.
#[test]
fn sliding_friction_follows_the_stribeck_curve() {
    let (phys, p) = block(2.0, 1.5);
    let f = 3.6;
    let total = phys.cart_mass + phys.mass;
    let accel = |v: f64| (f - phys.f_kin - phys.f_str * (-(v / phys.v_str).powi(2)).exp()) / total;
    let mut plant = Plant::new(p, None, 1e-12, hanging(), f).unwrap();
    let (mut v, dt) = (0.0f64, 1e-6);
    for k in 1..=40 {
        plant.step(f, 5e-3).unwrap();
        for _ in 0..5000 {
            let k1 = accel(v);
            let k2 = accel(v + 0.5 * dt * k1);
            let k3 = accel(v + 0.5 * dt * k2);
            let k4 = accel(v + dt * k3);
            v += dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        }
        let s = plant.state();
        assert!((s.x_dot - v).abs() < 1e-8, "t = {} s: plant v {} vs Stribeck ODE {v}", k as f64 * 5e-3, s.x_dot);
        let curve = -(phys.f_kin + phys.f_str * (-(s.x_dot / phys.v_str).powi(2)).exp());
        assert!((plant.friction_force() - curve).abs() < 1e-12, "{} vs {curve}", plant.friction_force());
    }
    // The run crossed from near-static to kinetic friction.
    assert!(plant.state().x_dot > 5.0 * phys.v_str);
}

/// The spring and the constant force are held by static friction like the drive: at x = 0 the
/// spring pulls with k x_rest = 3 N; with 0.4 N more the cart stays (3.4 < 3.5 N), with 0.6 N
/// it breaks away, and it sticks again only where |k (x_rest - x) + F_c| <= F_k + F_s.
#[test]
fn spring_and_constant_force_take_part_in_stick_slip() {
    let (phys, _) = block(2.0, 1.5);
    for (f_const, moves) in [(0.4, false), (0.6, true), (-6.4, false), (-6.6, true)] {
        let phys = Physics { k: 30.0, x_rest: 0.1, f_const, ..phys };
        let mut plant = Plant::new(phys.params(), None, 1e-12, hanging(), 0.0).unwrap();
        let mut stopped_at = None;
        for _ in 0..300 {
            plant.step(0.0, 1e-2).unwrap();
            if plant.is_stuck() && plant.state().x != 0.0 && stopped_at.is_none() {
                stopped_at = Some(plant.state().x);
            }
        }
        let x = plant.state().x;
        if moves {
            let x_stop = stopped_at.unwrap_or_else(|| panic!("F_c {f_const}: the cart never sticks again"));
            let holding = (phys.k * (phys.x_rest - x_stop) + f_const).abs();
            assert!(holding <= 3.5 + 1e-9, "F_c {f_const}: stuck at x = {x_stop} needing {holding} N > 3.5 N");
            assert_eq!(x, x_stop, "F_c {f_const}: moved after sticking");
        } else {
            assert!(plant.is_stuck() && x == 0.0, "F_c {f_const}: {:?}", plant.state());
        }
    }
}

#[test]
fn saturation_bounds_the_drive_force_and_zero_means_no_limit() {
    let mut rng = Lcg(3);
    let limited = ActuatorParams { gain: 2.0, deadzone: 0.5, force_limit: 5.0, ..ActuatorParams::IDEAL };
    let unlimited = ActuatorParams { force_limit: 0.0, ..limited };
    for _ in 0..1000 {
        let c = rng.uniform(-100.0, 100.0);
        let raw = if c.abs() <= 0.5 { 0.0 } else { 2.0 * (c.abs() - 0.5) * c.signum() };
        assert_eq!(unlimited.force(c), raw, "command {c}");
        let want = raw.clamp(-5.0, 5.0);
        assert_eq!(limited.force(c), want, "command {c}");
    }
    assert_eq!(unlimited.force(1e9), 2.0 * (1e9 - 0.5));
    // Through the drive: a block pushed with 1000 N behind a 5 N limit, x = 5 t^2 / (2 (M+m)).
    let (phys, p) = block(0.0, 0.0);
    let mut plant = Plant::new(p, None, 1e-12, hanging(), 0.0).unwrap();
    let mut drive = Actuator::new(ActuatorParams { force_limit: 5.0, ..ActuatorParams::IDEAL }, 0.0, 0.0);
    for k in 0..100 {
        drive.drive(&mut plant, k as f64 * 1e-2, 1e-2, 1000.0).unwrap();
        assert_eq!(drive.applied_force(), 5.0);
    }
    let want = 5.0 / (2.0 * (phys.cart_mass + phys.mass));
    assert!((plant.state().x - want).abs() < 1e-9, "x(1 s) = {} vs {want}", plant.state().x);
}

/// A run with every effect on (paper friction curve, Stribeck, spring, drags, constant force,
/// physical pendulum, saturated delayed drive, end stops) converges to a tight-tolerance
/// reference as the tolerance shrinks, through stick-slip events.
#[test]
fn run_with_every_effect_converges_to_a_tight_reference() {
    let mut p = Physics::all_on().params();
    p.rail_friction = RailFriction { coulomb: 0.5, ..RailFriction::PAPER };
    let stops = Some(EndStops { half_length: 0.4, restitution: 0.3 });
    let drive = ActuatorParams { gain: 0.9, deadzone: 0.3, delay: 0.004, force_limit: 18.0, time_constant: 0.0 };
    let run = |tol: f64| {
        let mut plant = Plant::new(p, stops, tol, State { theta: 0.3, ..State::default() }, 0.0).unwrap();
        let mut act = Actuator::new(drive, 0.0, 0.0);
        let mut stuck_steps = 0;
        let mut out = Vec::new();
        for k in 0..1500 {
            let t = k as f64 * 2e-3;
            act.drive(&mut plant, t, 2e-3, 25.0 * (4.0 * t).sin()).unwrap();
            stuck_steps += plant.is_stuck() as usize;
            out.push(plant.state().to_array());
        }
        (out, stuck_steps)
    };
    let (reference, stuck) = run(1e-13);
    assert!(stuck > 20 && stuck < 1400, "the run should stick and slip: stuck in {stuck} of 1500 steps");
    let err = |tol: f64| {
        let (traj, _) = run(tol);
        traj.iter().zip(&reference).map(|(a, b)| (0..4).map(|i| (a[i] - b[i]).abs()).fold(0.0, f64::max)).fold(0.0, f64::max)
    };
    let errors: Vec<f64> = [1e-6, 1e-8, 1e-10].into_iter().map(err).collect();
    eprintln!("max state error vs the 1e-13 reference at tolerances 1e-6, 1e-8, 1e-10: {errors:?}");
    assert!(errors[0] > errors[1] && errors[1] > errors[2], "no convergence: {errors:?}");
    assert!(errors[2] < 1e-7, "tolerance 1e-10: {errors:?}");
}
