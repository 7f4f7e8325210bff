//! The drive between the force command and the cart: gain, dead zone, saturation and a pure
//! time delay.
//!
//! Off by default (gain 1, no dead zone, no force limit, no delay). A delayed command takes effect exactly
//! `delay` seconds after the communication point it was set at, so a communication step is
//! integrated piecewise between the instants at which the applied force changes.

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
}

impl ActuatorParams {
    pub const IDEAL: ActuatorParams = ActuatorParams { gain: 1.0, deadzone: 0.0, delay: 0.0, force_limit: 0.0 };

    /// Static map from command to force (gain after dead zone, then the saturation) [N].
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

/// Actuator with its command history (for the delay).
#[derive(Clone, Debug, PartialEq)]
pub struct Actuator {
    pub params: ActuatorParams,
    /// `(time the command was set, force it produces)`, oldest first; the first entry is the
    /// one in effect now.
    history: VecDeque<(f64, f64)>,
}

impl Actuator {
    /// `initial_command` is in effect from the start (before any delayed command arrives).
    pub fn new(params: ActuatorParams, start_time: f64, initial_command: f64) -> Actuator {
        let mut history = VecDeque::new();
        history.push_back((start_time - params.delay, params.force(initial_command)));
        Actuator { params, history }
    }

    /// Record a command set at time `t` without advancing anything: used to give a delayed
    /// actuator the commands it received before a simulation starts.
    pub fn record(&mut self, t: f64, command: f64) {
        self.history.push_back((t, self.params.force(command)));
    }

    /// Force on the cart now (the last one applied) [N].
    pub fn applied_force(&self) -> f64 {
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
        let plant_before = plant.clone();
        self.history.push_back((t, self.params.force(command)));
        let result = self.drive_pieces(plant, t, h);
        if result.is_err() {
            self.history = history_before;
            *plant = plant_before;
        }
        result
    }

    fn drive_pieces(&mut self, plant: &mut Plant, t: f64, h: f64) -> Result<StepStats, StepError> {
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
            let stats = plant.step(self.applied_force(), piece_end - now)?;
            total.internal_steps += stats.internal_steps;
            total.rejected_steps += stats.rejected_steps;
            total.events += stats.events;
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

    pub fn restore_history(&mut self, entries: Vec<(f64, f64)>) -> Result<(), String> {
        if entries.is_empty() || entries.iter().any(|(a, b)| !a.is_finite() || !b.is_finite()) {
            return Err("invalid actuator history".into());
        }
        self.history = entries.into();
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
