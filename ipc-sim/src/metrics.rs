//! Performance measures of a closed-loop run.

use crate::closed_loop::Trace;

/// Thresholds of "settled": |theta| and |x| below these for the rest of the run.
pub const SETTLED_THETA: f64 = 0.01;
pub const SETTLED_X: f64 = 0.02;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Metrics {
    /// Integral of |x| over the run [m.s].
    pub iae_x: f64,
    /// Integral of |theta| over the run [rad.s].
    pub iae_theta: f64,
    /// First time after which |theta| < 0.01 rad and |x| < 0.02 m hold to the end [s];
    /// `None` when the run does not settle.
    pub settling_time: Option<f64>,
    /// Largest |F| [N].
    pub peak_force: f64,
    /// Control effort: integral of F^2 [N^2.s].
    pub effort: f64,
    /// Control chatter: total variation of F, sum of |F_k - F_k-1| [N].
    pub chatter: f64,
    /// The pendulum never passed |theta| = pi/2.
    pub stayed_up: bool,
    /// Largest |theta| and |x| over the last 2 s [rad], [m].
    pub late_theta: f64,
    pub late_x: f64,
    /// Communication points at which the controller saturated or was out of range.
    pub saturated_points: usize,
}

/// Trapezoidal integral of `f(value)` over the trace's time grid.
fn integral(t: &[f64], v: &[f64], f: impl Fn(f64) -> f64) -> f64 {
    t.windows(2).zip(v.windows(2)).map(|(tw, vw)| 0.5 * (tw[1] - tw[0]) * (f(vw[0]) + f(vw[1]))).sum()
}

pub fn metrics(tr: &Trace) -> Metrics {
    let t_end = *tr.t.last().unwrap_or(&0.0);
    let mut settling_time = None;
    for i in (0..tr.t.len()).rev() {
        if tr.theta[i].abs() < SETTLED_THETA && tr.x[i].abs() < SETTLED_X {
            settling_time = Some(tr.t[i]);
        } else {
            break;
        }
    }
    // Settling needs the tail to be in the band for at least the last 2 s.
    if let Some(ts) = settling_time {
        if ts > t_end - 2.0 {
            settling_time = None;
        }
    }
    let late =
        |v: &[f64]| tr.t.iter().zip(v).filter(|(t, _)| **t >= t_end - 2.0).map(|(_, v)| v.abs()).fold(0.0, f64::max);
    Metrics {
        iae_x: integral(&tr.t, &tr.x, f64::abs),
        iae_theta: integral(&tr.t, &tr.theta, f64::abs),
        settling_time,
        peak_force: tr.force.iter().map(|f| f.abs()).fold(0.0, f64::max),
        effort: integral(&tr.t, &tr.force, |f| f * f),
        chatter: tr.force.windows(2).map(|w| (w[1] - w[0]).abs()).sum(),
        stayed_up: tr.theta.iter().all(|th| th.abs() < std::f64::consts::FRAC_PI_2),
        late_theta: late(&tr.theta),
        late_x: late(&tr.x),
        saturated_points: tr.status.iter().filter(|s| **s != 0).count(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metrics_of_a_known_signal() {
        // x = 0.1 for t < 1, then 0; theta = 0; F alternates +-1 every point for 0.5 s.
        let n = 5001;
        let t: Vec<f64> = (0..n).map(|i| i as f64 * 1e-3).collect();
        let x: Vec<f64> = t.iter().map(|t| if *t < 1.0 { 0.1 } else { 0.0 }).collect();
        let force: Vec<f64> = (0..n)
            .map(|i| {
                if (i as f64) * 1e-3 < 0.5 {
                    if i % 2 == 0 {
                        1.0
                    } else {
                        -1.0
                    }
                } else {
                    0.0
                }
            })
            .collect();
        let tr = Trace {
            theta: vec![0.0; n],
            x_dot: vec![0.0; n],
            theta_dot: vec![0.0; n],
            s: vec![0.0; n],
            psi_hat: vec![0.0; n],
            status: vec![0; n],
            t,
            x,
            force,
        };
        let m = metrics(&tr);
        assert!((m.iae_x - 0.1).abs() < 1e-3, "{}", m.iae_x);
        assert_eq!(m.settling_time, Some(1.0));
        assert_eq!(m.peak_force, 1.0);
        assert!((m.effort - 0.5).abs() < 2e-3, "{}", m.effort);
        // Points 0..=499 alternate +1/-1: 499 jumps of 2, then one of 1 back to 0.
        assert!((m.chatter - 999.0).abs() < 1e-9, "{}", m.chatter);
        assert!(m.stayed_up);
    }
}
