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

/// One prediction window: samples `start..=end` of the data.
#[derive(Clone, Debug, PartialEq)]
pub struct Window {
    pub start: usize,
    pub end: usize,
    /// Sample indices at which residuals are taken (after the start).
    pub samples: Vec<usize>,
    /// Measured state at the start (smoothed).
    pub state: State,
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
}

/// Value and slope at sample `i` of a least-squares quadratic through `i-k ..= i+k`.
fn local_fit(t: &[f64], y: &[f64], i: usize, k: usize) -> (f64, f64) {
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
    let a = [[s[0], s[1], s[2]], [s[1], s[2], s[3]], [s[2], s[3], s[4]]];
    let c = crate::fit::solve(&a.iter().map(|r| r.to_vec()).collect::<Vec<_>>(), &b).unwrap_or(vec![y[i], 0.0, 0.0]);
    (c[0], c[1])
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
            let (theta, theta_dot_fit) = local_fit(&data.time, &data.theta, start, FIT_HALF_WIDTH);
            let theta_dot = data.theta_dot.as_ref().map_or(theta_dot_fit, |w| w[start]);
            let (x, x_dot) = match &data.x {
                None => (0.0, 0.0),
                Some(xs) => {
                    let (x, v) = local_fit(&data.time, xs, start, FIT_HALF_WIDTH);
                    (x, data.x_dot.as_ref().map_or(v, |w| w[start]))
                }
            };
            let samples = (start + stride..=end).step_by(stride).collect();
            windows.push(Window { start, end, samples, state: State { x, x_dot, theta, theta_dot } });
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
        Ok(Experiment { data, cart_fixed, windows, theta_scale, x_scale, tolerance: 1e-9 })
    }

    /// Normalised residuals of one window: `(theta_model - theta_meas)/theta_scale` and, with a
    /// moving cart, `(x_model - x_meas)/x_scale` at each residual sample. `None` when the model
    /// cannot be simulated (invalid parameters or a failed step).
    pub fn window_residuals(&self, cfg: &ModelConfig, w: &Window, out: &mut Vec<f64>) -> Option<()> {
        let d = &self.data;
        let mut params = cfg.plant;
        params.cart_fixed = self.cart_fixed;
        let mut s0 = w.state;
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
