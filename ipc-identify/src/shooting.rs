//! Multiple shooting: the record is cut into short windows; each window is simulated from the
//! measured state at its start, so the error measures how well the model predicts over a
//! horizon, and stays meaningful for an unstable pendulum that no model can replay open loop.

use crate::data::Dataset;
use crate::error::IdentifyError;
use crate::lsq::{damped_step, predicted_reduction, Block};
use crate::model::ModelConfig;
use ipc_physics::{Actuator, Method, Plant, State, StepGrid, Steps};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

/// Half-width [s] of the local quadratic fit that estimates the state at a window start, and
/// its largest value in samples.
const FIT_HALF_WIDTH_S: f64 = 0.012;
const MAX_FIT_HALF_WIDTH: usize = 12;
/// Residual samples per window (the rest are skipped to keep the cost down).
const SAMPLES_PER_WINDOW: usize = 100;
/// Weight of the local-fit estimate of a start state against the window's own residuals.
/// Zero: each window's start state is a free nuisance parameter of the fit, determined by the
/// window's own samples, the start sample included (multiple shooting). A local polynomial's
/// width and its standard deviation assume a sampling rate: at 50 Hz a quadratic over +-2
/// samples is biased by the motion far beyond its standard deviation (a swing's third
/// derivative), and a prior or a bound tied to it puts a floor under every model's error (the
/// exact model left 56 noise units on a clean 50 Hz record with the old bound of 5 standard
/// deviations). The local fit remains the starting point and the unit of the offsets.
///
/// What keeps a wrong model honest is the count, not a bound: a window of `n` residuals gives
/// its start state 4 (2 with the cart fixed) of them, and the lack-of-fit level divides the
/// held-out sum of squares by `n - 4` per window ([`Experiment::residual_dof`]), so the exact
/// model leaves 1 in expectation and a misfit that 4 numbers per window cannot absorb (a
/// friction, a wrong length: errors that grow over the horizon) stays in the residual
/// (`tests/lab_rate.rs` shows it on wrong models).
const PRIOR_WEIGHT: f64 = 0.0;
/// Largest refinement of a start-state component, in standard deviations of its local-fit
/// estimate: only a numerical guard against a diverging Gauss-Newton step on an unstable
/// model, far beyond any distance the window's samples allow for a model that predicts them.
pub const MAX_OFFSET: f64 = 1e4;
/// Gauss-Newton iterations of the start-state refinement at most.
const REFINE_ITERATIONS: usize = 20;
/// Least progress, as a share of the window's cost, that keeps the start-state refinement going
/// (made, or predicted by the linearised step).
const REFINE_PROGRESS: f64 = 1e-6;
/// Largest change of a residual [noise units] that the choice of the cheaper Runge-Kutta pair
/// may make ([`Experiment::choose_method`]): a hundredth of the noise changes a lack-of-fit
/// level of 1 by 5e-5.
pub const METHOD_RESIDUAL_LIMIT: f64 = 0.01;
/// Finite-difference step of the start-state derivatives, in standard deviations.
pub const OFFSET_STEP: f64 = 0.1;

/// Fraction of the samples' own noise estimate below which the estimate from the samples less a
/// model's simulation replaces it ([`Experiment::with_model_noise`]). On the same samples the
/// two differ only by the motion that reached the plain fourth differences (0.96 against 0.96 of
/// the true noise, 1.00 against 0.97, on clean lab records at 50 Hz); a tenth lower is that
/// motion, not chance.
pub const MODEL_NOISE_BELOW: f64 = 0.9;

/// The sum of the squares of `v` (a window's cost from its residuals, or its offsets' prior).
pub fn sum_of_squares(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum()
}

/// One prediction window: samples `start..=end` of the data.
#[derive(Clone, Debug, PartialEq)]
pub struct Window {
    pub start: usize,
    pub end: usize,
    /// The episode it lies in (index into [`Dataset::episodes`]).
    pub segment: usize,
    /// The first sample of that episode (commands before it belong to another episode).
    pub episode_start: usize,
    /// Sample indices at which residuals are taken (after the start).
    pub samples: Vec<usize>,
    /// Measured state at the start (smoothed).
    pub state: State,
    /// The start-state components estimated from the samples (and so refined for each model),
    /// with the standard deviation of their estimate: `(component, sd)`, components numbered
    /// 0 = theta_dot, 1 = x_dot, 2 = theta, 3 = x. Velocities taken from measured columns, and
    /// the cart's state when it is fixed, are not free.
    pub free: Vec<(usize, f64)>,
}

impl Window {
    /// The window's start state moved by `offsets` (one per [`Window::free`] component, in
    /// standard deviations of the estimate).
    pub fn offset_state(&self, offsets: &[f64]) -> State {
        let mut s = self.state;
        for (&(i, sd), u) in self.free.iter().zip(offsets) {
            let v = match i {
                0 => &mut s.theta_dot,
                1 => &mut s.x_dot,
                2 => &mut s.theta,
                _ => &mut s.x,
            };
            *v += u * sd;
        }
        s
    }
}

/// The experiment as the model sees it.
#[derive(Clone, Debug)]
pub struct Experiment {
    pub data: Dataset,
    pub cart_fixed: bool,
    pub windows: Vec<Window>,
    /// Normalisation of the residual channels: the measurement noise (standard deviation) of
    /// theta [rad] and x [m], estimated from the data.
    pub theta_scale: f64,
    pub x_scale: f64,
    /// Integrator tolerance used while fitting.
    pub tolerance: f64,
    /// Threads that simulate windows in parallel (windows are independent; the results do not
    /// depend on the number).
    pub threads: usize,
    /// Numbers fitted to held-out windows besides their start states, per episode
    /// `(segment, count)`: an episode's own sensor zeros when it is held out whole
    /// ([`crate::episodes`]). [`Experiment::residual_dof`] counts them.
    pub held_out_nuisance: Vec<(usize, usize)>,
    /// The Runge-Kutta pair the windows are simulated with ([`Experiment::choose_method`]).
    pub method: Method,
}

/// `f` over `items`, in order, on up to `threads` threads.
pub fn par_map<T: Send>(threads: usize, items: &[usize], f: impl Fn(usize) -> T + Sync) -> Vec<T> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let threads = threads.clamp(1, items.len().max(1));
    if threads == 1 {
        return items.iter().map(|&i| f(i)).collect();
    }
    // Items are handed out one at a time rather than in fixed shares: windows differ in cost (an
    // episode's last window is short, a candidate rejects steps in some windows only), and with
    // fixed halves one core waited for the other. The calling thread takes its part too.
    let next = AtomicUsize::new(0);
    let work = || {
        let mut done = Vec::new();
        loop {
            let k = next.fetch_add(1, Ordering::Relaxed);
            let Some(&item) = items.get(k) else { break };
            done.push((k, f(item)));
        }
        done
    };
    let mut done: Vec<(usize, T)> = std::thread::scope(|scope| {
        let handles: Vec<_> = (1..threads).map(|_| scope.spawn(&work)).collect();
        let mut done = work();
        for h in handles {
            done.extend(h.join().expect("a window simulation panicked"));
        }
        done
    });
    done.sort_unstable_by_key(|(k, _)| *k);
    done.into_iter().map(|(_, t)| t).collect()
}

/// The costs `f` of `items` (each with what else it computes), in order, on up to `threads`
/// threads, when their sum stays below `bound`; `None` as soon as it reaches the bound, or when
/// one item fails. Costs are sums of squares (never negative), so once the running sum reaches
/// the bound the remaining items cannot bring it back: they are not computed. A cost that is
/// only compared with the best so far (a rejected trial step, a scanned value worse than the
/// best) then costs the windows up to the bound instead of all of them, and every decision is
/// the same as with the whole sum.
pub fn par_map_below<T: Send>(
    threads: usize,
    items: &[usize],
    bound: f64,
    f: impl Fn(usize) -> Option<(T, f64)> + Sync,
) -> Option<Vec<(T, f64)>> {
    use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
    if !(bound > 0.0) {
        return None;
    }
    let total = AtomicU64::new(0f64.to_bits());
    let stopped = AtomicBool::new(false);
    let add = |cost: f64| {
        let mut now = total.load(Ordering::Relaxed);
        loop {
            let next = (f64::from_bits(now) + cost).to_bits();
            match total.compare_exchange_weak(now, next, Ordering::Relaxed, Ordering::Relaxed) {
                Ok(_) => return f64::from_bits(next),
                Err(seen) => now = seen,
            }
        }
    };
    let results = par_map(threads, items, |i| {
        if stopped.load(Ordering::Relaxed) {
            return None;
        }
        let out = f(i);
        match &out {
            Some((_, cost)) if cost.is_finite() && add(*cost) < bound => {}
            _ => stopped.store(true, Ordering::Relaxed),
        }
        out
    });
    if stopped.load(Ordering::Relaxed) {
        return None;
    }
    results.into_iter().collect()
}

/// Threads to use by default: the machine's available parallelism.
pub fn default_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// A least-squares quadratic through the samples around one sample.
pub(crate) struct LocalFit {
    pub value: f64,
    pub slope: f64,
    /// Second derivative.
    pub curvature: f64,
    pub value_sd: f64,
    pub slope_sd: f64,
}

/// Value and slope at sample `i`, with their standard deviations for samples with white noise
/// of standard deviation `noise`, from a least-squares quadratic through `i-k ..= i+k`.
pub(crate) fn local_fit(t: &[f64], y: &[f64], i: usize, k: usize, noise: f64) -> LocalFit {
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
    let normal = Matrix3::new(s[0], s[1], s[2], s[1], s[2], s[3], s[2], s[3], s[4]);
    let Some(normal) = normal.cholesky() else {
        let inf = f64::INFINITY;
        return LocalFit { value: y[i], slope: 0.0, curvature: 0.0, value_sd: inf, slope_sd: inf };
    };
    let c = normal.solve(&Vector3::from(b));
    // Variances: noise variance times the diagonal of the inverse normal matrix.
    let inverse = normal.inverse();
    let (e0, e1) = (inverse[(0, 0)], inverse[(1, 1)]);
    LocalFit {
        value: c[0],
        slope: c[1],
        curvature: 2.0 * c[2],
        value_sd: noise * e0.max(0.0).sqrt(),
        slope_sd: noise * e1.max(0.0).sqrt(),
    }
}

/// [`local_fit`] over the samples of one episode only.
fn local_fit_in(t: &[f64], y: &[f64], i: usize, k: usize, noise: f64, seg: &crate::data::Segment) -> LocalFit {
    local_fit(&t[seg.start..seg.end], &y[seg.start..seg.end], i - seg.start, k, noise)
}

/// Measurement noise (standard deviation) of the samples `y`: the median over the ranges of
/// the RMS of the fourth differences, / sqrt(70) (a fourth difference of white noise has
/// variance 70 sigma^2; a smooth motion adds h^4 y^(4), negligible down to some 100 Hz, where a
/// local polynomial fit no longer separates motion from noise). Floored for noise-free data at
/// 1e-6 of the signal's variation.
fn noise_level(y: &[f64], ranges: &[(usize, usize)]) -> f64 {
    let per_range = ranges.iter().filter_map(|&(lo, hi)| fourth_difference_noise(&y[lo..=hi]));
    median_of(per_range).unwrap_or(0.0).max(1e-6 * std_dev(y)).max(1e-300)
}

/// The noise of consecutive samples `y` from their fourth differences: RMS / sqrt(70) (see
/// [`noise_level`]); `None` for fewer than 5 samples.
fn fourth_difference_noise(y: &[f64]) -> Option<f64> {
    let d4: Vec<f64> =
        y.windows(5).map(|w| w[4] - 4.0 * w[3] + 6.0 * w[2] - 4.0 * w[1] + w[0]).collect();
    (!d4.is_empty()).then(|| (d4.iter().map(|d| d * d).sum::<f64>() / d4.len() as f64 / 70.0).sqrt())
}

/// The median of the finite values (the upper one of an even count); `None` when there is none.
fn median_of(values: impl Iterator<Item = f64>) -> Option<f64> {
    let mut v: Vec<f64> = values.filter(|v| v.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied()
}

fn std_dev(v: &[f64]) -> f64 {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
}

/// Where the windows of a record lie.
struct Cut {
    /// `(start, end)` sample of each window.
    ranges: Vec<(usize, usize)>,
    /// The episode of each window.
    segment_of: Vec<usize>,
    /// Residual every `stride` samples.
    stride: usize,
    /// Half-width of the local fits [samples].
    half_width: usize,
}

fn cut(data: &Dataset, horizon: f64) -> Cut {
    let n = data.time.len();
    let dt = (data.time[n - 1] - data.time[0]) / (n - 1) as f64;
    let per_window = ((horizon / dt).round() as usize).max(4);
    let stride = (per_window / SAMPLES_PER_WINDOW).max(1);
    // Half-width of the local fits: 12 ms, between 2 and 12 samples (a quadratic over a
    // longer span is biased by the motion's third derivative at low sampling rates).
    let half_width = ((FIT_HALF_WIDTH_S / dt).round() as usize).clamp(2, MAX_FIT_HALF_WIDTH);
    // Windows are cut inside each episode, after the local fit's half-width.
    let mut ranges = Vec::new();
    let mut segment_of = Vec::new();
    for (k, seg) in data.episodes().iter().enumerate() {
        let mut start = seg.start + half_width;
        while start + per_window < seg.end {
            ranges.push((start, start + per_window));
            segment_of.push(k);
            start += per_window;
        }
    }
    Cut { ranges, segment_of, stride, half_width }
}

/// The number of windows [`Experiment::new`] cuts from `data` at `horizon` seconds.
pub fn window_count(data: &Dataset, horizon: f64) -> usize {
    cut(data, horizon).ranges.len()
}

impl Experiment {
    /// Cut `data` into windows of `horizon` seconds.
    pub fn new(data: Dataset, horizon: f64) -> Result<Experiment, IdentifyError> {
        Self::with_scales(data, horizon, None)
    }

    /// [`Experiment::new`] with the channels' noise `(theta, x)` given instead of estimated.
    fn with_scales(data: Dataset, horizon: f64, scales: Option<(f64, f64)>) -> Result<Experiment, IdentifyError> {
        data.check()?;
        if !(horizon > 0.0) {
            return Err(IdentifyError::Horizon { horizon });
        }
        let Cut { ranges, segment_of, stride, half_width } = cut(&data, horizon);
        let cart_fixed = data.x.is_none();
        if ranges.len() < 4 {
            return Err(IdentifyError::TooFewWindows { windows: ranges.len(), horizon });
        }
        // Residuals are measured in units of each channel's measurement noise.
        let (theta_scale, x_scale) = scales.unwrap_or_else(|| {
            (noise_level(&data.theta, &ranges), data.x.as_ref().map_or(1.0, |x| noise_level(x, &ranges)))
        });
        let mut windows = Vec::with_capacity(ranges.len());
        let episodes = data.episodes();
        for (&(start, end), &segment) in ranges.iter().zip(&segment_of) {
            // The local fits see only the window's own episode.
            let seg = &episodes[segment];
            let th = local_fit_in(&data.time, &data.theta, start, half_width, theta_scale, seg);
            let (theta_dot, theta_dot_sigma) = match &data.theta_dot {
                Some(w) => (w[start], None),
                None => (th.slope, Some(th.slope_sd)),
            };
            let (x, x_dot, x_sigma, x_dot_sigma) = match &data.x {
                None => (0.0, 0.0, None, None),
                Some(xs) => {
                    let f = local_fit_in(&data.time, xs, start, half_width, x_scale, seg);
                    match &data.x_dot {
                        Some(w) => (f.value, w[start], Some(f.value_sd), None),
                        None => (f.value, f.slope, Some(f.value_sd), Some(f.slope_sd)),
                    }
                }
            };
            let free = [
                (0usize, theta_dot_sigma),
                (1, if cart_fixed { None } else { x_dot_sigma }),
                (2, Some(th.value_sd)),
                (3, if cart_fixed { None } else { x_sigma }),
            ]
            .into_iter()
            .filter_map(|(i, sd)| sd.filter(|v| v.is_finite() && *v > 0.0).map(|v| (i, v)))
            .collect();
            windows.push(Window {
                start,
                end,
                segment,
                episode_start: seg.start,
                // The start sample itself is a residual: it ties the start state's positions to
                // their measurement.
                samples: (start..=end).step_by(stride).collect(),
                state: State { x, x_dot, theta: th.value, theta_dot },
                free,
            });
        }
        // The integrator's error a thousandth of the measurement noise: far below anything the
        // samples can show, and no tighter (a 50 Hz log with 4096 counts needs no 1e-9).
        let finest = if cart_fixed { theta_scale } else { theta_scale.min(x_scale) };
        let tolerance = (1e-3 * finest).clamp(1e-10, 1e-7);
        Ok(Experiment {
            data,
            cart_fixed,
            windows,
            theta_scale,
            x_scale,
            tolerance,
            threads: default_threads(),
            held_out_nuisance: Vec::new(),
            method: Method::default(),
        })
    }

    /// Each channel's measurement noise from the fourth differences of its samples less the
    /// simulation of `cfg` from each window's measured start, consecutive samples, as
    /// [`noise_level`] takes them from the samples alone: `(theta, x)`. A motion the model
    /// follows (a cart that takes up each held command within a sample) leaves the differences;
    /// `None` when a window cannot be simulated.
    pub fn model_noise(&self, cfg: &ModelConfig) -> Option<(f64, Option<f64>)> {
        let per = if self.data.x.is_some() { 2 } else { 1 };
        let idx: Vec<usize> = (0..self.windows.len()).collect();
        // Per window and channel: the noise of the residuals (in noise units), `None` when too short.
        let per_window: Vec<Option<Vec<Option<f64>>>> = par_map(self.threads, &idx, |k| {
            let w = &self.windows[k];
            let dense = Window { samples: (w.start..=w.end).collect(), ..w.clone() };
            let mut r = Vec::new();
            self.simulate_with(cfg, &dense, w.state, self.method, Steps::Free, &mut r)?;
            Some(
                (0..per)
                    .map(|c| fourth_difference_noise(&r.iter().skip(c).step_by(per).copied().collect::<Vec<f64>>()))
                    .collect(),
            )
        });
        let per_window: Vec<Vec<Option<f64>>> = per_window.into_iter().collect::<Option<_>>()?;
        let median = |c: usize| median_of(per_window.iter().filter_map(|w| w[c]));
        let scales = [self.theta_scale, self.x_scale];
        let theta = median(0)? * scales[0];
        let x = if per == 2 { Some(median(1)? * scales[1]) } else { None };
        Some((theta, x))
    }

    /// The experiment with a channel's noise taken from the samples less `cfg`'s simulation
    /// ([`Experiment::model_noise`]) where that is below [`MODEL_NOISE_BELOW`] of the samples'
    /// own estimate, the windows' start states and the tolerance made again with it; `self` as
    /// it is otherwise. At 50 Hz the fourth differences of a cart whose drive time constant is
    /// below the sampling interval (it follows each held command within a sample) carry the
    /// kinks at every sample: a 1 kg cart under 71.5 N·s/m had its position noise overstated
    /// 2.25 times (1.01 less the true model), and the true model's lack-of-fit level was 0.73.
    pub fn with_model_noise(self, cfg: &ModelConfig, horizon: f64) -> Result<Experiment, IdentifyError> {
        let Some((theta, x)) = self.model_noise(cfg) else { return Ok(self) };
        let lower = |model: f64, own: f64| model.is_finite() && model > 0.0 && model < MODEL_NOISE_BELOW * own;
        let theta_scale = if lower(theta, self.theta_scale) { theta } else { self.theta_scale };
        let x_scale = match x {
            Some(v) if lower(v, self.x_scale) => v,
            _ => self.x_scale,
        };
        if theta_scale == self.theta_scale && x_scale == self.x_scale {
            return Ok(self);
        }
        let (threads, method) = (self.threads, self.method);
        let mut exp = Self::with_scales(self.data, horizon, Some((theta_scale, x_scale)))?;
        (exp.threads, exp.method) = (threads, method);
        Ok(exp)
    }

    /// Normalised residuals of one window: `(theta_model - theta_meas)/theta_scale` and, with a
    /// moving cart, `(x_model - x_meas)/x_scale` at each residual sample, simulated from the
    /// window's start state refined for this model ([`Experiment::refined_offsets`]). `None` when
    /// the model cannot be simulated (invalid parameters or a failed step).
    pub fn window_residuals(&self, cfg: &ModelConfig, w: &Window, out: &mut Vec<f64>) -> Option<()> {
        let u = self.refined_offsets(cfg, w)?;
        self.simulate_offsets(cfg, w, &u, out)
    }

    /// Weight of the prior on the start-state offsets: an offset `u` (in standard deviations)
    /// costs `prior_weight() * u^2` (residuals are in units of the measurement noise, so a
    /// weight of 1 would make the cost a negative log posterior; see [`PRIOR_WEIGHT`]).
    pub fn prior_weight(&self) -> f64 {
        PRIOR_WEIGHT
    }

    /// Residuals of window `w` simulated from its start state moved by `offsets`.
    pub fn simulate_offsets(&self, cfg: &ModelConfig, w: &Window, offsets: &[f64], out: &mut Vec<f64>) -> Option<()> {
        self.simulate_offsets_on(cfg, w, offsets, Steps::Free, out)
    }

    /// [`Experiment::simulate_offsets`] with the internal steps it took: the residuals, and the
    /// grid that the finite differences about them replay ([`Steps::Replay`]).
    pub fn simulate_recorded(&self, cfg: &ModelConfig, w: &Window, offsets: &[f64]) -> Option<(Vec<f64>, StepGrid)> {
        let (mut r, mut grid) = (Vec::new(), StepGrid::default());
        self.simulate_offsets_on(cfg, w, offsets, Steps::Record(&mut grid), &mut r)?;
        Some((r, grid))
    }

    /// [`Experiment::simulate_offsets`] with the integrator's internal steps chosen by `steps`:
    /// recorded for a model whose finite differences follow, or replayed from it by its
    /// perturbed copies (a window without force is one plant step, whose grid this is; with
    /// force every sample ends a step, the grid stays empty and a replay steps freely).
    pub fn simulate_offsets_on(
        &self,
        cfg: &ModelConfig,
        w: &Window,
        offsets: &[f64],
        steps: Steps,
        out: &mut Vec<f64>,
    ) -> Option<()> {
        self.simulate_with(cfg, w, w.offset_state(offsets), self.method, steps, out).map(|_| ())
    }

    /// The window's start state refined for this model (see [`Experiment::refined_offsets`]).
    pub fn refined_state(&self, cfg: &ModelConfig, w: &Window) -> Option<State> {
        Some(w.offset_state(&self.refined_offsets(cfg, w)?))
    }

    /// The offsets of the window's estimated start positions and velocities that minimise its
    /// residuals plus the prior (MAP, the prior being each local-fit estimate with its standard
    /// deviation), by damped Gauss-Newton to convergence, within [`MAX_OFFSET`] standard
    /// deviations. A start state estimated from noisy samples is that uncertain; treating it as
    /// exact puts a noise floor under every model's error and biases the fitted parameters
    /// (errors in variables).
    pub fn refined_offsets(&self, cfg: &ModelConfig, w: &Window) -> Option<Vec<f64>> {
        self.refined_offsets_from(cfg, w, &vec![0.0; w.free.len()])
    }

    /// [`Experiment::refined_offsets`] starting from `start` (e.g. the offsets refined for a
    /// nearby model: fewer iterations to the same optimum).
    pub fn refined_offsets_from(&self, cfg: &ModelConfig, w: &Window, start: &[f64]) -> Option<Vec<f64>> {
        let m = w.free.len();
        let mut u = start.to_vec();
        if m == 0 {
            return Some(u);
        }
        let prior = self.prior_weight();
        let (mut r, mut grid) = self.simulate_recorded(cfg, w, &u)?;
        let mut cost = sum_of_squares(&r);
        let mut lambda = 1e-6;
        for _ in 0..REFINE_ITERATIONS {
            // The window alone as a damped least-squares problem (no common parameters).
            let block = Block {
                ju: self.offset_jacobian(cfg, w, &u, &r, &grid)?,
                jp: DMatrix::zeros(r.len(), 0),
                r: DVector::from_column_slice(&r),
                u: DVector::from_column_slice(&u),
            };
            let mut improved = false;
            for _ in 0..8 {
                let Some((dp, du)) = damped_step(std::slice::from_ref(&block), 0, prior, lambda) else { break };
                // Converged: no step this damped can make progress (see [`predicted_reduction`]).
                if predicted_reduction(std::slice::from_ref(&block), &dp, &du, prior)
                    <= REFINE_PROGRESS * (cost + prior * sum_of_squares(&u))
                {
                    break;
                }
                let trial: Vec<f64> =
                    u.iter().zip(du[0].iter()).map(|(a, d)| (a + d).clamp(-MAX_OFFSET, MAX_OFFSET)).collect();
                if let Some((rt, trial_grid)) = self.simulate_recorded(cfg, w, &trial) {
                    let c = sum_of_squares(&rt) + prior * sum_of_squares(&trial);
                    let before = cost + prior * sum_of_squares(&u);
                    if c < before {
                        improved = (before - c) > REFINE_PROGRESS * before;
                        u = trial;
                        r = rt;
                        grid = trial_grid;
                        cost = sum_of_squares(&r);
                        lambda = (lambda * 0.1).max(1e-9);
                        break;
                    }
                }
                lambda *= 100.0;
            }
            if !improved {
                break;
            }
        }
        Some(u)
    }

    /// Forward-difference derivatives of the window's residuals `r` (at `offsets`) with respect
    /// to each start-state offset: one column per free component, each simulated on `grid`, the
    /// steps of the run that gave `r` ([`Steps::Replay`]).
    pub fn offset_jacobian(
        &self,
        cfg: &ModelConfig,
        w: &Window,
        offsets: &[f64],
        r: &[f64],
        grid: &StepGrid,
    ) -> Option<DMatrix<f64>> {
        let mut jacobian = DMatrix::zeros(r.len(), offsets.len());
        for k in 0..offsets.len() {
            let mut q = offsets.to_vec();
            q[k] += OFFSET_STEP;
            let mut rq = Vec::with_capacity(r.len());
            self.simulate_offsets_on(cfg, w, &q, Steps::Replay(grid), &mut rq)?;
            for (j, (a, b)) in rq.iter().zip(r).enumerate() {
                jacobian[(j, k)] = (a - b) / OFFSET_STEP;
            }
        }
        Some(jacobian)
    }

    /// A window's residuals simulated from `start` with the Runge-Kutta pair `method` and the
    /// internal steps `steps` ([`Experiment::simulate_offsets_on`]): the derivatives it spent.
    fn simulate_with(
        &self,
        cfg: &ModelConfig,
        w: &Window,
        start: State,
        method: Method,
        steps: Steps,
        out: &mut Vec<f64>,
    ) -> Option<u64> {
        let mut derivatives = 0;
        let mut spend = |stats: ipc_physics::plant::StepStats| {
            derivatives += method.derivatives_per_step() * u64::from(stats.internal_steps + stats.rejected_steps)
        };
        let d = &self.data;
        let mut params = cfg.plant;
        params.cart_fixed = self.cart_fixed;
        let mut s0 = start;
        s0.theta -= cfg.theta_offset;
        s0.x -= cfg.x_offset;
        if self.cart_fixed {
            s0.x_dot = 0.0;
        }
        let force_at = |i: usize| d.force.as_ref().map_or(0.0, |f| f[i]);
        cfg.actuator.check().ok()?;
        let t0 = d.time[w.start];
        let (delay, lag) = (cfg.actuator.delay, cfg.actuator.time_constant);
        // Commands set before the window that still act inside it: those of the delay, and with
        // a drive lag those of twelve time constants before (the lag's state at the window's start
        // is what they left, to e^-12; the episode's first samples start it at rest).
        let mut first = w.start;
        while first > w.episode_start && d.time[first] > t0 - delay - 12.0 * lag - 1e-12 {
            first -= 1;
        }
        // With a lag reaching back to the episode's first sample, the drive is taken as idle
        // before it (a lab starts a run with the motor off): the lag starts at rest at zero
        // force. Taken at rest with the first command instead, the first window of each episode
        // of a lagged record was 4 noise units off with the true model.
        let idle_before = lag > 0.0 && first == w.episode_start;
        let initial = if idle_before { 0.0 } else { force_at(first) };
        let mut actuator = Actuator::new(cfg.actuator, d.time[first], initial);
        if lag > 0.0 {
            // The drive alone, sample by sample up to the window's start.
            for i in first + 1..=w.start {
                actuator.warm_up(d.time[i - 1], d.time[i] - d.time[i - 1], force_at(i - 1)).ok()?;
            }
        } else {
            for i in first + 1..w.start {
                actuator.record(d.time[i], force_at(i));
            }
        }
        let mut plant = Plant::new(params, None, self.tolerance, s0, actuator.applied_force()).ok()?;
        plant.set_method(method);
        let mut push = |k: usize, s: State| -> Option<()> {
            if !s.theta.is_finite() {
                return None;
            }
            out.push((s.theta + cfg.theta_offset - d.theta[k]) / self.theta_scale);
            if let Some(x) = &d.x {
                out.push((s.x + cfg.x_offset - x[k]) / self.x_scale);
            }
            Some(())
        };
        if d.force.is_none() {
            // No force: the drive's force is zero throughout (its static map gives 0 for a
            // command of 0, and its lag starts at 0), so the window is one step of the plant with
            // the samples read from the integrator's continuous solution: steps as long as the
            // tolerance allows rather than one ending at each sample (the real free swing,
            // sampled every 10 ms: steps of 26 ms, 0.38 of the derivatives). The finite
            // differences replay the model's steps (`steps`): with free steps a hidden dry pivot
            // friction of 0.01 N m was fitted 4 % low, 12 half-widths off.
            let plant_start = plant.state();
            let at: Vec<f64> = w.samples.iter().filter(|&&k| k > w.start).map(|&k| d.time[k] - t0).collect();
            let mut states = Vec::with_capacity(at.len());
            if let Some(&h) = at.last() {
                spend(plant.step_sampled(0.0, h, &at, steps, &mut states).ok()?);
            }
            let mut states = states.into_iter();
            for &k in &w.samples {
                push(k, if k > w.start { states.next()? } else { plant_start })?;
            }
            return Some(derivatives);
        }
        let mut i = w.start;
        for &k in &w.samples {
            // Zero-order hold of each measured force sample.
            while i < k {
                spend(actuator.drive_or_discard(&mut plant, d.time[i], d.time[i + 1] - d.time[i], force_at(i)).ok()?);
                i += 1;
            }
            push(k, plant.state())?;
        }
        Some(derivatives)
    }

    /// Step with the Runge-Kutta pair that spends fewer derivatives on this record with the
    /// model `cfg`, where it changes nothing the residuals can show. Both pairs control the same
    /// tolerance ([`Method`]), but a tolerance bounds each step's local error, not the window's
    /// global one, so the choice is checked on the residuals themselves: up to 8 windows spread
    /// over the record are simulated with each pair, and Bogacki-Shampine is taken only if it
    /// needs less than 0.8 of Dormand-Prince's derivatives (a margin for candidate models
    /// stiffer than `cfg`) and moves no residual by more than [`METHOD_RESIDUAL_LIMIT`] noise
    /// units. A 1 kHz record, whose samples end every step, takes it (half the derivatives); a
    /// 50 Hz record, whose 20 ms steps it would cut into several, does not (three times as many).
    pub fn choose_method(&mut self, cfg: &ModelConfig) -> Method {
        let n = self.windows.len();
        let probe: Vec<usize> = (0..n.min(8)).map(|k| k * n / n.min(8)).collect();
        let run = |method: Method| -> Option<(u64, Vec<f64>)> {
            let mut residuals = Vec::new();
            let mut spent = 0;
            for &wi in &probe {
                let w = &self.windows[wi];
                spent += self.simulate_with(cfg, w, w.state, method, Steps::Free, &mut residuals)?;
            }
            Some((spent, residuals))
        };
        self.method = match (run(Method::DormandPrince54), run(Method::BogackiShampine32)) {
            (Some((dp, r_dp)), Some((bs, r_bs)))
                if (bs as f64) < 0.8 * dp as f64
                    && r_dp.iter().zip(&r_bs).all(|(a, b)| (a - b).abs() <= METHOD_RESIDUAL_LIMIT) =>
            {
                Method::BogackiShampine32
            }
            _ => Method::DormandPrince54,
        };
        self.method
    }

    /// Degrees of freedom of the residuals of the windows `which`: residuals less the start-state
    /// components each window fits (see [`PRIOR_WEIGHT`]), less the episode zeros fitted to
    /// held-out windows of an episode among them ([`Experiment::held_out_nuisance`]).
    pub fn residual_dof(&self, which: &[usize]) -> usize {
        let per = if self.data.x.is_some() { 2 } else { 1 };
        let residuals: usize = which
            .iter()
            .map(|&wi| (self.windows[wi].samples.len() * per).saturating_sub(self.windows[wi].free.len()))
            .sum();
        let spent: usize = self
            .held_out_nuisance
            .iter()
            .filter(|(segment, _)| which.iter().any(|&wi| self.windows[wi].segment == *segment))
            .map(|(_, count)| count)
            .sum();
        residuals.saturating_sub(spent)
    }

    /// Residuals of the windows `which`, concatenated, with the block length of each window.
    pub fn residuals(&self, cfg: &ModelConfig, which: &[usize]) -> Option<(Vec<f64>, Vec<usize>)> {
        let per: Vec<Option<Vec<f64>>> = par_map(self.threads, which, |wi| {
            let mut r = Vec::new();
            self.window_residuals(cfg, &self.windows[wi], &mut r).map(|_| r)
        });
        let mut r = Vec::new();
        let mut blocks = Vec::with_capacity(which.len());
        for block in per {
            let block = block?;
            blocks.push(block.len());
            r.extend(block);
        }
        Some((r, blocks))
    }

    /// The refined start-state offsets of the windows `which` (see [`Experiment::refined_offsets`]).
    pub fn refined_offsets_of(&self, cfg: &ModelConfig, which: &[usize]) -> Option<Vec<Vec<f64>>> {
        par_map(self.threads, which, |wi| self.refined_offsets(cfg, &self.windows[wi])).into_iter().collect()
    }

    /// Residuals of the windows `which` (one vector each) with their start states refined from
    /// `start` (one offset vector per window), and the refined offsets.
    pub fn residuals_from(
        &self,
        cfg: &ModelConfig,
        which: &[usize],
        start: &[Vec<f64>],
    ) -> Option<(Vec<Vec<f64>>, Vec<Vec<f64>>)> {
        let idx: Vec<usize> = (0..which.len()).collect();
        par_map(self.threads, &idx, |k| {
            let w = &self.windows[which[k]];
            let u = self.refined_offsets_from(cfg, w, &start[k])?;
            let mut r = Vec::new();
            self.simulate_offsets(cfg, w, &u, &mut r)?;
            Some((r, u))
        })
        .into_iter()
        .collect::<Option<Vec<_>>>()
        .map(|v| v.into_iter().unzip())
    }

    /// Sum of squared residuals of the windows `which` simulated from given start-state offsets
    /// (one vector per window), plus their prior: a cheap cost for comparing parameter values
    /// near a model whose offsets were refined.
    pub fn cost_at_offsets(&self, cfg: &ModelConfig, which: &[usize], offsets: &[Vec<f64>]) -> Option<f64> {
        let idx: Vec<usize> = (0..which.len()).collect();
        let prior = self.prior_weight();
        par_map(self.threads, &idx, |k| {
            let mut r = Vec::new();
            self.simulate_offsets(cfg, &self.windows[which[k]], &offsets[k], &mut r)?;
            Some(sum_of_squares(&r) + prior * sum_of_squares(&offsets[k]))
        })
        .into_iter()
        .sum()
    }

    /// [`Experiment::cost_at_offsets`] when it is below `bound`, else `None` (also when a window
    /// cannot be simulated); the windows beyond the bound are not simulated ([`par_map_below`]).
    pub fn cost_at_offsets_below(&self, cfg: &ModelConfig, which: &[usize], offsets: &[Vec<f64>], bound: f64) -> Option<f64> {
        let idx: Vec<usize> = (0..which.len()).collect();
        let prior = self.prior_weight();
        let costs = par_map_below(self.threads, &idx, bound, |k| {
            let mut r = Vec::new();
            self.simulate_offsets(cfg, &self.windows[which[k]], &offsets[k], &mut r)?;
            Some(((), sum_of_squares(&r) + prior * sum_of_squares(&offsets[k])))
        })?;
        Some(costs.iter().map(|(_, c)| c).sum())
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

#[cfg(test)]
mod tests {
    use super::par_map_below;

    #[test]
    fn a_bounded_sum_is_whole_below_its_bound_and_stops_at_it() {
        let items: Vec<usize> = (0..40).collect();
        for threads in [1, 2, 3] {
            let evaluated = std::sync::atomic::AtomicUsize::new(0);
            let f = |i: usize| {
                evaluated.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                Some((i, i as f64))
            };
            // The sum 0 + 1 + ... + 39 = 780.
            let all = par_map_below(threads, &items, 781.0, f).expect("below the bound");
            assert_eq!(all.iter().map(|(i, _)| *i).collect::<Vec<_>>(), items, "in order");
            evaluated.store(0, std::sync::atomic::Ordering::Relaxed);
            assert!(par_map_below(threads, &items, 780.0, f).is_none(), "reaching the bound is not below it");
            evaluated.store(0, std::sync::atomic::Ordering::Relaxed);
            // A bound the first items pass: the rest of each thread's chunk is skipped.
            assert!(par_map_below(threads, &items, 10.0, f).is_none());
            let done = evaluated.load(std::sync::atomic::Ordering::Relaxed);
            assert!(done < 40, "{threads} threads evaluated {done} of 40 past the bound");
            // A failed item fails the whole, whatever the bound.
            let failing = |i: usize| (i != 7).then_some(((), 0.0));
            assert!(par_map_below(threads, &items, f64::INFINITY, failing).is_none());
        }
    }
}
