//! Multiple shooting: the record is cut into short windows; each window is simulated from the
//! measured state at its start, so the error measures how well the model predicts over a
//! horizon, and stays meaningful for an unstable pendulum that no model can replay open loop.

use crate::data::Dataset;
use crate::model::ModelConfig;
use ipc_physics::{Actuator, Plant, State};

/// Half-width (samples) of the local quadratic fit that estimates the state at a window start.
const FIT_HALF_WIDTH: usize = 12;
/// Residual samples per window (the rest are skipped to keep the cost down).
const SAMPLES_PER_WINDOW: usize = 100;
/// Weight of the local-fit estimate of a start velocity against the window's own residuals.
const PRIOR_WEIGHT: f64 = 1.0;

/// One prediction window: samples `start..=end` of the data.
#[derive(Clone, Debug, PartialEq)]
pub struct Window {
    pub start: usize,
    pub end: usize,
    /// Sample indices at which residuals are taken (after the start).
    pub samples: Vec<usize>,
    /// Measured state at the start (smoothed).
    pub state: State,
    /// Standard deviation of the estimated `theta_dot` and `x_dot` at the start; `None` where the
    /// velocity came from a measured column (then it is not refined).
    pub theta_dot_sigma: Option<f64>,
    pub x_dot_sigma: Option<f64>,
    /// Standard deviation of the smoothed start positions (always estimated).
    pub theta_sigma: Option<f64>,
    pub x_sigma: Option<f64>,
}

/// The experiment as the model sees it.
#[derive(Clone, Debug)]
pub struct Experiment {
    pub data: Dataset,
    pub cart_fixed: bool,
    pub windows: Vec<Window>,
    /// Normalisation of the residual channels (typical variation of theta and x).
    pub theta_scale: f64,
    pub x_scale: f64,
    /// Integrator tolerance used while fitting.
    pub tolerance: f64,
    /// Typical measurement noise of a residual sample, in normalised units.
    pub residual_noise: f64,
}

/// Value, slope and the slope's standard deviation at sample `i`, from a least-squares quadratic
/// through `i-k ..= i+k` (the noise level is estimated from the fit's own residuals).
fn local_fit(t: &[f64], y: &[f64], i: usize, k: usize) -> (f64, f64, f64) {
    let (v, slope, _, slope_sd) = local_fit_sd(t, y, i, k);
    (v, slope, slope_sd)
}

/// As [`local_fit`], also returning the standard deviation of the value:
/// `(value, slope, value_sd, slope_sd)`.
fn local_fit_sd(t: &[f64], y: &[f64], i: usize, k: usize) -> (f64, f64, f64, f64) {
    let (lo, hi) = (i.saturating_sub(k), (i + k).min(t.len() - 1));
    // Fit y = c0 + c1 u + c2 u^2 with u = t - t_i (normal equations, 3x3).
    let mut s = [0.0f64; 5];
    let mut b = [0.0f64; 3];
    for j in lo..=hi {
        let u = t[j] - t[i];
        let mut p = 1.0;
        for (m, sm) in s.iter_mut().enumerate() {
            *sm += p;
            if m < 3 {
                b[m] += p * y[j];
            }
            p *= u;
        }
    }
    let a: Vec<Vec<f64>> = vec![vec![s[0], s[1], s[2]], vec![s[1], s[2], s[3]], vec![s[2], s[3], s[4]]];
    let Some(c) = crate::fit::solve(&a, &b) else { return (y[i], 0.0, f64::INFINITY, f64::INFINITY) };
    let n = (hi - lo + 1) as f64;
    let sse: f64 = (lo..=hi)
        .map(|j| {
            let u = t[j] - t[i];
            (y[j] - (c[0] + c[1] * u + c[2] * u * u)).powi(2)
        })
        .sum();
    let noise_var = sse / (n - 3.0).max(1.0);
    // Variance of the slope: noise variance times the (1,1) element of the inverse normal matrix.
    let e0 = crate::fit::solve(&a, &[1.0, 0.0, 0.0]).map_or(f64::INFINITY, |col| col[0]);
    let e1 = crate::fit::solve(&a, &[0.0, 1.0, 0.0]).map_or(f64::INFINITY, |col| col[1]);
    (c[0], c[1], (noise_var * e0).max(0.0).sqrt(), (noise_var * e1).max(0.0).sqrt())
}

fn std_dev(v: &[f64]) -> f64 {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
}

impl Experiment {
    /// Cut `data` into windows of `horizon` seconds.
    pub fn new(data: Dataset, horizon: f64) -> Result<Experiment, String> {
        let n = data.time.len();
        let dt = (data.time[n - 1] - data.time[0]) / (n - 1) as f64;
        let per_window = ((horizon / dt).round() as usize).max(4);
        let stride = (per_window / SAMPLES_PER_WINDOW).max(1);
        let cart_fixed = data.x.is_none();
        let mut windows = Vec::new();
        let mut start = FIT_HALF_WIDTH;
        while start + per_window < n {
            let end = start + per_window;
            let (theta, theta_dot_fit, theta_sd, theta_dot_sd) =
                local_fit_sd(&data.time, &data.theta, start, FIT_HALF_WIDTH);
            let (theta_dot, theta_dot_sigma) = match &data.theta_dot {
                Some(w) => (w[start], None),
                None => (theta_dot_fit, Some(theta_dot_sd)),
            };
            let (x, x_dot, x_sigma, x_dot_sigma) = match &data.x {
                None => (0.0, 0.0, None, None),
                Some(xs) => {
                    let (x, v, x_sd, sd) = local_fit_sd(&data.time, xs, start, FIT_HALF_WIDTH);
                    match &data.x_dot {
                        Some(w) => (x, w[start], Some(x_sd), None),
                        None => (x, v, Some(x_sd), Some(sd)),
                    }
                }
            };
            let samples = (start + stride..=end).step_by(stride).collect();
            windows.push(Window {
                start,
                end,
                samples,
                state: State { x, x_dot, theta, theta_dot },
                theta_dot_sigma,
                x_dot_sigma,
                theta_sigma: Some(theta_sd),
                x_sigma,
            });
            start = end;
        }
        if windows.len() < 4 {
            return Err(format!(
                "the record gives only {} prediction windows of {horizon} s; at least 4 are needed (a longer record or a shorter --horizon)",
                windows.len()
            ));
        }
        let theta_scale = std_dev(&data.theta).max(1e-6);
        let x_scale = data.x.as_ref().map_or(1.0, |x| std_dev(x).max(1e-6));
        // Noise of the angle samples around a local quadratic (median over the windows).
        let mut noise: Vec<f64> = windows
            .iter()
            .map(|w| {
                let (_, _, sd) = local_fit(&data.time, &data.theta, w.start, FIT_HALF_WIDTH);
                let n = (2 * FIT_HALF_WIDTH + 1) as f64;
                // Slope sd back to the sample noise: sd_slope = sigma sqrt(12 / (n^3 - n)) / dt.
                sd * dt / (12.0 / (n * n * n - n)).sqrt()
            })
            .filter(|v| v.is_finite())
            .collect();
        noise.sort_by(f64::total_cmp);
        let residual_noise = noise.get(noise.len() / 2).copied().unwrap_or(1e-3) / theta_scale;
        Ok(Experiment { data, cart_fixed, windows, theta_scale, x_scale, tolerance: 1e-9, residual_noise })
    }

    /// Normalised residuals of one window: `(theta_model - theta_meas)/theta_scale` and, with a
    /// moving cart, `(x_model - x_meas)/x_scale` at each residual sample. `None` when the model
    /// cannot be simulated (invalid parameters or a failed step).
    pub fn window_residuals(&self, cfg: &ModelConfig, w: &Window, out: &mut Vec<f64>) -> Option<()> {
        self.refined_state(cfg, w).and_then(|s0| self.simulate(cfg, w, s0, out))
    }

    /// The window's start state refined for this model: its smoothed positions and estimated
    /// velocities (not those taken from measured velocity columns) corrected by one regularised
    /// Gauss-Newton step on the window's residuals, the prior being each local-fit estimate and
    /// its standard deviation. A start state estimated from noisy samples is that uncertain;
    /// treating it as exact puts a noise floor under every model's error and biases the fitted
    /// parameters (errors in variables).
    pub fn refined_state(&self, cfg: &ModelConfig, w: &Window) -> Option<State> {
        let mut s0 = w.state;
        let fixed = self.cart_fixed;
        let free: Vec<(usize, f64)> = [
            (0usize, w.theta_dot_sigma),
            (1, if fixed { None } else { w.x_dot_sigma }),
            (2, w.theta_sigma),
            (3, if fixed { None } else { w.x_sigma }),
        ]
        .into_iter()
        .filter_map(|(i, sd)| sd.filter(|v| v.is_finite() && *v > 0.0).map(|v| (i, v)))
        .collect();
        if free.is_empty() {
            return Some(s0);
        }
        fn get(s: &State, i: usize) -> f64 {
            [s.theta_dot, s.x_dot, s.theta, s.x][i]
        }
        fn set(s: &mut State, i: usize, v: f64) {
            match i {
                0 => s.theta_dot = v,
                1 => s.x_dot = v,
                2 => s.theta = v,
                _ => s.x = v,
            }
        }
        let mut r0 = Vec::new();
        self.simulate(cfg, w, s0, &mut r0)?;
        let mut jac = Vec::with_capacity(free.len());
        for &(i, sd) in &free {
            let mut s = s0;
            set(&mut s, i, get(&s0, i) + sd);
            let mut r = Vec::new();
            self.simulate(cfg, w, s, &mut r)?;
            // Derivative with respect to the state in units of its standard deviation.
            jac.push(r.iter().zip(&r0).map(|(a, b)| a - b).collect::<Vec<f64>>());
        }
        // Residual noise in normalised units: the weight of the prior N(0, 1) on each correction.
        let noise = self.residual_noise;
        let n = free.len();
        let a: Vec<Vec<f64>> = (0..n)
            .map(|p| {
                (0..n)
                    .map(|q| {
                        let jtj: f64 = jac[p].iter().zip(&jac[q]).map(|(x, y)| x * y).sum();
                        jtj + if p == q { PRIOR_WEIGHT * noise * noise } else { 0.0 }
                    })
                    .collect()
            })
            .collect();
        let g: Vec<f64> = (0..n).map(|p| -jac[p].iter().zip(&r0).map(|(x, y)| x * y).sum::<f64>()).collect();
        // MAP step u (in standard deviations): (J'J + noise^2 I) u = -J'r.
        let step = crate::fit::solve(&a, &g)?;
        for (k, &(i, sd)) in free.iter().enumerate() {
            // At most 5 standard deviations from the measured estimate.
            set(&mut s0, i, get(&w.state, i) + step[k].clamp(-5.0, 5.0) * sd);
        }
        Some(s0)
    }

    fn simulate(&self, cfg: &ModelConfig, w: &Window, start: State, out: &mut Vec<f64>) -> Option<()> {
        let d = &self.data;
        let mut params = cfg.plant;
        params.cart_fixed = self.cart_fixed;
        let mut s0 = start;
        s0.theta -= cfg.theta_offset;
        if self.cart_fixed {
            s0.x_dot = 0.0;
        }
        let force_at = |i: usize| d.force.as_ref().map_or(0.0, |f| f[i]);
        cfg.actuator.validate().ok()?;
        let t0 = d.time[w.start];
        let delay = cfg.actuator.delay;
        // Commands set before the window that still act inside it (delay).
        let mut first = w.start;
        while first > 0 && d.time[first] > t0 - delay - 1e-12 {
            first -= 1;
        }
        let mut actuator = Actuator::new(cfg.actuator, d.time[first], force_at(first));
        for i in first + 1..w.start {
            actuator.record(d.time[i], force_at(i));
        }
        let mut plant = Plant::new(params, None, self.tolerance, s0, actuator.applied_force()).ok()?;
        let has_force = d.force.is_some();
        let mut i = w.start;
        for &k in &w.samples {
            if has_force {
                // Zero-order hold of each measured force sample.
                while i < k {
                    actuator.drive(&mut plant, d.time[i], d.time[i + 1] - d.time[i], force_at(i)).ok()?;
                    i += 1;
                }
            } else {
                actuator.drive(&mut plant, d.time[i], d.time[k] - d.time[i], 0.0).ok()?;
                i = k;
            }
            let s = plant.state();
            if !s.theta.is_finite() {
                return None;
            }
            out.push((s.theta + cfg.theta_offset - d.theta[k]) / self.theta_scale);
            if let Some(x) = &d.x {
                out.push((s.x - x[k]) / self.x_scale);
            }
        }
        Some(())
    }

    /// Residuals of the windows `which`, concatenated, with the block length of each window.
    pub fn residuals(&self, cfg: &ModelConfig, which: &[usize]) -> Option<(Vec<f64>, Vec<usize>)> {
        let mut r = Vec::new();
        let mut blocks = Vec::with_capacity(which.len());
        for &wi in which {
            let before = r.len();
            self.window_residuals(cfg, &self.windows[wi], &mut r)?;
            blocks.push(r.len() - before);
        }
        Some((r, blocks))
    }

    /// Mean squared residual of each window in `which`.
    pub fn window_mse(&self, cfg: &ModelConfig, which: &[usize]) -> Option<Vec<f64>> {
        let (r, blocks) = self.residuals(cfg, which)?;
        let mut out = Vec::with_capacity(blocks.len());
        let mut pos = 0;
        for b in blocks {
            out.push(r[pos..pos + b].iter().map(|x| x * x).sum::<f64>() / b.max(1) as f64);
            pos += b;
        }
        Some(out)
    }

    /// Simulated and measured angle over window `wi`, at its residual samples (for plots).
    pub fn window_trace(&self, cfg: &ModelConfig, wi: usize) -> Option<Vec<(f64, f64, f64)>> {
        let w = &self.windows[wi];
        let mut r = Vec::new();
        self.window_residuals(cfg, w, &mut r)?;
        let per = if self.data.x.is_some() { 2 } else { 1 };
        Some(
            w.samples
                .iter()
                .enumerate()
                .map(|(j, &k)| {
                    let measured = self.data.theta[k];
                    (self.data.time[k], measured + r[j * per] * self.theta_scale, measured)
                })
                .collect(),
        )
    }
}
