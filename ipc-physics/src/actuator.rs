//! The drive between the force command and the cart: a pure time delay, the static map (gain,
//! dead zone, saturation) and a first-order lag.
//!
//! ```text
//! command -> delay -> static map (gain, dead zone, limit) = F_map -> tau dF/dt = F_map - F -> cart
//! ```
//!
//! Off by default (gain 1, no dead zone, no force limit, no delay, no lag). A delayed command
//! takes effect exactly `delay` seconds after the communication point it was set at, so a
//! communication step is integrated piecewise between the instants at which `F_map` changes.
//!
//! The lag models the motor current and belt of a DC drive. The force limit acts on the lag's
//! input: the drive's current limit clamps the commanded current, and the applied force then
//! follows the clamped value (so it never exceeds the limit either). Between two changes of
//! `F_map` the lag's input is constant, so its exact solution
//! `F(s) = F_map + (F_start - F_map) exp(-s/tau)` ([`DriveForce`]) is handed to the integrator
//! as a known function of time instead of being a fifth integrated state: the force is then
//! exact (not within a tolerance) at every stage and at every trial point of the stick-slip
//! event location, and a small `tau` makes nothing stiff (an explicit integrator of
//! `dF/dt = (F_map - F)/tau` would need internal steps below ~3 tau for stability, for ever).

use crate::plant::{Plant, StepError, StepStats};
use std::collections::VecDeque;

/// Actuator parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActuatorParams {
    /// Applied force per commanded force beyond the dead zone [1].
    pub gain: f64,
    /// Commands with |F| below this produce no force; above, |F| - deadzone acts [N].
    pub deadzone: f64,
    /// Transport delay between command and force [s].
    pub delay: f64,
    /// Saturation of the drive: the force after gain and dead zone is clamped to
    /// `+-force_limit` [N]; 0 = no limit.
    pub force_limit: f64,
    /// Time constant `tau` of the first-order lag from the static map's force to the applied
    /// force, `tau dF/dt = F_map - F` [s]; 0 = no lag (the applied force is `F_map`).
    pub time_constant: f64,
}

impl ActuatorParams {
    pub const IDEAL: ActuatorParams =
        ActuatorParams { gain: 1.0, deadzone: 0.0, delay: 0.0, force_limit: 0.0, time_constant: 0.0 };

    /// Static map from command to force (gain after dead zone, then the saturation) [N]: the
    /// input of the lag.
    #[inline]
    pub fn force(&self, command: f64) -> f64 {
        let beyond = command.abs() - self.deadzone;
        let force = if beyond <= 0.0 { 0.0 } else { self.gain * beyond * command.signum() };
        if self.force_limit > 0.0 {
            force.clamp(-self.force_limit, self.force_limit)
        } else {
            force
        }
    }
}

/// The drive force over one piece of a step, as a function of the time `s` since the piece
/// began: the exact solution of `tau dF/dt = target - F` from `F(0) = start` (constant
/// `target` when `time_constant` is 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DriveForce {
    /// Applied force at the beginning of the piece [N].
    pub start: f64,
    /// The static map's force over the piece, the lag's input [N].
    pub target: f64,
    /// Lag time constant [s]; 0 = the force is `target` throughout.
    pub time_constant: f64,
}

impl DriveForce {
    /// A force held constant (no lag).
    pub const fn constant(force: f64) -> DriveForce {
        DriveForce { start: force, target: force, time_constant: 0.0 }
    }

    /// Force `s` seconds into the piece [N].
    #[inline]
    pub fn at(&self, s: f64) -> f64 {
        // Without lag (or at the lag's rest) exactly `target`: the default drive computes as
        // it did before the lag existed, bit for bit.
        if self.time_constant == 0.0 || self.start == self.target {
            self.target
        } else {
            self.target + (self.start - self.target) * (-s / self.time_constant).exp()
        }
    }

    /// Whether every number is finite (and the time constant >= 0).
    pub fn is_valid(&self) -> bool {
        self.start.is_finite() && self.target.is_finite() && self.time_constant.is_finite() && self.time_constant >= 0.0
    }
}

/// Actuator with its command history (for the delay) and its lag state (the applied force).
#[derive(Clone, Debug, PartialEq)]
pub struct Actuator {
    pub params: ActuatorParams,
    /// `(time the command was set, force it produces)`, oldest first; the first entry is the
    /// one in effect now.
    history: VecDeque<(f64, f64)>,
    /// Force on the cart now, the state of the lag [N]; with no lag the static map's force of
    /// the command in effect.
    applied: f64,
}

impl Actuator {
    /// `initial_command` is in effect from the start (before any delayed command arrives), and
    /// the lag is at rest with it: the applied force starts at its static map.
    pub fn new(params: ActuatorParams, start_time: f64, initial_command: f64) -> Actuator {
        let mut history = VecDeque::new();
        let applied = params.force(initial_command);
        history.push_back((start_time - params.delay, applied));
        Actuator { params, history, applied }
    }

    /// Record a command set at time `t` without advancing anything: used to give a delayed
    /// actuator the commands it received before a simulation starts.
    pub fn record(&mut self, t: f64, command: f64) {
        self.history.push_back((t, self.params.force(command)));
    }

    /// Force on the cart now [N]: the lag's state (the static map's force in effect when there
    /// is no lag).
    pub fn applied_force(&self) -> f64 {
        self.applied
    }

    /// The static map's force in effect now, the lag's input [N].
    pub fn mapped_force(&self) -> f64 {
        self.history.front().map_or(0.0, |e| e.1)
    }

    /// Drive `plant` over `[t, t + h]` with `command` set at `t`.
    pub fn drive(&mut self, plant: &mut Plant, t: f64, h: f64, command: f64) -> Result<StepStats, StepError> {
        if !(h.is_finite() && h > 0.0) {
            return Err(StepError::InvalidStepSize(h));
        }
        if !command.is_finite() {
            return Err(StepError::InvalidForce(command));
        }
        let history_before = self.history.clone();
        let (applied_before, plant_before) = (self.applied, plant.clone());
        self.history.push_back((t, self.params.force(command)));
        let result = self.drive_pieces(Some(plant), t, h);
        if result.is_err() {
            self.history = history_before;
            self.applied = applied_before;
            *plant = plant_before;
        }
        result
    }

    /// [`Actuator::drive`] for a caller that discards the plant and the actuator when a step
    /// fails (identification abandons the window): no copy of either is kept to restore them,
    /// which is a fifth of the cost of a 1 ms step. After an error both are unusable.
    pub fn drive_or_discard(&mut self, plant: &mut Plant, t: f64, h: f64, command: f64) -> Result<StepStats, StepError> {
        if !(h.is_finite() && h > 0.0) {
            return Err(StepError::InvalidStepSize(h));
        }
        if !command.is_finite() {
            return Err(StepError::InvalidForce(command));
        }
        self.history.push_back((t, self.params.force(command)));
        self.drive_pieces(Some(plant), t, h)
    }

    /// Advance the drive alone (delay and lag, no plant) over `[t, t + h]` with `command` set at
    /// `t`: to bring the lag's state to what the commands before a simulation left, as `drive`
    /// would have, where the plant's motion before it is not simulated (a window of a record).
    pub fn warm_up(&mut self, t: f64, h: f64, command: f64) -> Result<(), StepError> {
        if !(h.is_finite() && h > 0.0) {
            return Err(StepError::InvalidStepSize(h));
        }
        if !command.is_finite() {
            return Err(StepError::InvalidForce(command));
        }
        self.history.push_back((t, self.params.force(command)));
        self.drive_pieces(None, t, h).map(|_| ())
    }

    fn drive_pieces(&mut self, mut plant: Option<&mut Plant>, t: f64, h: f64) -> Result<StepStats, StepError> {
        let eps = 1e-12 * (1.0 + t.abs());
        let delay = self.params.delay;
        let end = t + h;
        let mut now = t;
        let mut total = StepStats::default();
        loop {
            // Commands whose effect time has come replace the one in effect.
            while self.history.len() > 1 && self.history[1].0 + delay <= now + eps {
                self.history.pop_front();
            }
            let next_change = if self.history.len() > 1 { self.history[1].0 + delay } else { f64::INFINITY };
            let piece_end = if next_change < end - eps { next_change } else { end };
            // The lag's input is constant over the piece: its exact solution drives the plant.
            let force = DriveForce {
                start: self.applied,
                target: self.mapped_force(),
                time_constant: self.params.time_constant,
            };
            if let Some(plant) = plant.as_deref_mut() {
                let stats = plant.step_with(force, piece_end - now)?;
                total.internal_steps += stats.internal_steps;
                total.rejected_steps += stats.rejected_steps;
                total.events += stats.events;
            }
            self.applied = force.at(piece_end - now);
            now = piece_end;
            if piece_end >= end {
                break;
            }
        }
        Ok(total)
    }

    /// History for FMU state serialisation.
    pub fn history(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.history.iter().copied()
    }

    /// Restore the command history and the lag state (the applied force) of a saved drive.
    pub fn restore(&mut self, entries: Vec<(f64, f64)>, applied_force: f64) -> Result<(), crate::plant::RestoreError> {
        use crate::plant::RestoreError;
        if entries.is_empty() || entries.iter().any(|(a, b)| !a.is_finite() || !b.is_finite()) {
            return Err(RestoreError::ActuatorHistory);
        }
        if !applied_force.is_finite() {
            return Err(RestoreError::AppliedForce(applied_force));
        }
        self.history = entries.into();
        self.applied = applied_force;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{PlantParams, State};

    #[test]
    fn dead_zone_and_gain() {
        let a = ActuatorParams { gain: 0.8, deadzone: 2.0, ..ActuatorParams::IDEAL };
        assert_eq!(a.force(1.5), 0.0);
        assert_eq!(a.force(-1.5), 0.0);
        assert!((a.force(5.0) - 2.4).abs() < 1e-15);
        assert!((a.force(-5.0) + 2.4).abs() < 1e-15);
    }

    /// A block (negligible pendulum) pushed by a delayed step: x(t) = F (t - delay)^2 / (2 M)
    /// after the delay, 0 before, for any communication step.
    #[test]
    fn delayed_step_acts_exactly_after_the_delay() {
        let p = PlantParams { pendulum_mass: 1e-12, ..PlantParams::PAPER };
        for (h, delay) in [(1e-3f64, 0.0123f64), (1e-2, 0.0123), (5e-3, 0.005)] {
            let mut plant = Plant::new(p, None, 1e-12, State::default(), 0.0).unwrap();
            let mut act = Actuator::new(ActuatorParams { delay, ..ActuatorParams::IDEAL }, 0.0, 0.0);
            let n = (0.1 / h).round() as usize;
            for k in 0..n {
                act.drive(&mut plant, k as f64 * h, h, 4.2).unwrap();
                let t = (k + 1) as f64 * h;
                let expected = if t > delay { 4.2 * (t - delay).powi(2) / (2.0 * p.cart_mass) } else { 0.0 };
                assert!(
                    (plant.state().x - expected).abs() < 1e-12,
                    "h {h} delay {delay} t {t}: {} vs {expected}",
                    plant.state().x
                );
            }
        }
    }
}
