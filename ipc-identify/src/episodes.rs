//! Sensor zeros that differ from episode to episode (issue 20, item 5). A lab that re-zeroes
//! its encoders at every power-up logs each episode with its own angle zero (and cart zero): one
//! shared `theta_sensor_offset` cannot explain that, and the physics must not bend to absorb it.
//!
//! The offsets are nuisance parameters of their episode, like the windows' start states are of
//! their window: each episode's zero is fitted to that episode's own windows with the shared
//! physics held (Levenberg-Marquardt on the one or two offsets, the windows' start states
//! eliminated as in [`crate::fit`]). Training episodes use their training windows; an episode
//! held out whole has none, so its zero is fitted to its own held-out windows, and the
//! lack-of-fit level then counts those numbers as degrees of freedom spent
//! ([`Experiment::residual_dof`]), as it counts the start states.
//!
//! The cart's zero is fitted only where the model depends on the cart's position (rail friction
//! along the rail, a spring, [`crate::model::depends_on_cart_position`]): elsewhere each window's
//! free start position absorbs it exactly and the record holds no information on it.
//!
//! Once accepted, the offsets are applied to the record itself ([`corrected`]): each episode's
//! samples are shifted to the shared zero, and the later rounds fit physics on the corrected
//! record with the ordinary machinery.

use crate::fit::levenberg_marquardt;
use crate::model::{depends_on_cart_position, Effect, ModelConfig, Needs, ParamSpec, X_SENSOR_OFFSET};
use crate::shooting::Experiment;

/// The per-episode zeros as a candidate of the search. Its numbers are not FMU parameters (an
/// FMU run of one episode takes that episode's zero as `theta_sensor_offset`), so it has no
/// catalogue parameters; [`crate::Identification::episode_offsets`] holds them.
pub static EFFECT: Effect = Effect {
    name: "episode_sensor_offsets",
    description: "the sensors' zero differs from episode to episode (encoders re-zeroed at each start): an angle \
                  zero per episode, and a cart zero where the model depends on the cart's position",
    params: &[],
    needs: Needs::Angle,
};

/// One episode's fitted zeros.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeOffset {
    /// Index into the record's episodes ([`crate::Dataset::episodes`]).
    pub segment: usize,
    /// The episode's name (its file, or "record").
    pub name: String,
    /// The angle sensor's zero in this episode [rad] (measured = true + offset), with its 95 %
    /// interval.
    pub theta: f64,
    pub theta_ci95: (f64, f64),
    /// The cart sensor's zero [m] with its interval, where the model can tell it.
    pub x: Option<(f64, (f64, f64))>,
    /// Windows it was fitted to.
    pub windows: usize,
    /// Fitted to the episode's held-out windows (the episode is held out whole).
    pub from_held_out: bool,
}

/// Range of a fitted angle zero [rad]: a quarter turn either way (a lab's re-zeroing moves the
/// zero by counts, not turns; a fit that runs past this has found no zero).
const MAX_THETA_OFFSET: f64 = 0.8;
/// Range of a fitted cart zero [m].
const MAX_X_OFFSET: f64 = 1.0;

fn specs(cfg: &ModelConfig, with_x: bool) -> Vec<ParamSpec> {
    let mut s = vec![ParamSpec {
        name: "theta_sensor_offset",
        start: None,
        scale: 0.01,
        min: cfg.theta_offset - MAX_THETA_OFFSET,
        max: cfg.theta_offset + MAX_THETA_OFFSET,
    }];
    if with_x {
        s.push(ParamSpec {
            name: X_SENSOR_OFFSET,
            start: None,
            scale: 0.01,
            min: cfg.x_offset - MAX_X_OFFSET,
            max: cfg.x_offset + MAX_X_OFFSET,
        });
    }
    s
}

/// Whether per-episode zeros can be fitted at all: at least two episodes hold windows.
pub fn applicable(exp: &Experiment) -> bool {
    let mut used: Vec<usize> = exp.windows.iter().map(|w| w.segment).collect();
    used.dedup();
    used.len() >= 2
}

/// Each episode's zeros for the model `cfg`, fitted to its windows among `train` (or, for an
/// episode with none there, among `validation`), and the training cost after the fit (summed
/// over the training episodes). An episode with fewer than two windows keeps the shared zero.
/// `None` when a fit fails to simulate.
pub fn fit(exp: &Experiment, cfg: &ModelConfig, train: &[usize], validation: &[usize]) -> Option<(Vec<EpisodeOffset>, f64)> {
    let with_x = exp.data.x.is_some() && !exp.cart_fixed && depends_on_cart_position(cfg);
    let specs = specs(cfg, with_x);
    let start: Vec<f64> = specs.iter().map(|s| cfg.get(s.name).unwrap()).collect();
    let episodes = exp.data.episodes();
    let mut out = Vec::new();
    let mut train_cost = 0.0;
    for (segment, episode) in episodes.iter().enumerate() {
        let of = |which: &[usize]| -> Vec<usize> {
            which.iter().copied().filter(|&w| exp.windows[w].segment == segment).collect()
        };
        let (mine, from_held_out) = match of(train) {
            t if !t.is_empty() => (t, false),
            _ => (of(validation), true),
        };
        if mine.len() < 2 {
            continue;
        }
        let f = levenberg_marquardt(exp, cfg, &specs, &start, &mine)?;
        if !from_held_out {
            train_cost += f.cost;
        }
        out.push(EpisodeOffset {
            segment,
            name: episode.name.clone(),
            theta: f.values[0],
            theta_ci95: f.ci95[0],
            x: with_x.then(|| (f.values[1], f.ci95[1])),
            windows: mine.len(),
            from_held_out,
        });
    }
    Some((out, train_cost))
}

/// `exp` with each episode's samples moved to the shared zeros of `cfg`: the angle (and cart
/// position) of episode `e` less `offset_e - shared`. The windows' start-state estimates are
/// linear in the samples and move with them; the noise scales do not change. Offsets fitted to
/// held-out windows are recorded as degrees of freedom spent there.
pub fn corrected(exp: &Experiment, cfg: &ModelConfig, offsets: &[EpisodeOffset]) -> Experiment {
    let mut out = exp.clone();
    let episodes = exp.data.episodes();
    for o in offsets {
        let e = &episodes[o.segment];
        let dtheta = o.theta - cfg.theta_offset;
        for v in &mut out.data.theta[e.start..e.end] {
            *v -= dtheta;
        }
        let dx = o.x.map_or(0.0, |(x, _)| x - cfg.x_offset);
        if let Some(xs) = out.data.x.as_mut() {
            for v in &mut xs[e.start..e.end] {
                *v -= dx;
            }
        }
        for w in out.windows.iter_mut().filter(|w| w.segment == o.segment) {
            w.state.theta -= dtheta;
            w.state.x -= dx;
        }
        if o.from_held_out {
            out.held_out_nuisance.push((o.segment, 1 + usize::from(o.x.is_some())));
        }
    }
    out
}

/// One sentence on the fitted zeros, for the statement.
pub fn sentence(offsets: &[EpisodeOffset]) -> String {
    let thetas: Vec<f64> = offsets.iter().map(|o| o.theta).collect();
    let (lo, hi) = thetas.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(*v), b.max(*v)));
    let xs: Vec<f64> = offsets.iter().filter_map(|o| o.x.map(|x| x.0)).collect();
    let cart = if xs.is_empty() {
        String::new()
    } else {
        let (a, b) = xs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(*v), b.max(*v)));
        format!(", and the cart's from {:.2} mm to {:.2} mm", 1e3 * a, 1e3 * b)
    };
    format!(
        "The sensors' zero differs from episode to episode (re-zeroed at each start?): over {} episodes the angle's \
         zero lies between {:.4} and {:.4} rad ({:.2} to {:.2} degrees){cart}; each episode's zero is fitted as its \
         own nuisance parameter (listed per episode), the physics stays shared.",
        offsets.len(),
        lo,
        hi,
        lo.to_degrees(),
        hi.to_degrees()
    )
}
