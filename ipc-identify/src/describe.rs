//! What the nominal model gets wrong, in physical terms: for a hanging pendulum the swing's
//! amplitude loss and period, replayed open loop; for a moving cart the force the measurement
//! implies on top of the model's, and what it follows (the direction of motion, the velocity,
//! the commanded force).

use crate::model::ModelConfig;
use crate::shooting::{self, Experiment};
use nalgebra::{DMatrix, DVector};

/// Amplitudes of a swinging pendulum: the largest |theta - centre| between consecutive
/// crossings of the centre, with its time. Robust to measurement noise (which makes many small
/// local maxima) as long as the swing is larger than the noise.
pub fn swing_peaks(t: &[f64], theta: &[f64], centre: f64) -> Vec<(f64, f64)> {
    let d: Vec<f64> = theta.iter().map(|v| v - centre).collect();
    let noise = 0.01;
    let mut peaks = Vec::new();
    let mut sign = 0.0;
    let mut best: Option<(f64, f64)> = None;
    let started_at_crossing = d.first().is_some_and(|v| v.abs() <= noise);
    let mut first_dropped = false;
    for (i, &v) in d.iter().enumerate() {
        // Hysteresis: a half swing ends when the angle is clearly on the other side.
        let s = if v > noise {
            1.0
        } else if v < -noise {
            -1.0
        } else {
            sign
        };
        if s != sign && sign != 0.0 {
            if let Some(p) = best.take() {
                peaks.push(p);
            }
        }
        if s != sign && sign != 0.0 && !first_dropped {
            first_dropped = true;
            if !started_at_crossing {
                // The record began in mid swing: that first half swing is partial.
                peaks.clear();
            }
        }
        sign = s;
        if sign != 0.0 && best.map_or(true, |(_, a)| v.abs() > a) {
            best = Some((t[i], v.abs()));
        }
    }
    peaks
}

/// The episode in which a free-swing sentence and replay mean something: the longest episode
/// that is a free swing (no force in it, hanging down: the median angle within 0.5 rad of pi)
/// and holds at least two windows. Nothing is computed across episode boundaries.
pub fn free_swing_episode(exp: &Experiment) -> Option<usize> {
    let d = &exp.data;
    let episodes = d.episodes();
    (0..episodes.len())
        .filter(|&k| {
            let e = &episodes[k];
            let unforced = d.force.as_ref().map_or(true, |f| f[e.start..e.end].iter().all(|v| *v == 0.0));
            let mut a: Vec<f64> = d.theta[e.start..e.end].iter().map(|t| t.rem_euclid(std::f64::consts::TAU)).collect();
            a.sort_by(f64::total_cmp);
            let hanging = a.get(a.len() / 2).is_some_and(|m| (m - std::f64::consts::PI).abs() < 0.5);
            unforced && hanging && exp.windows.iter().filter(|w| w.segment == k).count() >= 2
        })
        .max_by_key(|&k| episodes[k].end - episodes[k].start)
}

/// Simulate the free-swing episode ([`free_swing_episode`]) open loop from its first window's
/// state (only meaningful for a hanging, stable pendulum): the angle at every tenth sample.
pub fn long_replay(exp: &Experiment, cfg: &ModelConfig) -> Option<(Vec<f64>, Vec<f64>)> {
    let d = &exp.data;
    let episode = free_swing_episode(exp)?;
    let first = exp.windows.iter().find(|w| w.segment == episode)?;
    let last = exp.windows.iter().rev().find(|w| w.segment == episode)?;
    let w = shooting::Window {
        start: first.start,
        end: last.end,
        segment: episode,
        episode_start: first.episode_start,
        samples: (first.start + 10..=last.end).step_by(10).collect(),
        state: first.state,
        free: Vec::new(),
    };
    let mut r = Vec::new();
    exp.window_residuals(cfg, &w, &mut r)?;
    let per = if d.x.is_some() { 2 } else { 1 };
    let t: Vec<f64> = w.samples.iter().map(|&k| d.time[k]).collect();
    let theta: Vec<f64> =
        w.samples.iter().enumerate().map(|(j, &k)| d.theta[k] + r[j * per] * exp.theta_scale).collect();
    Some((t, theta))
}

/// A held-out gain from which on a candidate shows that the nominal model misses something,
/// whatever the cart-force analysis sees (it looks only at the cart's acceleration).
pub const SEVERALFOLD: f64 = 2.0;

/// The sentence(s) of the report on what the nominal model gets wrong. `best_candidate`: the
/// first round's best held-out gain and its effect, so the text never calls the nominal model
/// complete when a fit says otherwise.
pub fn describe(
    exp: &Experiment,
    nominal: &ModelConfig,
    extended: &ModelConfig,
    horizon: f64,
    rmse: (f64, Option<f64>),
    best_candidate: Option<(&str, f64)>,
) -> String {
    let d = &exp.data;
    let swing = free_swing_episode(exp).map(|k| d.episodes()[k].clone());
    let mut s = format!(
        "Predicting {horizon} s ahead from the measured state, the nominal model's angle error is {:.3} rad RMS",
        rmse.0
    );
    if let Some(x) = rmse.1 {
        // Under a centimetre in millimetres: a lab's 0.2 mm would read "0.000 m".
        let error = if x < 0.01 { format!("{:.2} mm", 1e3 * x) } else { format!("{x:.3} m") };
        s += &format!(" and its cart position error {error} RMS");
    }
    s += ".";
    if let Some(e) = swing {
        let centre = std::f64::consts::PI;
        let measured = swing_peaks(&d.time[e.start..e.end], &d.theta[e.start..e.end], centre);
        if let (Some((t_end, _)), Some((tm, theta_m))) = (measured.last(), long_replay(exp, nominal)) {
            let model = swing_peaks(&tm, &theta_m, centre);
            let span = |p: &[(f64, f64)]| -> Option<(f64, f64)> {
                let (a, b) = (p.first()?, p.iter().rev().find(|q| q.0 <= *t_end)?);
                let periods = (p.len() as f64 - 1.0) / 2.0;
                Some((
                    1.0 - b.1 / a.1,
                    if periods > 0.0 { 2.0 * (b.0 - a.0) / (p.len() as f64 - 1.0) } else { f64::NAN },
                ))
            };
            if let (Some((lm, pm)), Some((lo, po))) = (span(&measured), span(&model)) {
                s += &format!(
                    " The measured swing loses {:.0} % of its amplitude in {:.0} s with a mean period of {:.3} s; \
                     the nominal model loses {:.0} % with a period of {:.3} s.",
                    100.0 * lm,
                    t_end - measured[0].0,
                    pm,
                    100.0 * lo,
                    po
                );
                if extended != nominal {
                    if let Some((te, theta_e)) = long_replay(exp, extended) {
                        if let Some((le, pe)) = span(&swing_peaks(&te, &theta_e, centre)) {
                            s +=
                                &format!(" The extended model loses {:.0} % with a period of {:.3} s.", 100.0 * le, pe);
                        }
                    }
                }
            }
        }
    }
    if let Some(cart) = cart_force_statement(exp, nominal, best_candidate) {
        s += " ";
        s += &cart;
    }
    s
}

/// One instant of the record where the cart's motion is estimated (local quadratic fits).
#[derive(Clone, Copy, Debug)]
pub struct CartPoint {
    pub velocity: f64,
    /// Force the nominal drive delivers for the logged commands, averaged as the acceleration [N].
    pub drive: f64,
    /// Horizontal force on the cart that the measured motion needs beyond what the nominal
    /// model applies (drive, its own rail friction): what the measurement shows that the model
    /// lacks [N].
    pub extra: f64,
    /// The cart stands still (speed below three standard deviations of its estimate).
    pub at_rest: bool,
}

/// The force on the cart that the measurement implies beyond the nominal model's, at instants
/// spaced one fit span apart (about independent), and what it follows.
pub struct CartForceAnalysis {
    pub points: Vec<CartPoint>,
}

/// Least squares `y ~ X c`: coefficients, their standard errors and the residuals (`None` if
/// the columns of `X` are linearly dependent).
fn regress(x: &DMatrix<f64>, y: &DVector<f64>) -> Option<(DVector<f64>, DVector<f64>, DVector<f64>)> {
    let n = x.ncols();
    let normal = x.tr_mul(x).cholesky()?;
    let coef = normal.solve(&x.tr_mul(y));
    let left = y - x * &coef;
    let dof = y.len().saturating_sub(n).max(1) as f64;
    let s2 = left.norm_squared() / dof;
    let se = normal.inverse().diagonal().map(|v| (s2 * v).max(0.0).sqrt());
    Some((coef, se, left))
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

impl CartForceAnalysis {
    /// `None` without a cart position, or with too short a record. At instants inside every
    /// prediction window the missing acceleration is the curvature of the measured minus the
    /// simulated cart position (the nominal model driven by the logged force from the window's
    /// first-guess start state: the force's fast changes act on both and cancel), times the cart's
    /// inertia by the nominal equations of motion.
    pub fn new(exp: &Experiment, nominal: &ModelConfig) -> Option<CartForceAnalysis> {
        let d = &exp.data;
        let xs = d.x.as_ref()?;
        let n = d.time.len();
        let dt = (d.time[n - 1] - d.time[0]) / (n - 1) as f64;
        // 25 ms each side: long enough to see an acceleration through the noise.
        let k = ((0.025 / dt).round() as usize).clamp(3, 50);
        let p = &nominal.plant;
        let mut points = Vec::new();
        for w in &exp.windows {
            // From the window's first-guess start state, not one fitted for the nominal model: a
            // free start state lets a model that lacks a force lean the pendulum to imitate part of
            // it, while an error of the first guess in x and x' is a line, without curvature.
            let mut r = Vec::new();
            exp.simulate_offsets(nominal, w, &vec![0.0; w.free.len()], &mut r)?;
            let times: Vec<f64> = w.samples.iter().map(|&i| d.time[i]).collect();
            // measured - simulated, in metres
            let gap: Vec<f64> = (0..w.samples.len()).map(|j| -r[2 * j + 1] * exp.x_scale).collect();
            // The drive force integrated twice (a position): its curvature under the same local
            // fit is the drive averaged exactly as the missing acceleration is.
            let (mut pos, mut vel) = (vec![0.0; w.end - w.start + 1], 0.0);
            for i in w.start..w.end {
                let f = d.force.as_ref().map_or(0.0, |f| nominal.actuator.force(f[i]));
                let h = d.time[i + 1] - d.time[i];
                pos[i + 1 - w.start] = pos[i - w.start] + vel * h + 0.5 * f * h * h;
                vel += f * h;
            }
            let integrated: Vec<f64> = w.samples.iter().map(|&i| pos[i - w.start]).collect();
            let measured: Vec<f64> = w.samples.iter().map(|&i| xs[i]).collect();
            let stride = w.samples.get(1).map_or(1, |b| b - w.samples[0]).max(1);
            let kr = (k / stride).max(3);
            let mut j = kr;
            while j + kr < w.samples.len() {
                let i = w.samples[j];
                let fit = |y: &[f64]| shooting::local_fit(&times, y, j, kr, exp.x_scale);
                let missing = fit(&gap).curvature;
                let fx = fit(&measured);
                let theta = shooting::local_fit(&d.time, &d.theta, i, k.min(i).min(n - 1 - i), exp.theta_scale).value
                    - nominal.theta_offset;
                let inertia = p.cart_mass + p.pendulum_mass * theta.sin().powi(2);
                points.push(CartPoint {
                    velocity: fx.slope,
                    drive: fit(&integrated).curvature,
                    extra: missing * inertia,
                    at_rest: fx.slope.abs() < 3.0 * fx.slope_sd,
                });
                j += 2 * kr + 1;
            }
        }
        (points.len() >= 12).then_some(CartForceAnalysis { points })
    }

    /// The sentence(s): where the cart moves, the extra force's significant terms (against the
    /// direction of motion, proportional to the velocity, to the drive force) and the holding
    /// force at rest. (Not stated: how a dry level varies along the rail; over stretches of a
    /// 30 s record its estimates scatter as much for a constant level as for the paper's curve.)
    pub fn statement(&self) -> String {
        self.statement_given(None)
    }

    /// [`CartForceAnalysis::statement`], knowing the best held-out gain of a fitted candidate:
    /// when it is [`SEVERALFOLD`] or more, the analysis's silence is not evidence that nothing is
    /// missing, and the text says what the fit found instead.
    pub fn statement_given(&self, best_candidate: Option<(&str, f64)>) -> String {
        let moving: Vec<&CartPoint> = self.points.iter().filter(|p| !p.at_rest).collect();
        let resting: Vec<&CartPoint> = self.points.iter().filter(|p| p.at_rest).collect();
        let mut s = String::new();
        let mut scatter = f64::INFINITY;
        if moving.len() >= 12 {
            let extra: Vec<f64> = moving.iter().map(|p| p.extra).collect();
            // No acceleration term: with the drive it is nearly collinear (F = m a), and the two
            // then trade off into spurious opposite terms.
            let names = ["direction", "velocity", "drive"];
            // Design matrix: a constant, then one column per named term.
            let x = DMatrix::from_fn(moving.len(), 1 + names.len(), |i, j| match j {
                0 => 1.0,
                1 => moving[i].velocity.signum(),
                2 => moving[i].velocity,
                _ => moving[i].drive,
            });
            let total = rms(&extra);
            let mut terms = Vec::new();
            if let Some((coef, se, left)) = regress(&x, &DVector::from_column_slice(&extra)) {
                // What the terms leave: the scatter of the estimate itself.
                scatter = rms(left.as_slice());
                for j in 0..names.len() {
                    let (c, e) = (coef[j + 1], se[j + 1]);
                    let share = (c * x.column(j + 1).norm() / (moving.len() as f64).sqrt()).abs();
                    // Clearly nonzero, and a visible part of the extra force.
                    if (c / e).abs() > 5.0 && share > 0.1 * total {
                        terms.push((share, names[j], c, e));
                    }
                }
            }
            terms.sort_by(|a, b| b.0.total_cmp(&a.0));
            s += &format!(
                "Where the cart moves ({} of {} instants), the force its measured motion implies beyond the model's is \
                 {:.2} N RMS (estimation noise included)",
                moving.len(),
                self.points.len(),
                total
            );
            if terms.is_empty() {
                s += " and follows neither the direction of motion, the velocity nor the drive force";
                match best_candidate.filter(|(_, gain)| *gain >= SEVERALFOLD) {
                    Some((effect, gain)) => {
                        s += &format!(
                        ", yet the model is incomplete: the candidate {effect} predicts the held-out data {gain:.1}x \
                             better."
                    )
                    }
                    None => s += ": no systematic cart force is missing.",
                }
            } else {
                let against = |c: f64| if c < 0.0 { "against" } else { "along" };
                let parts: Vec<String> = terms
                    .iter()
                    .map(|&(_, name, c, e)| match name {
                        "direction" => format!(
                            "{:.2} ± {:.2} N {} the direction of motion whatever the speed (dry friction)",
                            c.abs(),
                            1.96 * e,
                            against(c)
                        ),
                        "velocity" => format!(
                            "{:.2} ± {:.2} N·s/m times the velocity, {} it (viscous friction)",
                            c.abs(),
                            1.96 * e,
                            against(c)
                        ),
                        _ => format!(
                            "{:+.0} ± {:.0} % of the drive force (the cart responds to {:.0} % of it: a weaker drive or \
                             a heavier cart)",
                            100.0 * c,
                            196.0 * e,
                            100.0 * (1.0 + c)
                        ),
                    })
                    .collect();
                s += &format!(": {}.", parts.join("; "));
            }
        }
        let mut hold: Vec<f64> = resting.iter().map(|p| p.extra.abs()).collect();
        hold.sort_by(f64::total_cmp);
        // At rest at a tenth of the instants or more, held by clearly more than the scatter.
        if resting.len() >= 6 && resting.len() * 10 >= self.points.len() && hold[hold.len() / 2] > 2.0 * scatter {
            let p90 = hold[hold.len() * 9 / 10];
            s += &format!(
                "{}The cart stands still at {} of {} instants, held there against up to {:.2} N (90th percentile) that \
                 the model has nothing to hold against.",
                if s.is_empty() { "" } else { " " },
                resting.len(),
                self.points.len(),
                p90
            );
        }
        s
    }
}

/// The cart part of the statement, for a record with a moving cart.
fn cart_force_statement(exp: &Experiment, nominal: &ModelConfig, best: Option<(&str, f64)>) -> Option<String> {
    if exp.cart_fixed || !exp.data.x.as_ref().is_some_and(|x| x.iter().any(|v| (v - x[0]).abs() > 1e-9)) {
        return None;
    }
    Some(CartForceAnalysis::new(exp, nominal)?.statement_given(best))
}
