//! The safety supervisor: latches faults into a safe state and re-arms only on request.
//!
//! * Any fault (link event of an exchange, or a condition of the sample: rail limit, angle
//!   limit, drive) disarms: the controller must then command zero current with the drive
//!   disabled. The fault's bit stays in `latched` (the FMU's `fault_code`) for the episode.
//! * Each kind of fault is reported once per episode (the first message of its kind), however
//!   often it recurs; the counters count every occurrence (frames) or every onset (conditions:
//!   a pendulum lying beyond the safety angle for a second is one violation, not a thousand).
//! * When the last exchange is clean again (a sample, no link event, no condition) that is
//!   reported once; re-arming stays explicit ([`Supervisor::rearm`]), and is refused, with the
//!   reason, while anything persists.

use crate::backend::{fault, Sample};
use crate::protocol::status;

/// Safety limits on the measured state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Largest |x| allowed, m (the rail: 1 m each side of the centre).
    pub x_max: f64,
    /// Largest |theta| allowed, rad.
    pub theta_max: f64,
}

/// Conditions of a sample that are faults, with one message each.
pub fn conditions(sample: &Sample, limits: &Limits) -> (u32, Vec<(u32, String)>) {
    let mut bits = 0;
    let mut msgs = Vec::new();
    let flags = sample.frame.flags;
    if sample.x.is_nan() || sample.x.abs() > limits.x_max {
        bits |= fault::RAIL_LIMIT;
        msgs.push((
            fault::RAIL_LIMIT,
            format!("cart at x = {:.4} m is beyond the rail limit +/-{} m", sample.x, limits.x_max),
        ));
    } else if flags & (status::LIMIT_NEG | status::LIMIT_POS) != 0 {
        bits |= fault::RAIL_LIMIT;
        let side = if flags & status::LIMIT_NEG != 0 { "negative" } else { "positive" };
        msgs.push((
            fault::RAIL_LIMIT,
            format!("limit switch at the {side} end of the rail pressed (x = {:.4} m)", sample.x),
        ));
    }
    if sample.theta.is_nan() || sample.theta.abs() > limits.theta_max {
        bits |= fault::ANGLE_LIMIT;
        msgs.push((
            fault::ANGLE_LIMIT,
            format!(
                "pendulum at theta = {:.2} deg is beyond the safety angle +/-{:.2} deg",
                sample.theta.to_degrees(),
                limits.theta_max.to_degrees()
            ),
        ));
    }
    let drive = [
        (status::DRIVE_FAULT, "the drive reports a fault"),
        (status::ESTOP, "emergency stop pressed"),
        (status::WATCHDOG, "the rig's command watchdog disabled the drive (commands came too late)"),
    ];
    for (flag, text) in drive {
        if flags & flag != 0 {
            if bits & fault::DRIVE == 0 {
                msgs.push((fault::DRIVE, text.to_string()));
            }
            bits |= fault::DRIVE;
        }
    }
    (bits, msgs)
}

/// What the supervisor has to say (the FMU logs it).
#[derive(Clone, Debug, PartialEq)]
pub enum Note {
    /// A fault of a kind not yet reported in this episode (log as a warning).
    Fault { bit: u32, message: String, first: bool },
    /// Everything is clean again; waiting for a re-arm (log as an event).
    Cleared,
    /// Re-armed: the law drives the rig again.
    Rearmed { was: u32 },
    /// Re-arm refused: a condition persists.
    RearmRefused(String),
}

/// Safe-state latch, per-episode logging and condition counters.
#[derive(Clone, Debug, PartialEq)]
pub struct Supervisor {
    /// The law's command reaches the drive.
    pub armed: bool,
    /// Faults of the current episode (0 while armed).
    pub latched: u32,
    /// Kinds reported in this episode.
    logged: u32,
    /// Conditions of the last sample.
    present: u32,
    /// What was wrong with the last exchange (link events | conditions), 0 if it was clean.
    last_problems: u32,
    /// The last exchange produced a sample.
    last_had_sample: bool,
    cleared_reported: bool,
    /// Onsets of rail / angle limit violations.
    pub limit_violations: u64,
    /// Onsets of drive faults (drive fault, emergency stop, watchdog).
    pub drive_faults: u64,
}

impl Default for Supervisor {
    fn default() -> Self {
        Supervisor::new()
    }
}

impl Supervisor {
    pub fn new() -> Supervisor {
        Supervisor {
            armed: true,
            latched: 0,
            logged: 0,
            present: 0,
            last_problems: 0,
            last_had_sample: true,
            cleared_reported: false,
            limit_violations: 0,
            drive_faults: 0,
        }
    }

    /// Feed one exchange: its link events with their messages, and the conditions of its
    /// sample (None: no sample). Returns what to log.
    pub fn observe(
        &mut self,
        link_events: u32,
        link_messages: &[(u32, String)],
        sample_conditions: Option<(u32, Vec<(u32, String)>)>,
    ) -> Vec<Note> {
        let mut notes = Vec::new();
        let mut messages: Vec<(u32, String)> = link_messages.to_vec();
        let conditions = match sample_conditions {
            Some((bits, msgs)) => {
                let onset = bits & !self.present;
                self.limit_violations +=
                    ((onset & fault::RAIL_LIMIT != 0) as u64) + ((onset & fault::ANGLE_LIMIT != 0) as u64);
                self.drive_faults += (onset & fault::DRIVE != 0) as u64;
                self.present = bits;
                messages.extend(msgs);
                self.last_had_sample = true;
                bits
            }
            None => {
                self.last_had_sample = false;
                0
            }
        };
        let problems = link_events | conditions;
        self.last_problems = problems;
        if problems != 0 {
            let first = self.armed || self.latched == 0;
            self.armed = false;
            self.latched |= problems;
            self.cleared_reported = false;
            let mut first_note = first;
            for (bit, message) in messages {
                if self.logged & bit == 0 {
                    self.logged |= bit;
                    notes.push(Note::Fault { bit, message, first: first_note });
                    first_note = false;
                }
            }
        } else if !self.armed && self.last_had_sample && !self.cleared_reported {
            self.cleared_reported = true;
            notes.push(Note::Cleared);
        }
        notes
    }

    /// Whether the last exchange was clean (a sample, no fault of any kind).
    pub fn clear_now(&self) -> bool {
        self.last_had_sample && self.last_problems == 0
    }

    /// Explicit re-arm request.
    pub fn rearm(&mut self) -> Option<Note> {
        if self.armed {
            return None;
        }
        if !self.clear_now() {
            let what = if !self.last_had_sample {
                "no sensor frame in the last step".to_string()
            } else {
                fault::describe(self.last_problems)
            };
            return Some(Note::RearmRefused(what));
        }
        let was = self.latched;
        self.armed = true;
        self.latched = 0;
        self.logged = 0;
        self.cleared_reported = false;
        Some(Note::Rearmed { was })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::SensorFrame;

    fn sample(x: f64, theta: f64, flags: u16) -> Sample {
        Sample { frame: SensorFrame { flags, ..Default::default() }, x, theta, dt: 1e-3, restarted: false }
    }
    const LIM: Limits = Limits { x_max: 1.0, theta_max: 0.5 };

    #[test]
    fn conditions_of_samples() {
        assert_eq!(conditions(&sample(0.5, 0.1, 0), &LIM).0, 0);
        assert_eq!(conditions(&sample(1.01, 0.1, 0), &LIM).0, fault::RAIL_LIMIT);
        assert_eq!(conditions(&sample(0.0, -0.6, 0), &LIM).0, fault::ANGLE_LIMIT);
        assert_eq!(conditions(&sample(0.0, 0.0, status::LIMIT_POS), &LIM).0, fault::RAIL_LIMIT);
        assert_eq!(conditions(&sample(0.0, 0.0, status::DRIVE_FAULT | status::ESTOP), &LIM).0, fault::DRIVE);
        assert_eq!(conditions(&sample(f64::NAN, 0.0, 0), &LIM).0, fault::RAIL_LIMIT);
    }

    #[test]
    fn fault_latches_logs_once_and_rearms_only_when_clear() {
        let mut s = Supervisor::new();
        let clean = || Some((0, vec![]));
        assert!(s.observe(0, &[], clean()).is_empty());
        // three corrupt frames in a row: logged once, latched
        for i in 0..3 {
            let notes = s.observe(fault::CORRUPT, &[(fault::CORRUPT, "bad CRC".into())], Some((0, vec![])));
            assert_eq!(notes.len(), usize::from(i == 0), "{notes:?}");
            assert!(!s.armed);
        }
        // the pendulum then falls beyond the limit: a new kind, logged once
        let falling = || Some(conditions(&sample(0.0, 0.7, 0), &LIM));
        let n = s.observe(0, &[], falling());
        assert!(matches!(&n[..], [Note::Fault { bit, first: false, .. }] if *bit == fault::ANGLE_LIMIT), "{n:?}");
        assert!(s.observe(0, &[], falling()).is_empty());
        assert_eq!(s.limit_violations, 1, "one onset");
        assert_eq!(s.latched, fault::CORRUPT | fault::ANGLE_LIMIT);
        // re-arm refused while it persists
        assert!(matches!(s.rearm(), Some(Note::RearmRefused(w)) if w.contains("angle")));
        // clears: reported once, still disarmed
        assert_eq!(s.observe(0, &[], clean()), vec![Note::Cleared]);
        assert!(s.observe(0, &[], clean()).is_empty());
        assert!(!s.armed);
        assert_eq!(s.rearm(), Some(Note::Rearmed { was: fault::CORRUPT | fault::ANGLE_LIMIT }));
        assert!(s.armed && s.latched == 0);
        // a new episode logs again
        let n = s.observe(fault::CORRUPT, &[(fault::CORRUPT, "bad CRC".into())], clean());
        assert!(matches!(&n[..], [Note::Fault { first: true, .. }]));
    }

    #[test]
    fn timeout_without_sample_blocks_rearm() {
        let mut s = Supervisor::new();
        s.observe(fault::TIMEOUT, &[(fault::TIMEOUT, "silent".into())], None);
        assert!(matches!(s.rearm(), Some(Note::RearmRefused(_))));
        s.observe(0, &[], Some((0, vec![])));
        assert!(matches!(s.rearm(), Some(Note::Rearmed { .. })));
    }
}
