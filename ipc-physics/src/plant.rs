//! The hybrid plant: smooth motion between events, exact stick-slip and end-stop transitions.
//!
//! Stick-slip model: a switched (Karnopp-free, "exact") model with three modes.
//! * `Sliding(d)`: the cart moves in direction `d` and the rail pulls with `-d Fs(x)`; for a
//!   frictionless rail `d = 0`. The motion is smooth inside the mode, so the error-controlled
//!   integrator keeps its order. The zero crossing of `d * x_dot` is located and ends the mode.
//! * `Stuck`: `x_dot = 0` is held. The force `R` the rail needs to hold the cart follows from
//!   the equations with `x'' = 0`; the cart stays while `|R| <= Fs(x)` and breaks away, in the
//!   direction of the net applied force, when the margin `Fs(x) - |R|` crosses zero.
//! * At an end stop the stop can push inwards without limit, so the margin is one-sided.
//!
//! With Stribeck friction the holding limit is the static level `F_k(x) + F_s` and the sliding
//! level `F_k(x) + F_s exp(-(v/v_s)^2)` tends to it as `v -> 0`, so the same events apply; the
//! spring and the constant force are held like the drive force.
//!
//! Why this model: it is the physics the paper's friction curve describes (one level for static
//! and kinetic friction), a cart at rest stays exactly at rest with a smooth friction output (no
//! chattering, no `sign()` at zero velocity), and it needs no stiffness or velocity band that would
//! bias the result or force tiny steps. Every transition is located in time to ~1e-13 s.

use crate::actuator::DriveForce;
use crate::dynamics::{PlantParams, State};
use crate::integrator::{Method, Vec4};
use crate::parameters::{check_plant, ParameterError};

/// Rail end stops: inelastic (or partially elastic) impact at `|x| = half_length`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EndStops {
    /// Half the rail length [m]; the paper's rail is 2 m long.
    pub half_length: f64,
    /// Coefficient of restitution of the impact, 0 (plastic) to 1 (elastic).
    pub restitution: f64,
}

/// Contact mode of the cart with the rail.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Mode {
    /// Moving in direction `d` (+1, -1), or `0` on a frictionless rail.
    Sliding(f64),
    /// Held at rest by static friction, or against an end stop on side `+1` / `-1`.
    Stuck { stop: Option<f64> },
}

impl Mode {
    /// Compact code for serialisation: 0 sliding, 1 stuck, 2 stuck at +stop, 3 at -stop.
    pub fn to_code(self) -> (u8, f64) {
        match self {
            Mode::Sliding(d) => (0, d),
            Mode::Stuck { stop: None } => (1, 0.0),
            Mode::Stuck { stop: Some(s) } => (if s > 0.0 { 2 } else { 3 }, 0.0),
        }
    }
    pub fn from_code(code: u8, d: f64) -> Option<Mode> {
        match code {
            0 if d == 0.0 || d == 1.0 || d == -1.0 => Some(Mode::Sliding(d)),
            1 => Some(Mode::Stuck { stop: None }),
            2 => Some(Mode::Stuck { stop: Some(1.0) }),
            3 => Some(Mode::Stuck { stop: Some(-1.0) }),
            _ => None,
        }
    }
}

/// What happened inside one `step`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepStats {
    pub internal_steps: u32,
    pub rejected_steps: u32,
    pub events: u32,
}

/// Why a saved plant or drive state (an FMU state being restored) cannot be taken back.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum RestoreError {
    #[error("invalid contact mode code {0}")]
    ModeCode(u8),
    #[error("non-finite or invalid plant state")]
    PlantState,
    #[error("invalid actuator history")]
    ActuatorHistory,
    #[error("invalid applied force {0} of the drive lag")]
    AppliedForce(f64),
}

/// Error of a step that could not be completed.
#[derive(Clone, Debug, PartialEq)]
pub enum StepError {
    InvalidStepSize(f64),
    InvalidForce(f64),
    /// The drive lag's time constant is negative or not finite.
    InvalidTimeConstant(f64),
    /// The integrator could not meet its tolerance (step size underflow) or hit the event limit.
    Stalled(String),
    /// A sample time of [`Plant::step_sampled`] that is not inside the step, or not after the
    /// one before it: (the time, the step).
    InvalidSampleTime(f64, f64),
    /// The step would need more internal steps than its work bound ([`work_bound`]): a shorter
    /// step would be accepted. Nothing was changed.
    WorkLimit {
        h: f64,
        projected: f64,
        bound: u32,
    },
}

impl std::fmt::Display for StepError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StepError::InvalidStepSize(h) => write!(f, "step size {h} s must be finite and > 0"),
            StepError::InvalidForce(v) => write!(f, "force {v} N must be finite"),
            StepError::InvalidTimeConstant(v) => write!(f, "drive time constant {v} s must be finite and >= 0"),
            StepError::Stalled(m) => write!(f, "integration stalled: {m}"),
            StepError::InvalidSampleTime(t, h) => write!(
                f,
                "sample time {t} s must be after the one before it and within the step (0, {h}] s"
            ),
            StepError::WorkLimit { h, projected, bound } => write!(
                f,
                "a step of {h} s needs about {projected:.3e} internal integration steps, more than its work bound \
                 of {bound} ({WORK_BASE_STEPS} + {WORK_STEPS_PER_SECOND:e}/s * h, at most {WORK_MAX_STEPS}): \
                 take a shorter step"
            ),
        }
    }
}

/// Events that can end a smooth segment.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Event {
    VelocityZero,
    Breakaway,
    Stop(f64),
}

const MAX_EVENTS_PER_STEP: u32 = 10_000;

/// Internal steps (accepted and rejected) any step may take, however short.
pub const WORK_BASE_STEPS: u32 = 20_000;
/// Further internal steps per second of `h`: a mean internal step of 1 us, far below what the
/// cart-pendulum needs (events are located separately and do not count here).
pub const WORK_STEPS_PER_SECOND: f64 = 1e6;
/// Upper limit of the work bound, whatever `h` (about 1 s of computing at ~1 us per internal
/// step), so that an absurd `h` answers within about a second.
pub const WORK_MAX_STEPS: u32 = 1_000_000;
/// The work bound is checked against a projection every so many internal steps: the steps taken
/// so far scaled to the whole step (with a margin of 2 for a start slower than the rest).
const WORK_CHECK_EVERY: u32 = 1024;

/// Work bound of one [`Plant::step`] of `h` seconds: the most internal steps it may take,
/// `WORK_BASE_STEPS + WORK_STEPS_PER_SECOND * h`, at most `WORK_MAX_STEPS`.
pub fn work_bound(h: f64) -> u32 {
    let b = WORK_BASE_STEPS as f64 + WORK_STEPS_PER_SECOND * h;
    if b < WORK_MAX_STEPS as f64 {
        b as u32
    } else {
        WORK_MAX_STEPS
    }
}

/// Times inside a step at which [`Plant::step_sampled`] reads the state, and where it goes.
struct Samples<'a> {
    at: &'a [f64],
    /// The first time not yet read.
    next: usize,
    out: &'a mut Vec<State>,
}

impl Samples<'_> {
    /// Read the state at each time before `end` (seconds into the step) with `state_at`.
    fn take_before(&mut self, end: f64, state_at: impl Fn(f64) -> Vec4) {
        while let Some(&at) = self.at.get(self.next).filter(|&&at| at < end) {
            self.out.push(State::from_array(state_at(at)));
            self.next += 1;
        }
    }
}

/// The ends of the internal steps of one [`Plant::step_sampled`] call (seconds into the step),
/// written by one run and followed by others ([`Steps`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepGrid {
    ends: Vec<f64>,
}

impl StepGrid {
    /// The internal steps recorded (accepted steps, and the part of a step up to an event).
    pub fn len(&self) -> usize {
        self.ends.len()
    }

    pub fn is_empty(&self) -> bool {
        self.ends.is_empty()
    }
}

/// How [`Plant::step_sampled`] chooses its internal steps.
pub enum Steps<'a> {
    /// By the error control alone, as [`Plant::step`].
    Free,
    /// As `Free`, writing each internal step's end into the grid (cleared first).
    Record(&'a mut StepGrid),
    /// One internal step to each end of the grid in turn, taken whatever its error estimate,
    /// with events still located inside it. A copy of a model whose parameters or start differ
    /// by a finite-difference step then takes the steps the model took, so the difference of
    /// the two runs carries no change of the step sequence (free steps change with the
    /// parameters, and that change, of the order of the tolerance, is divided by the small
    /// difference step: internal numerical differentiation). The grid comes from a nearby
    /// model, whose error control it met.
    Replay(&'a StepGrid),
}

/// The cart-pendulum with its rail, advanced in time under a force held over each step.
#[derive(Clone, Debug, PartialEq)]
pub struct Plant {
    params: PlantParams,
    end_stops: Option<EndStops>,
    tolerance: f64,
    y: Vec4,
    mode: Mode,
    /// Step size proposed by the error control for the next internal step [s].
    h_next: f64,
    /// Drive force at the end of the last step (friction output refers to it) [N].
    last_force: f64,
    /// The Runge-Kutta pair of the internal steps (Dormand-Prince unless set).
    method: Method,
    /// The derivative the last step ended with, for the next step's first stage.
    last_derivative: LastDerivative,
}

/// The derivative at the end of the last step and what it was computed from. The derivative is
/// a pure function of (parameters, mode, state, force), and the parameters never change, so
/// when the next step starts from the same mode, state and force (bit for bit) it is reused:
/// the same number the first stage would compute. A record without force (a free swing, or a
/// fixed cart) calls the plant once per sample at the same force, so each call's first stage
/// is the last one of the call before: identification spends a quarter less on a free swing.
#[derive(Clone, Copy, Debug, Default)]
struct LastDerivative(Option<(Vec4, Mode, f64, Vec4)>);

impl LastDerivative {
    fn get(&self, y: &Vec4, mode: Mode, force: f64) -> Option<Vec4> {
        let same = |a: &Vec4, b: &Vec4| a.iter().zip(b).all(|(a, b)| a.to_bits() == b.to_bits());
        // Bit for bit too: a sliding direction of -0.0 is not taken for 0.0.
        let same_mode = |a: Mode, b: Mode| {
            let ((ca, da), (cb, db)) = (a.to_code(), b.to_code());
            ca == cb && da.to_bits() == db.to_bits()
        };
        match self.0 {
            Some((ys, ms, fs, dy))
                if same(&ys, y) && same_mode(ms, mode) && fs.to_bits() == force.to_bits() =>
            {
                Some(dy)
            }
            _ => None,
        }
    }
}

/// A cache: two plants that differ only in it are the same plant.
impl PartialEq for LastDerivative {
    fn eq(&self, _: &LastDerivative) -> bool {
        true
    }
}

impl Plant {
    /// Check the parameters and set up the plant at `initial`, with `force` applied.
    pub fn new(
        params: PlantParams,
        end_stops: Option<EndStops>,
        tolerance: f64,
        initial: State,
        force: f64,
    ) -> Result<Plant, ParameterError> {
        validate(&params, end_stops.as_ref(), tolerance, &initial)?;
        let mut plant = Plant {
            params,
            end_stops,
            tolerance,
            y: initial.to_array(),
            mode: Mode::Sliding(0.0),
            h_next: 1e-3,
            last_force: force,
            method: Method::default(),
            last_derivative: LastDerivative::default(),
        };
        plant.mode = plant.mode_at_rest_or_moving(force);
        Ok(plant)
    }

    /// Step with `method` from now on (both pairs control the same tolerance; see [`Method`]).
    pub fn set_method(&mut self, method: Method) {
        self.method = method;
    }

    pub fn params(&self) -> &PlantParams {
        &self.params
    }
    pub fn state(&self) -> State {
        State::from_array(self.y)
    }
    pub fn mode(&self) -> Mode {
        self.mode
    }
    pub fn is_stuck(&self) -> bool {
        matches!(self.mode, Mode::Stuck { .. })
    }
    pub fn energy(&self) -> f64 {
        self.params.energy(&self.state())
    }

    /// Horizontal force of the rail on the cart [N] (dry plus viscous friction) at the current
    /// state, for the force applied over the last step. At an end stop only the friction part
    /// is reported, not the stop's reaction.
    pub fn friction_force(&self) -> f64 {
        let [x, v, th, w] = self.y;
        match self.mode {
            Mode::Sliding(d) => self.params.rail_force(d, x, v),
            Mode::Stuck { stop } => {
                let (_, r) = self.holding(x, th, w, self.last_force);
                match stop {
                    Some(s) if s * r <= 0.0 => 0.0,
                    _ => r,
                }
            }
        }
    }

    /// Raw internal state for FMU state save/restore: `(y, mode code, direction, h_next, last_force)`.
    pub fn snapshot(&self) -> ([f64; 4], u8, f64, f64, f64) {
        let (code, d) = self.mode.to_code();
        (self.y, code, d, self.h_next, self.last_force)
    }

    /// Restore what [`Plant::snapshot`] returned; parameters stay as they are.
    pub fn restore(&mut self, y: [f64; 4], code: u8, d: f64, h_next: f64, last_force: f64) -> Result<(), RestoreError> {
        let mode = Mode::from_code(code, d).ok_or(RestoreError::ModeCode(code))?;
        if !(y.iter().all(|v| v.is_finite()) && h_next.is_finite() && h_next > 0.0 && last_force.is_finite()) {
            return Err(RestoreError::PlantState);
        }
        self.y = y;
        self.mode = mode;
        self.h_next = h_next;
        self.last_force = last_force;
        Ok(())
    }

    fn friction_active(&self) -> bool {
        self.params.dry_friction_active()
    }

    /// Pendulum acceleration and rail holding force of a cart held at `x` with the drive force
    /// `force` (the spring and constant force added).
    #[inline]
    fn holding(&self, x: f64, theta: f64, theta_dot: f64, force: f64) -> (f64, f64) {
        self.params.held_cart(theta, theta_dot, self.params.applied_cart_force(x, force))
    }

    /// Mode for a cart whose velocity is what it is now: stuck if at rest and held, else sliding.
    fn mode_at_rest_or_moving(&self, force: f64) -> Mode {
        let [x, v, th, w] = self.y;
        let stop = self.end_stops.and_then(|e| {
            if x >= e.half_length {
                Some(1.0)
            } else if x <= -e.half_length {
                Some(-1.0)
            } else {
                None
            }
        });
        if self.params.cart_fixed {
            return Mode::Stuck { stop: None };
        }
        if v != 0.0 {
            return Mode::Sliding(if self.friction_active() { v.signum() } else { 0.0 });
        }
        if !self.friction_active() && stop.is_none() {
            return Mode::Sliding(0.0);
        }
        let (_, r) = self.holding(x, th, w, force);
        if self.hold_margin(x, r, stop) >= 0.0 {
            Mode::Stuck { stop }
        } else if self.friction_active() {
            Mode::Sliding(-r.signum())
        } else {
            Mode::Sliding(0.0)
        }
    }

    /// How much more holding force the rail (and stop) could give: negative means break away.
    #[inline]
    fn hold_margin(&self, x: f64, holding_force: f64, stop: Option<f64>) -> f64 {
        if self.params.cart_fixed {
            return f64::INFINITY;
        }
        let level = if self.friction_active() { self.params.static_friction_level(x) } else { 0.0 };
        match stop {
            None => level - holding_force.abs(),
            Some(s) => level - s * holding_force,
        }
    }

    #[inline]
    fn derivative(&self, mode: Mode, y: &Vec4, force: f64) -> Vec4 {
        let p = &self.params;
        match mode {
            Mode::Sliding(d) => {
                let (xa, ta) = p.accelerations(y[2], y[3], p.sliding_cart_force(d, y[0], y[1], force));
                [y[1], xa, y[3], ta]
            }
            Mode::Stuck { .. } => {
                let (ta, _) = self.holding(y[0], y[2], y[3], force);
                [0.0, 0.0, y[3], ta]
            }
        }
    }

    /// Event functions of the current mode; an event has happened when its value is `< 0`.
    fn event_values(&self, mode: Mode, y: &Vec4, force: f64, out: &mut [(Event, f64); 3]) -> usize {
        let mut n = 0;
        match mode {
            Mode::Sliding(d) => {
                if d != 0.0 {
                    out[n] = (Event::VelocityZero, d * y[1]);
                    n += 1;
                }
                if let Some(e) = self.end_stops {
                    out[n] = (Event::Stop(1.0), e.half_length - y[0]);
                    out[n + 1] = (Event::Stop(-1.0), y[0] + e.half_length);
                    n += 2;
                }
            }
            // A fixed cart (hold margin infinite) has no event to watch.
            Mode::Stuck { .. } if self.params.cart_fixed => {}
            Mode::Stuck { stop } => {
                let (_, r) = self.holding(y[0], y[2], y[3], force);
                out[n] = (Event::Breakaway, self.hold_margin(y[0], r, stop));
                n += 1;
            }
        }
        n
    }

    /// Advance by `h` seconds with the drive force `force` held constant (zero-order hold).
    /// On an error the plant is left as it was before the call.
    pub fn step(&mut self, force: f64, h: f64) -> Result<StepStats, StepError> {
        self.step_with(DriveForce::constant(force), h)
    }

    /// Advance by `h` seconds under the drive force `drive.at(s)`, `s` the time into the step
    /// (the lagged drive). Every stage, event function and event-location trial sees the force
    /// at its own time. On an error the plant is left as it was before the call.
    pub fn step_with(&mut self, drive: DriveForce, h: f64) -> Result<StepStats, StepError> {
        let before = (self.y, self.mode, self.h_next, self.last_force);
        let result = self.advance(drive, h, None, Steps::Free);
        if result.is_err() {
            (self.y, self.mode, self.h_next, self.last_force) = before;
        }
        result
    }

    /// Advance by `h` seconds with `force` held constant, and append to `out` the state at each
    /// of the times `at` (seconds into the step, increasing, in `(0, h]`). The states inside the
    /// step are read from the internal steps' continuous solutions ([`Method::interpolate`]),
    /// so samples closer together than the steps the tolerance allows cost no extra steps (the
    /// real free swing's windows, sampled every 10 ms, take steps of 26 ms on average); a time at
    /// `h` gets the end state. Free internal steps follow the tolerance alone, so they change
    /// with the parameters, and finite differences between two such runs carry that change too:
    /// `steps` records the steps of one run and replays them in others ([`Steps`]), as
    /// identification's finite-difference Jacobians do. On an error the plant and `out` are
    /// left as they were before the call.
    pub fn step_sampled(
        &mut self,
        force: f64,
        h: f64,
        at: &[f64],
        steps: Steps,
        out: &mut Vec<State>,
    ) -> Result<StepStats, StepError> {
        let mut previous = 0.0;
        for &t in at {
            // Written so that a NaN fails too.
            if !(t > previous && t <= h) {
                return Err(StepError::InvalidSampleTime(t, h));
            }
            previous = t;
        }
        let before = (self.y, self.mode, self.h_next, self.last_force);
        let length = out.len();
        let mut samples = Samples { at, next: 0, out };
        let result = self.advance(DriveForce::constant(force), h, Some(&mut samples), steps);
        let read = samples.next;
        if result.is_err() {
            out.truncate(length);
            (self.y, self.mode, self.h_next, self.last_force) = before;
        } else {
            // The times at the step's end.
            out.extend(at[read..].iter().map(|_| State::from_array(self.y)));
        }
        result
    }

    fn advance(
        &mut self,
        drive: DriveForce,
        h: f64,
        mut samples: Option<&mut Samples>,
        mut steps: Steps,
    ) -> Result<StepStats, StepError> {
        if !(h.is_finite() && h > 0.0) {
            return Err(StepError::InvalidStepSize(h));
        }
        for force in [drive.start, drive.target] {
            if !force.is_finite() {
                return Err(StepError::InvalidForce(force));
            }
        }
        if !drive.is_valid() {
            return Err(StepError::InvalidTimeConstant(drive.time_constant));
        }
        let mut stats = StepStats::default();
        let force = drive.at(0.0);
        self.last_force = drive.at(h);
        // A new force may break a stuck cart loose at once (a fixed cart never moves).
        if let (Mode::Stuck { stop }, false) = (self.mode, self.params.cart_fixed) {
            let (_, r) = self.holding(self.y[0], self.y[2], self.y[3], force);
            if self.hold_margin(self.y[0], r, stop) < 0.0 {
                self.mode = self.after_breakaway(r);
                stats.events += 1;
            }
        }
        // A lag away from its rest starts with a transient on the scale of its time constant:
        // starting there saves the rejected steps of a proposal carried over from smoother
        // motion (nothing changes without lag).
        if drive.time_constant > 0.0 && drive.start != drive.target {
            self.h_next = self.h_next.min(drive.time_constant);
        }
        let mut t = 0.0;
        let mut dy = match self.last_derivative.get(&self.y, self.mode, force) {
            Some(dy) => dy,
            None => self.derivative(self.mode, &self.y, force),
        };
        // The force `dy` was computed with.
        let mut dy_force = force;
        // The force of stage `s` of an internal step from `t` (exact for the lag).
        let force_at = |t: f64, s: f64| drive.at(t + s);
        let mut ev0 = [(Event::Breakaway, 0.0); 3];
        let mut ev1 = [(Event::Breakaway, 0.0); 3];
        let bound = work_bound(h);
        let mut next_check = WORK_CHECK_EVERY;
        if let Steps::Record(grid) = &mut steps {
            grid.ends.clear();
        }
        // The grid's next end to step to (replay).
        let mut next_end = 0;
        while t < h {
            let work = stats.internal_steps + stats.rejected_steps;
            if work >= next_check {
                next_check = work + WORK_CHECK_EVERY;
                // Steps so far scaled to the whole step: a step that cannot finish within its
                // bound answers after a small part of it, not at the bound.
                let projected = if t > 0.0 { work as f64 * h / t } else { f64::INFINITY };
                if work > bound || projected > 2.0 * bound as f64 {
                    return Err(StepError::WorkLimit { h, projected: projected.max(work as f64), bound });
                }
            }
            let remaining = h - t;
            // Take the rest in one go rather than leaving a sliver below 1e-3 of a step.
            let mut hs = if self.h_next * 1.001 >= remaining { remaining } else { self.h_next };
            let replay = if let Steps::Replay(grid) = &steps {
                // Ends at or before now were passed by an event earlier than the grid's.
                while grid.ends.get(next_end).is_some_and(|&end| end <= t) {
                    next_end += 1;
                }
                hs = grid.ends.get(next_end).map_or(remaining, |&end| (end - t).min(remaining));
                true
            } else {
                false
            };
            let mode = self.mode;
            let t0 = t;
            let f = |s: f64, y: &Vec4| self.derivative(mode, y, force_at(t0, s));
            let trial = loop {
                let trial = self.method.step(&f, &self.y, &dy, hs, self.tolerance);
                if trial.error <= 1.0 || (replay && trial.error.is_finite()) {
                    break trial;
                }
                if replay {
                    return Err(StepError::Stalled(format!(
                        "the solution turns NaN or infinite at t+{t} s on the replayed step grid (force {} N, \
                         state {:?})",
                        force_at(t0, 0.0),
                        self.y
                    )));
                }
                stats.rejected_steps += 1;
                hs *= self.method.step_factor(trial.error);
                if hs < 1e-14 * (1.0 + h) {
                    if !trial.error.is_finite() {
                        return Err(StepError::Stalled(format!(
                            "the solution turns NaN or infinite at t+{t} s (force {} N, state {:?}): the \
                             force or the state is beyond what f64 arithmetic of the model can represent",
                            force_at(t0, 0.0),
                            self.y
                        )));
                    }
                    return Err(StepError::Stalled(format!("step size underflow at t+{t} s")));
                }
            };
            stats.internal_steps += 1;
            let proposal = hs * self.method.step_factor(trial.error);
            // Events: earliest sign change of any event function over this internal step.
            let n = self.event_values(mode, &self.y, force_at(t0, 0.0), &mut ev0);
            self.event_values(mode, &trial.y, force_at(t0, hs), &mut ev1);
            let mut first: Option<(f64, Event, Vec4)> = None;
            for i in 0..n {
                let (event, g1) = ev1[i];
                if g1 < 0.0 {
                    let (te, ye) = self.locate(&f, &dy, hs, i, ev0[i].1, g1, |s| force_at(t0, s), mode);
                    if first.as_ref().map_or(true, |(t0, _, _)| te < *t0) {
                        first = Some((te, event, ye));
                    }
                }
            }
            // The samples this internal step covers: up to its end, or up to the event.
            if let Some(samples) = samples.as_deref_mut() {
                let end = t + first.as_ref().map_or(hs, |(te, _, _)| *te);
                samples.take_before(end, |at| self.method.interpolate(&self.y, &dy, &trial, hs, (at - t) / hs));
            }
            match first {
                None => {
                    t += hs;
                    self.y = trial.y;
                    dy = trial.dy;
                    dy_force = force_at(t0, hs);
                    if hs < remaining {
                        self.h_next = proposal;
                    } else {
                        self.h_next = self.h_next.max(proposal.min(self.h_next * 5.0));
                    }
                }
                Some((te, event, ye)) => {
                    stats.events += 1;
                    if stats.events > MAX_EVENTS_PER_STEP {
                        return Err(StepError::Stalled(format!(
                            "more than {MAX_EVENTS_PER_STEP} stick-slip/impact events in one step"
                        )));
                    }
                    t += te;
                    self.y = ye;
                    let force = force_at(t0, te);
                    self.apply_event(event, force);
                    dy = self.derivative(self.mode, &self.y, force);
                    dy_force = force;
                    // Restart the error control gently after a discontinuity.
                    self.h_next = proposal.min(1e-3);
                }
            }
            if let Steps::Record(grid) = &mut steps {
                grid.ends.push(t);
            }
        }
        self.last_derivative = LastDerivative(Some((self.y, self.mode, dy_force, dy)));
        Ok(stats)
    }

    /// Locate the event `index` inside `(0, hs]` by the Illinois method on re-integrated states,
    /// returning the first time at which it has happened (the right end of the final bracket).
    /// `force(s)` is the drive force `s` seconds into the internal step.
    #[allow(clippy::too_many_arguments)]
    fn locate<F: Fn(f64, &Vec4) -> Vec4, D: Fn(f64) -> f64>(
        &self,
        f: &F,
        dy: &Vec4,
        hs: f64,
        index: usize,
        g0: f64,
        g1: f64,
        force: D,
        mode: Mode,
    ) -> (f64, Vec4) {
        let mut buf = [(Event::Breakaway, 0.0); 3];
        let eval = |tau: f64, buf: &mut [(Event, f64); 3]| {
            let y = self.method.step(f, &self.y, dy, tau, self.tolerance).y;
            self.event_values(mode, &y, force(tau), buf);
            (buf[index].1, y)
        };
        let (mut a, mut ga) = (0.0, g0.max(0.0));
        let (mut b, mut gb) = (hs, g1);
        let mut yb = self.method.step(f, &self.y, dy, hs, self.tolerance).y;
        let mut side = 0i8;
        for _ in 0..200 {
            if b - a <= 1e-15 * (1.0 + hs) {
                break;
            }
            let mut tau = if ga - gb != 0.0 { b - gb * (b - a) / (gb - ga) } else { 0.5 * (a + b) };
            if !(tau > a && tau < b) {
                tau = 0.5 * (a + b);
            }
            let (g, y) = eval(tau, &mut buf);
            if g < 0.0 {
                b = tau;
                gb = g;
                yb = y;
                if side == -1 {
                    ga *= 0.5;
                }
                side = -1;
            } else {
                a = tau;
                ga = g;
                if side == 1 {
                    gb *= 0.5;
                }
                side = 1;
            }
            if gb > -1e-15 && gb < 0.0 && b - a < 1e-12 * (1.0 + hs) {
                break;
            }
        }
        (b, yb)
    }

    /// Would the rebound off the stop on `side` rise less than 1e-12 m before the applied
    /// forces bring the cart back?
    fn rebound_is_negligible(&self, side: f64, force: f64) -> bool {
        let [x, v, th, w] = self.y;
        // Moving away from the stop, the dry friction pushes towards it.
        let p = &self.params;
        let level = if self.friction_active() { p.sliding_friction_level(x, v) } else { 0.0 };
        let rail = side * level - p.cart_viscous_friction * v;
        let total = p.applied_cart_force(x, force) + rail;
        let total = if p.cart_quadratic_drag != 0.0 { total + p.cart_drag(v) } else { total };
        let (a, _) = p.accelerations(th, w, total);
        let towards_stop = side * a;
        towards_stop > 0.0 && v * v / (2.0 * towards_stop) < 1e-12
    }

    fn after_breakaway(&self, holding_force: f64) -> Mode {
        if self.friction_active() {
            Mode::Sliding(-holding_force.signum())
        } else {
            Mode::Sliding(0.0)
        }
    }

    fn apply_event(&mut self, event: Event, force: f64) {
        match event {
            Event::VelocityZero => {
                self.y[1] = 0.0;
                self.mode = self.mode_at_rest_or_moving(force);
            }
            Event::Breakaway => {
                let (_, r) = self.holding(self.y[0], self.y[2], self.y[3], force);
                self.mode = self.after_breakaway(r);
            }
            Event::Stop(side) => {
                let e = self.end_stops.expect("stop event without end stops");
                self.y[0] = side * e.half_length;
                // Impulse on the cart only: the pendulum's momentum about the pivot is kept,
                // which gives d(theta_dot) = -m l cos(theta) d(x_dot) / (J + m l^2).
                let dv = -(1.0 + e.restitution) * self.y[1];
                self.y[3] += self.params.theta_dot_jump(self.y[2], dv);
                self.y[1] += dv;
                if self.y[1] != 0.0 && self.rebound_is_negligible(side, force) {
                    // Bounces under a steady push shrink geometrically; once a rebound would
                    // leave the stop by less than 1e-12 m, its timing is below what f64 can
                    // resolve at |x| = half_length. End the (Zeno) sequence as a plastic impact.
                    self.y[1] = 0.0;
                }
                self.mode = self.mode_at_rest_or_moving(force);
            }
        }
    }
}

/// What [`Plant::update_mode`] did in one Event Mode.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ModeUpdate {
    /// A continuous state was reset (velocity clamped, impact): the master must re-read the
    /// states (`valuesOfContinuousStatesChanged`).
    pub state_reset: bool,
    /// The contact mode changed.
    pub mode_changed: bool,
}

/// Number of event indicators of the plant in Model Exchange, always present whatever the mode
/// (one that does not apply in the current mode is held at +1).
pub const EVENT_INDICATORS: usize = 4;

/// Shifts of the velocity and the holding-margin indicators. Right after breakaway (or a
/// reversal) the velocity is exactly 0, and a cart held by exactly its static friction level
/// has a margin of exactly 0: unshifted, those indicators would be 0 when Event Mode is left,
/// which FMI 2.0 (3.2.2) and 3.0 (3.1) forbid ("the FMU must guarantee that at an event restart
/// z_j != 0, for example, by shifting z_j with a small value"); Reference-FMUs' fmusim under
/// CVode then stops with "Root found at and very near t". The event moves by the shift: far
/// below any integrator tolerance.
const INDICATOR_SHIFT_VELOCITY: f64 = 1e-12; // m/s
const INDICATOR_SHIFT_FORCE: f64 = 1e-9; // N

/// Model Exchange: the plant as the master integrates it. The master owns the continuous states
/// between events; the mode is a discrete state that changes only in [`Plant::update_mode`]
/// (Event Mode), and the right-hand side and indicators use the mode fixed there (relations
/// frozen between events, FMI 2.0 section 3.1). Co-simulation (`step`) uses the same
/// `derivative`, `hold_margin` and impact physics.
impl Plant {
    /// The continuous states x, x_dot, theta, theta_dot.
    pub fn continuous_states(&self) -> [f64; 4] {
        self.y
    }

    /// Take the master's continuous states. While the cart is stuck its velocity is 0 by the
    /// mode's constraint, whatever an integrator's round-off made of it, so a stuck cart stays
    /// bitwise still under any master.
    pub fn set_continuous_states(&mut self, y: [f64; 4]) {
        self.y = y;
        if self.is_stuck() {
            self.y[1] = 0.0;
        }
    }

    /// Set the drive force the outputs refer to (the friction force needed to hold a stuck cart
    /// depends on it).
    pub fn set_drive_force(&mut self, force: f64) {
        self.last_force = force;
    }

    /// Time derivatives of the continuous states in the current (frozen) mode.
    pub fn rates(&self, force: f64) -> [f64; 4] {
        self.derivative(self.mode, &self.y, force)
    }

    /// The event indicators: `[d x_dot` (sliding, slip to stick)`, Fs - |R|` (stuck, stick to
    /// slip; one-sided at a stop)`, L - x, x + L` (sliding towards that end stop, or either on a
    /// frictionless rail)`]`, the first two shifted a little positive (never 0 when Event Mode is
    /// left). An indicator that does not apply in the current mode is +1, so its sign never
    /// changes in it.
    pub fn event_indicators(&self, force: f64) -> [f64; EVENT_INDICATORS] {
        let mut z = [1.0; EVENT_INDICATORS];
        match self.mode {
            Mode::Sliding(d) => {
                if d != 0.0 {
                    z[0] = d * self.y[1] + INDICATOR_SHIFT_VELOCITY;
                }
                if let Some(e) = self.end_stops {
                    // Sliding away from a stop the cart cannot reach it before its velocity
                    // event: that indicator is held, which also keeps it off the zero it starts
                    // from after a rebound (a master would report its leaving zero as an event,
                    // once per bounce of a Zeno sequence).
                    if d >= 0.0 {
                        z[2] = e.half_length - self.y[0];
                    }
                    if d <= 0.0 {
                        z[3] = self.y[0] + e.half_length;
                    }
                }
            }
            Mode::Stuck { stop } => {
                let (_, r) = self.holding(self.y[0], self.y[2], self.y[3], force);
                let margin = self.hold_margin(self.y[0], r, stop);
                // The margin of a fixed cart is infinite: keep the indicator finite.
                z[1] = if margin.is_finite() { margin + INDICATOR_SHIFT_FORCE } else { 1.0 };
            }
        }
        z
    }

    /// Event Mode: bring the mode (and the states it constrains) in line with the physics at the
    /// current state and force. Decided from the state alone, not from which indicator fired,
    /// so a master that fires on a touch of zero, or twice, changes nothing more: calling it
    /// again right after is a no-op (idempotent). A jump of the force that broke a stuck cart
    /// loose without a zero crossing is caught here too, as `advance` does in co-simulation.
    pub fn update_mode(&mut self, force: f64) -> ModeUpdate {
        let mut update = ModeUpdate::default();
        let mode_before = self.mode;
        // Each pass settles one transition; a chain (impact, then rest at the stop, then
        // breakaway) takes a few. More than that would be a cycle.
        for _ in 0..8 {
            let (y, mode) = (self.y, self.mode);
            match self.mode {
                Mode::Sliding(d) => {
                    let [x, v, ..] = self.y;
                    let stop = self.end_stops.and_then(|e| {
                        [1.0, -1.0]
                            .into_iter()
                            .find(|s| s * x > e.half_length || (s * x >= e.half_length && s * v > 0.0))
                    });
                    if let Some(side) = stop {
                        if side * v > 0.0 {
                            // An impact; an integrator that overshot the stop (Euler) is put
                            // back on it by the impact.
                            self.apply_event(Event::Stop(side), force);
                        } else {
                            // Beyond the stop but already leaving it: only put it back on.
                            self.y[0] = side * self.end_stops.map_or(0.0, |e| e.half_length);
                            self.mode = self.mode_at_rest_or_moving(force);
                        }
                    } else if d != 0.0 && d * v <= 0.0 {
                        // Slip to stick (or an Euler step past zero velocity): clamp, then rest
                        // or reverse as the forces decide.
                        let before = self.derivative(self.mode, &self.y, force);
                        self.apply_event(Event::VelocityZero, force);
                        // A fixed step (Euler) that overshot zero velocity by `v`: the zero was
                        // `v / a` ago, and since then the cart has been in the new mode (at rest,
                        // or moving back under friction the other way). Advance the velocities
                        // by the difference of the two modes' accelerations over that time;
                        // otherwise the error depends on where in the step the zero fell, which
                        // makes a fixed-step master's error erratic in h (first order still).
                        // With a located root `v` is ~0 and this changes nothing.
                        let since = v / before[1];
                        if v != 0.0 && since.is_finite() && since > 0.0 {
                            let after = self.derivative(self.mode, &self.y, force);
                            self.y[1] = after[1] * since;
                            self.y[3] += (after[3] - before[3]) * since;
                        }
                    }
                }
                Mode::Stuck { stop } => {
                    let (_, r) = self.holding(self.y[0], self.y[2], self.y[3], force);
                    if self.hold_margin(self.y[0], r, stop) < 0.0 {
                        self.apply_event(Event::Breakaway, force);
                    } else if self.y[1] != 0.0 {
                        self.y[1] = 0.0;
                    }
                }
            }
            if self.y != y {
                update.state_reset = true;
            }
            if self.y == y && self.mode == mode {
                break;
            }
        }
        self.last_force = force;
        update.mode_changed = self.mode != mode_before;
        update
    }
}

fn validate(p: &PlantParams, stops: Option<&EndStops>, tol: f64, s: &State) -> Result<(), ParameterError> {
    let err = |parameter, message: String| Err(ParameterError { parameter, message });
    // Every physical parameter against its range in the table, and the friction curve.
    check_plant(p)?;
    if p.cart_fixed && s.x_dot != 0.0 {
        return err("x_dot0", format!("must be 0 when cart_fixed is true, got {} m/s", s.x_dot));
    }
    if !(tol.is_finite() && (1e-14..=1e-3).contains(&tol)) {
        return err("integrator_tolerance", format!("must lie in [1e-14, 1e-3], got {tol}"));
    }
    for (name, v) in [("x0", s.x), ("x_dot0", s.x_dot), ("theta0", s.theta), ("theta_dot0", s.theta_dot)] {
        if !v.is_finite() {
            return err(name, format!("must be finite, got {v}"));
        }
    }
    if let Some(e) = stops {
        if !(e.half_length.is_finite() && e.half_length > 0.0) {
            return err("rail_half_length", format!("must be > 0 m, got {}", e.half_length));
        }
        if !(0.0..=1.0).contains(&e.restitution) {
            return err("end_stop_restitution", format!("must lie in [0, 1], got {}", e.restitution));
        }
        if s.x.abs() > e.half_length {
            return err("x0", format!("{} m lies beyond the end stops at +/-{} m", s.x, e.half_length));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plant_with(rail_friction: crate::RailFriction) -> Plant {
        let p = PlantParams { rail_friction, ..PlantParams::PAPER };
        Plant::new(p, None, 1e-10, State { theta: 0.1, ..State::default() }, 0.0).unwrap()
    }
    fn paper_plant() -> Plant {
        plant_with(crate::RailFriction::PAPER)
    }

    /// A cart upright at rest pushed by exactly its static friction level stays stuck with a
    /// holding margin of exactly 0; its indicator is still not 0 (FMI 2.0 3.2.2, 3.0 3.1).
    #[test]
    fn the_holding_indicator_is_not_zero_at_the_exact_friction_level() {
        let p = PlantParams { rail_friction: crate::RailFriction::PAPER, ..PlantParams::PAPER };
        let level = p.static_friction_level(0.0);
        let mut plant = Plant::new(p, None, 1e-10, State::default(), level).unwrap();
        plant.update_mode(level);
        assert!(plant.is_stuck());
        let z = plant.event_indicators(level);
        assert!(z.iter().all(|z| *z > 0.0), "{z:?}");
    }

    /// The fuzzer's finite but absurd forces (issue 13): the step fails, naming the cause,
    /// and the plant keeps the state it had; it never returns Ok with a non-finite state.
    #[test]
    fn absurd_finite_forces_fail_and_keep_the_state() {
        for force in [1e94, -1e94, f64::MAX, -f64::MAX, 1e200] {
            let mut plant = paper_plant();
            let before = plant.clone();
            match plant.step(force, 1e-3) {
                Ok(_) => assert!(
                    plant.state().to_array().iter().all(|x| x.is_finite()),
                    "force {force}: Ok with state {:?}",
                    plant.state()
                ),
                Err(e) => {
                    assert!(matches!(e, StepError::Stalled(_) | StepError::WorkLimit { .. }), "force {force}: {e}");
                    assert_eq!(plant, before, "force {force}: a failed step changed the plant");
                }
            }
        }
    }

    #[test]
    fn the_reused_last_derivative_changes_no_bit() {
        use crate::RailFriction;
        let fixed = PlantParams { cart_fixed: true, pivot_damping: 1e-3, ..PlantParams::PAPER };
        for (params, name) in [(PlantParams { rail_friction: RailFriction::PAPER, ..PlantParams::PAPER }, "rail"), (fixed, "fixed")] {
            let start = State { x: 0.0, x_dot: 0.0, theta: 2.5, theta_dot: 0.0 };
            let mut reused = Plant::new(params, None, 1e-9, start, 0.0).unwrap();
            let mut fresh = reused.clone();
            let mut hits = 0;
            for i in 0..3000 {
                // Held forces of 10 ms: rest, breakaway, reversal, stick again.
                let force = [0.0, 4.0, 30.0, -30.0, 0.0][(i / 10) % 5 * usize::from(i < 2500)];
                hits += usize::from(reused.last_derivative.get(&reused.y, reused.mode, force).is_some());
                fresh.last_derivative = LastDerivative::default();
                reused.step(force, 1e-3).unwrap();
                fresh.step(force, 1e-3).unwrap();
                let bits = |p: &Plant| p.y.map(f64::to_bits);
                assert_eq!(bits(&reused), bits(&fresh), "{name}, step {i}");
                assert_eq!(reused.mode, fresh.mode, "{name}, step {i}");
            }
            assert!(hits > 2000, "{name}: the derivative was reused in {hits} of 3000 steps");
        }
    }

    #[test]
    fn work_bound_scales_with_h_up_to_its_limit() {
        assert_eq!(work_bound(0.0), WORK_BASE_STEPS);
        assert_eq!(work_bound(1e-3), WORK_BASE_STEPS + 1000);
        assert_eq!(work_bound(0.5), WORK_BASE_STEPS + 500_000);
        assert_eq!(work_bound(1e3), WORK_MAX_STEPS);
        assert_eq!(work_bound(f64::MAX), WORK_MAX_STEPS);
    }

    /// Huge steps (issue 13: 1e3 to 1e6 s ran for up to 12 s before a 10-million-step guard):
    /// refused by the projection of the work bound, with the plant unchanged. A long but
    /// feasible step still completes.
    #[test]
    fn steps_beyond_the_work_bound_are_refused_and_change_nothing() {
        let mut plant = plant_with(crate::RailFriction::NONE);
        let before = plant.clone();
        // So long that internal steps vanish against it (relative step-size underflow).
        assert!(plant.step(0.0, f64::MAX).is_err());
        assert_eq!(plant, before, "h = DBL_MAX");
        for h in [1e4, 1e6, 1e9] {
            let mut plant = plant_with(crate::RailFriction::NONE);
            let before = plant.clone();
            match plant.step(0.0, h) {
                Err(StepError::WorkLimit { h: eh, projected, bound }) => {
                    assert_eq!((eh, bound), (h, WORK_MAX_STEPS));
                    assert!(projected > bound as f64, "h {h}: projected {projected}");
                }
                other => panic!("h = {h}: {other:?}"),
            }
            assert_eq!(plant, before, "h = {h}");
        }
        let mut plant = plant_with(crate::RailFriction::NONE);
        let stats = plant.step(0.0, 20.0).expect("a 20 s step of a falling pendulum is feasible");
        assert!(stats.internal_steps + stats.rejected_steps <= work_bound(20.0));
        assert!(plant.state().to_array().iter().all(|x| x.is_finite()));
    }

    /// States read between internal steps ([`Plant::step_sampled`]) agree with a reference
    /// stepped to each sample at the tolerance 1e-13, over 3 s sampled every 10 ms, at the
    /// loosest tolerance identification uses (1e-7): within 10 tolerances, or 1.5 times the error
    /// of stepping to each sample at the same tolerance where that is larger. (The tolerance
    /// bounds each internal step's local error; the longer steps the samples no longer cut add up
    /// to a larger global error. Measured, in tolerances: the free swing with Dormand-Prince 6.4
    /// against 0.01, with Bogacki-Shampine 26 against 22; the dry pivot 113 against 106, its
    /// smoothed torque turning within 0.1 ms at each reversal.) Cases: a free swing on a fixed
    /// cart, the same with a dry pivot friction, and a cart sliding on the paper's rail until it
    /// sticks while the pendulum swings (an event inside the step), with both pairs.
    #[test]
    fn sampled_states_match_a_tight_reference() {
        const TOL: f64 = 1e-7;
        use crate::RailFriction;
        let fixed = PlantParams { cart_fixed: true, pivot_damping: 1e-3, ..PlantParams::PAPER };
        let rail = PlantParams { rail_friction: RailFriction::PAPER, ..PlantParams::PAPER };
        let dry_pivot = PlantParams { cart_fixed: true, pivot_coulomb_friction: 0.01, ..PlantParams::PAPER };
        let cases = [
            (fixed, State { theta: 2.5, ..State::default() }, "fixed cart"),
            (dry_pivot, State { theta: 2.5, ..State::default() }, "dry pivot"),
            (rail, State { x: 0.0, x_dot: 0.8, theta: 2.8, theta_dot: 1.0 }, "rail"),
        ];
        let times: Vec<f64> = (1..=300).map(|k| k as f64 * 0.01).collect();
        for (params, start, name) in cases {
            for method in [Method::DormandPrince54, Method::BogackiShampine32] {
                let per_sample = |tol: f64| {
                    let mut plant = Plant::new(params, None, tol, start, 0.0).unwrap();
                    plant.set_method(method);
                    let mut events = 0;
                    let states: Vec<State> = (0..times.len())
                        .map(|_| {
                            events += plant.step(0.0, 0.01).unwrap().events;
                            plant.state()
                        })
                        .collect();
                    (states, events)
                };
                let (reference, events) = per_sample(1e-13);
                let (stepped, _) = per_sample(TOL);
                let mut plant = Plant::new(params, None, TOL, start, 0.0).unwrap();
                plant.set_method(method);
                let mut sampled = Vec::new();
                let stats = plant.step_sampled(0.0, 3.0, &times, Steps::Free, &mut sampled).unwrap();
                assert_eq!(sampled.len(), times.len());
                let worst = |states: &[State]| {
                    states
                        .iter()
                        .zip(&reference)
                        .map(|(a, b)| (a.theta - b.theta).abs().max((a.x - b.x).abs()))
                        .fold(0.0, f64::max)
                };
                let (e_sampled, e_stepped) = (worst(&sampled), worst(&stepped));
                assert!(
                    e_sampled <= (10.0 * TOL).max(1.5 * e_stepped),
                    "{name}, {method:?}: sampled {e_sampled:e} against stepped {e_stepped:e} ({} internal steps)",
                    stats.internal_steps
                );
                if name == "rail" {
                    assert!(events >= 1 && stats.events >= 1, "{name}: the cart must stick inside the step");
                }
                // The last sample is the step's end state, bit for bit.
                assert_eq!(sampled.last().unwrap().to_array().map(f64::to_bits), plant.state().to_array().map(f64::to_bits));
            }
        }
    }

    /// Sample times out of order, outside the step or NaN are refused, naming the time, and
    /// change neither the plant nor the output.
    #[test]
    fn bad_sample_times_are_refused_and_change_nothing() {
        for at in [vec![0.02, 0.01], vec![0.0, 0.01], vec![0.01, 0.2], vec![f64::NAN], vec![0.01, 0.01]] {
            let mut plant = paper_plant();
            let before = plant.clone();
            let mut out = vec![State::default()];
            let e = plant.step_sampled(0.0, 0.1, &at, Steps::Free, &mut out).unwrap_err();
            assert!(matches!(e, StepError::InvalidSampleTime(..)), "{at:?}: {e}");
            assert!(e.to_string().contains("sample time"), "{e}");
            assert_eq!((plant, out.len()), (before, 1), "{at:?}");
        }
    }

    /// Finite differences along a replayed step grid ([`Steps::Replay`]) are those of a smooth
    /// function: at identification's loosest tolerance they match a tight-tolerance reference
    /// derivative for a large and a small difference step alike, where free steps put the
    /// tolerance's noise, divided by the difference step, into the small one (the replayed error
    /// left, 2e-3 of the derivative, is the scheme's own at that tolerance). Cases: a dry pivot
    /// friction on a fixed cart (the parameter: the friction torque) and a cart that sticks on
    /// the paper's rail inside the step (an event, located in the replayed step; the parameter:
    /// the start angle).
    #[test]
    fn replayed_steps_give_the_derivative_of_a_smooth_function() {
        use crate::RailFriction;
        const TOL: f64 = 1e-7;
        let dry_pivot = PlantParams { cart_fixed: true, pivot_coulomb_friction: 0.01, ..PlantParams::PAPER };
        let rail = PlantParams { rail_friction: RailFriction::PAPER, ..PlantParams::PAPER };
        type Perturb = fn(&mut PlantParams, &mut State, f64);
        let cases: [(PlantParams, State, Perturb, &str); 2] = [
            (dry_pivot, State { theta: 2.5, ..State::default() }, |p, _, d| p.pivot_coulomb_friction += d, "dry pivot"),
            (rail, State { x: 0.0, x_dot: 0.8, theta: 2.8, theta_dot: 1.0 }, |_, s, d| s.theta += d, "rail"),
        ];
        let times: Vec<f64> = (1..=300).map(|k| k as f64 * 0.01).collect();
        for (params, start, perturb, name) in cases {
            let run = |tol: f64, d: f64, steps: Steps| {
                let (mut p, mut s) = (params, start);
                perturb(&mut p, &mut s, d);
                let mut plant = Plant::new(p, None, tol, s, 0.0).unwrap();
                let mut out = Vec::new();
                let stats = plant.step_sampled(0.0, 3.0, &times, steps, &mut out).unwrap();
                (out.iter().map(|s| s.theta).collect::<Vec<f64>>(), stats)
            };
            // Reference: central differences at a tight tolerance.
            let d_ref = 1e-5;
            let (up, _) = run(1e-13, d_ref, Steps::Free);
            let (down, _) = run(1e-13, -d_ref, Steps::Free);
            let reference: Vec<f64> = up.iter().zip(&down).map(|(a, b)| (a - b) / (2.0 * d_ref)).collect();
            let scale = reference.iter().fold(0.0, |m: f64, v| m.max(v.abs()));
            let mut grid = StepGrid::default();
            let (base, stats) = run(TOL, 0.0, Steps::Record(&mut grid));
            assert!(grid.len() >= stats.internal_steps as usize && grid.len() > 10, "{name}: {} ends", grid.len());
            if name == "rail" {
                assert!(stats.events >= 1, "{name}: the cart must stick inside the step");
            }
            let worst = |d: f64, steps: Steps| {
                let (moved, _) = run(TOL, d, steps);
                moved.iter().zip(&base).zip(&reference).map(|((a, b), r)| ((a - b) / d - r).abs()).fold(0.0, f64::max) / scale
            };
            for d in [1e-4, 1e-7] {
                let replayed = worst(d, Steps::Replay(&grid));
                assert!(replayed < 5e-3, "{name}, difference step {d:e}: replayed derivative off by {replayed:e}");
            }
            if name != "dry pivot" {
                continue;
            }
            // The case shows the noise the replay removes (measured: 3.0 against 2.3e-3; the
            // rail's steps, with no rejected steps to flip, change smoothly, 7e-6 against 1e-6).
            let free = worst(1e-7, Steps::Free);
            let replayed = worst(1e-7, Steps::Replay(&grid));
            assert!(free > 10.0 * replayed, "{name}: free steps {free:e} against replayed {replayed:e}");
        }
    }
}
