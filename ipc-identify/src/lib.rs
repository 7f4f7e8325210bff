//! Model discovery from measured data.
//!
//! 1. Cut the record into prediction windows (multiple shooting, [`shooting`]): each window is
//!    simulated from the measured state at its start, over a short horizon.
//! 2. Measure how badly the nominal model predicts; describe it in physical terms ([`describe`]).
//! 3. Fit every applicable effect of the [`model::CATALOGUE`] on the even windows, compare on
//!    the odd (held-out) ones; name the best only when its gain is significant.
//! 4. Greedily try a further effect on top, accepted under the same rule.
//! 5. Report each fitted parameter with a 95 % confidence interval.

pub mod data;
pub mod describe;
pub mod error;
pub mod fit;
pub mod identifiability;
pub mod lack_of_fit;
pub mod lsq;
pub mod model;
pub mod proposals;
pub mod report;
pub mod shooting;
pub mod stats;

pub use data::{parse_csv, Dataset, ReadOptions, Segment};
pub use describe::{long_replay, swing_peaks};
pub use error::{IdentifyError, ReadError, UnknownParameter};
pub use model::{Effect, ModelConfig, Needs, ParamSpec, CATALOGUE};
pub use shooting::Experiment;

use fit::{levenberg_marquardt, FitResult};

/// Options of the identification.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options {
    /// Prediction horizon [s]; `None` chooses 0.3 s near the upright, 1 s hanging down.
    pub horizon: Option<f64>,
    /// Effects accepted at most (the first is the cause).
    pub max_effects: usize,
    /// Smallest held-out RMSE ratio that counts as a gain.
    pub min_gain: f64,
    /// Significance level of the sign test over held-out windows.
    pub alpha: f64,
    /// Threads that simulate prediction windows in parallel; `None`: one per core. The results
    /// do not depend on it.
    pub threads: Option<usize>,
}

/// Default bound of accepted effects: not a modelling cap (the held-out test decides how many
/// the data support), only a bound on the rounds' cost.
pub const MAX_EFFECTS: usize = 8;

impl Default for Options {
    fn default() -> Self {
        Options { horizon: None, max_effects: MAX_EFFECTS, min_gain: 1.1, alpha: 0.01, threads: None }
    }
}

/// One candidate effect tried in one round.
#[derive(Clone, Debug)]
pub struct Candidate {
    pub effect: &'static Effect,
    pub fit: Option<FitResult>,
    /// Held-out RMSE (normalised residuals).
    pub rmse: f64,
    /// Held-out RMSE of the round's base model divided by this candidate's.
    pub gain: f64,
    /// One-sided sign test: probability of at least this many improved held-out windows by chance.
    pub p_value: f64,
    /// Penalised held-out score (lower is better): n ln(mse) + k ln(n), n = held-out windows.
    pub score: f64,
    pub significant: bool,
}

/// An accepted effect.
#[derive(Clone, Debug)]
pub struct Accepted {
    pub effect: &'static Effect,
    pub fit: FitResult,
    pub gain: f64,
}

/// Everything the identification found.
#[derive(Clone, Debug)]
pub struct Identification {
    pub experiment: Experiment,
    pub horizon: f64,
    pub nominal: ModelConfig,
    pub extended: ModelConfig,
    pub train: Vec<usize>,
    pub validation: Vec<usize>,
    pub rmse_nominal: f64,
    pub rmse_extended: f64,
    /// Per channel, in physical units: (theta [rad], x [m]) held-out RMSE.
    pub channel_rmse_nominal: (f64, Option<f64>),
    pub channel_rmse_extended: (f64, Option<f64>),
    pub rounds: Vec<Vec<Candidate>>,
    pub accepted: Vec<Accepted>,
    /// Effects not tried, with the reason.
    pub skipped: Vec<(&'static str, String)>,
    /// The disagreement of the nominal model in physical terms (led by the lack-of-fit
    /// sentence).
    pub statement: String,
    /// What the final model leaves unexplained; `None` when its held-out residual is at the
    /// noise level and free of structure.
    pub unexplained: Option<lack_of_fit::Unexplained>,
    /// Parameter pairs of the final fit the record does not separate.
    pub confounded: Vec<identifiability::Confounded>,
    /// What the residual proposed in each round (before the candidates were fitted).
    pub proposals: Vec<proposals::Proposals>,
}

impl Identification {
    pub fn cause(&self) -> &str {
        self.accepted.first().map_or("none", |a| a.effect.name)
    }
}

fn rmse(exp: &Experiment, cfg: &ModelConfig, which: &[usize]) -> Option<f64> {
    let (r, _) = exp.residuals(cfg, which)?;
    Some((r.iter().map(|x| x * x).sum::<f64>() / r.len().max(1) as f64).sqrt())
}

/// Held-out RMSE per channel in physical units.
pub fn channel_rmse(exp: &Experiment, cfg: &ModelConfig, which: &[usize]) -> Option<(f64, Option<f64>)> {
    let (r, _) = exp.residuals(cfg, which)?;
    let per = if exp.data.x.is_some() { 2 } else { 1 };
    let ch = |c: usize, scale: f64| {
        let v: Vec<f64> = r.iter().skip(c).step_by(per).map(|x| x * scale).collect();
        (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt()
    };
    Some((ch(0, exp.theta_scale), (per == 2).then(|| ch(1, exp.x_scale))))
}

/// P(Bin(n, 1/2) >= k).
fn sign_test(k: usize, n: usize) -> f64 {
    let ln_choose = |n: usize, k: usize| -> f64 { (1..=k).map(|i| ((n - k + i) as f64).ln() - (i as f64).ln()).sum() };
    (k..=n).map(|j| (ln_choose(n, j) - n as f64 * std::f64::consts::LN_2).exp()).sum::<f64>().min(1.0)
}

/// Values tried before the local fit of a one-parameter effect (the cost can have several
/// minima, e.g. a length that is wrong by a whole swing over the horizon).
fn scan_values(spec: &ParamSpec, current: f64) -> Vec<f64> {
    let v: Vec<f64> = match spec.start {
        None => [0.25, 0.35, 0.5, 0.7, 0.85, 1.0, 1.2, 1.4, 2.0, 2.8, 4.0].iter().map(|f| current * f).collect(),
        Some(s) if spec.min >= 0.0 => {
            [0.0, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0].iter().map(|f| s + f * spec.scale).collect()
        }
        Some(s) => [-8.0, -4.0, -2.0, -1.0, 0.0, 1.0, 2.0, 4.0, 8.0].iter().map(|f| s + f * spec.scale).collect(),
    };
    v.into_iter().map(|x| x.clamp(spec.min, spec.max)).collect()
}

fn applicable(effect: &Effect, data: &Dataset) -> Result<(), String> {
    let moving = data.x.as_ref().is_some_and(|x| x.iter().any(|v| (v - x[0]).abs() > 1e-9));
    let forced = data.force.as_ref().is_some_and(|f| f.iter().any(|v| *v != 0.0));
    match effect.needs {
        Needs::Angle => Ok(()),
        Needs::CartMotion if !moving => Err("needs a moving cart (no x column, or x constant)".into()),
        Needs::Force if !moving || !forced => Err("needs a force input F and a moving cart".into()),
        _ => Ok(()),
    }
}

/// Fit `effect` on top of the accepted effects (all refitted jointly).
fn try_effect(
    exp: &Experiment,
    base: &ModelConfig,
    accepted: &[Accepted],
    effect: &'static Effect,
    train: &[usize],
) -> Option<FitResult> {
    let mut specs: Vec<ParamSpec> = accepted.iter().flat_map(|a| a.effect.params.iter().copied()).collect();
    let mut start: Vec<f64> = specs.iter().map(|s| base.get(s.name).unwrap()).collect();
    let mut cfg = *base;
    model::enable_effect(&mut cfg, effect);
    // A parameter shared with an accepted effect (e.g. pendulum_length) is fitted once.
    let own: Vec<ParamSpec> =
        effect.params.iter().copied().filter(|p| !specs.iter().any(|s| s.name == p.name)).collect();
    if own.is_empty() {
        return None;
    }
    let mut own_start: Vec<f64> = own.iter().map(|s| s.start.unwrap_or_else(|| cfg.get(s.name).unwrap())).collect();
    if own.len() == 1 {
        // Coarse scan of the new parameter, the others held, the window start states held at
        // those refined for the base model (cheap: one simulation per window and value).
        let offsets = exp.refined_offsets_of(base, train)?;
        let mut best = (f64::INFINITY, own_start[0]);
        for v in scan_values(&own[0], own_start[0]) {
            let mut c = cfg;
            c.set(own[0].name, v).ok()?;
            if let Some(cost) = exp.cost_at_offsets(&c, train, &offsets) {
                if cost < best.0 {
                    best = (cost, v);
                }
            }
        }
        own_start[0] = best.1;
    }
    specs.extend(own);
    start.extend(own_start);
    levenberg_marquardt(exp, &cfg, &specs, &start, train)
}

/// Run the whole identification.
pub fn identify(data: Dataset, nominal: ModelConfig, opts: &Options) -> Result<Identification, IdentifyError> {
    data.check()?;
    let upright = {
        let mut a: Vec<f64> = data.theta.iter().map(|t| t.rem_euclid(std::f64::consts::TAU)).collect();
        a.sort_by(f64::total_cmp);
        let median = a[a.len() / 2];
        !(std::f64::consts::FRAC_PI_2..3.0 * std::f64::consts::FRAC_PI_2).contains(&median)
    };
    let horizon = opts.horizon.unwrap_or(if upright { 0.3 } else { 1.0 });
    if !(horizon > 0.0) {
        return Err(IdentifyError::Horizon { horizon });
    }
    let mut exp = Experiment::new(data, horizon)?;
    if let Some(n) = opts.threads {
        exp.threads = n.max(1);
    }
    let all: Vec<usize> = (0..exp.windows.len()).collect();
    let train: Vec<usize> = all.iter().copied().filter(|i| i % 2 == 0).collect();
    let validation: Vec<usize> = all.iter().copied().filter(|i| i % 2 == 1).collect();
    let rmse_nominal = rmse(&exp, &nominal, &validation).ok_or(IdentifyError::NominalNotSimulable)?;
    let channel_rmse_nominal = channel_rmse(&exp, &nominal, &validation).unwrap();
    let mut skipped = Vec::new();
    let mut candidates: Vec<&'static Effect> = Vec::new();
    for e in CATALOGUE {
        match applicable(e, &exp.data) {
            Ok(()) => candidates.push(e),
            Err(why) => skipped.push((e.name, why)),
        }
    }
    let mut accepted: Vec<Accepted> = Vec::new();
    let mut current = nominal;
    let mut current_mse = exp.window_mse(&nominal, &validation).unwrap();
    let mut rounds = Vec::new();
    let mut round_proposals = Vec::new();
    let mut unresolved: Vec<identifiability::Confounded> = Vec::new();
    let n_val = validation.len() as f64;
    let score_of = |mse: &[f64], k: usize| {
        let m = mse.iter().sum::<f64>() / mse.len() as f64;
        n_val * m.max(1e-300).ln() + k as f64 * n_val.ln()
    };
    while accepted.len() < opts.max_effects {
        let base_rmse = (current_mse.iter().sum::<f64>() / current_mse.len() as f64).sqrt();
        let base_params: usize = accepted.iter().map(|a| a.effect.params.len()).sum();
        let base_score = score_of(&current_mse, base_params);
        let mut round = Vec::new();
        let open: Vec<&'static Effect> =
            candidates.iter().copied().filter(|e| !accepted.iter().any(|a| a.effect.name == e.name)).collect();
        let (mut tried, proposed) = proposals::candidates_of_round(&exp, &current, &train, &open);
        // After the first round, only what the residual proposes now or what was significant
        // in the round before (every open effect is tried once, in round 1): the later rounds
        // then cost a few fits instead of the whole catalogue's.
        // The others are tried only if these confirm nothing while the residual is still above
        // the noise level.
        let mut rest = Vec::new();
        if let Some(previous) = rounds.last() {
            let previous: &Vec<Candidate> = previous;
            let (first, later): (Vec<&'static Effect>, Vec<&'static Effect>) = tried.into_iter().partition(|e| {
                proposals::parts_of(e).iter().all(|p| proposed.effects.contains(&p.name))
                    || previous.iter().any(|c| c.significant && c.effect.name == e.name)
            });
            tried = first;
            rest = later;
        }
        round_proposals.push(proposed);
        let mut queue = if tried.is_empty() && base_rmse > lack_of_fit::NOISE_LEVEL_LIMIT {
            std::mem::take(&mut rest)
        } else {
            tried
        };
        while !queue.is_empty() {
            for effect in std::mem::take(&mut queue) {
                let fit = try_effect(&exp, &current, &accepted, effect, &train);
                let (rmse_c, gain, p_value, score) =
                    match fit.as_ref().and_then(|f| exp.window_mse(&f.config, &validation)) {
                        Some(mse) => {
                            let r = (mse.iter().sum::<f64>() / mse.len() as f64).sqrt();
                            let better = mse.iter().zip(&current_mse).filter(|(a, b)| a < b).count();
                            let k = base_params + effect.params.len();
                            (r, base_rmse / r, sign_test(better, mse.len()), score_of(&mse, k))
                        }
                        None => (f64::INFINITY, 0.0, 1.0, f64::INFINITY),
                    };
                let mut significant = gain >= opts.min_gain && p_value < opts.alpha && score < base_score;
                // An effect whose parameters the record cannot separate (from each other or from an
                // accepted one) is not confirmed as it is: the pair is reported instead.
                if let Some(f) = fit.as_ref().filter(|_| significant) {
                    let pairs = identifiability::assess(f, &f.config);
                    if !pairs.is_empty() {
                        significant = false;
                        unresolved.extend(pairs);
                    }
                }
                round.push(Candidate { effect, fit, rmse: rmse_c, gain, p_value, score, significant });
            }
            if !round.iter().any(|c| c.significant) && base_rmse > lack_of_fit::NOISE_LEVEL_LIMIT {
                queue = std::mem::take(&mut rest);
            }
        }
        round.sort_by(|a, b| a.score.total_cmp(&b.score));
        let best = round.iter().find(|c| c.significant).cloned();
        rounds.push(round);
        match best {
            Some(c) => {
                let fit = c.fit.unwrap();
                current = fit.config;
                current_mse = exp.window_mse(&current, &validation).unwrap();
                // A joint proposal is accepted as its catalogue effects.
                for effect in proposals::parts_of(c.effect) {
                    accepted.push(Accepted { effect, fit: fit.clone(), gain: c.gain });
                }
            }
            None => break,
        }
    }
    let rmse_extended = rmse(&exp, &current, &validation).unwrap();
    let channel_rmse_extended = channel_rmse(&exp, &current, &validation).unwrap();
    let unexplained = lack_of_fit::assess(&exp, &current, &validation, rmse_extended);
    let mut confounded = accepted.last().map_or_else(Vec::new, |a| identifiability::assess(&a.fit, &current));
    // A richer effect that was tried but not accepted may not be separable from an accepted
    // one (the pendulum's inertia from its length on a fixed pivot): say what it would need.
    for pair in unresolved {
        if !confounded.iter().any(|p| p.parameters == pair.parameters) {
            confounded.push(pair);
        }
    }
    for c in rounds.iter().flatten().filter(|c| !c.significant) {
        let richer = accepted.iter().any(|a| {
            a.effect.name != c.effect.name
                && a.effect.params.iter().all(|p| c.effect.params.iter().any(|q| q.name == p.name))
        });
        if let (true, Some(fit)) = (richer, &c.fit) {
            for pair in identifiability::assess(fit, &fit.config) {
                if !confounded.iter().any(|p| p.parameters == pair.parameters) {
                    confounded.push(pair);
                }
            }
        }
    }
    let statement = {
        let mut s = lack_of_fit::sentence(unexplained.as_ref(), rmse_extended);
        if !confounded.is_empty() {
            s += " ";
            s += &identifiability::sentence(&confounded);
        }
        s + " " + &describe::describe(&exp, &nominal, &current, horizon, channel_rmse_nominal)
    };
    Ok(Identification {
        experiment: exp,
        horizon,
        nominal,
        extended: current,
        train,
        validation,
        rmse_nominal,
        rmse_extended,
        channel_rmse_nominal,
        channel_rmse_extended,
        rounds,
        accepted,
        skipped,
        statement,
        unexplained,
        confounded,
        proposals: round_proposals,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn swing(samples: usize) -> Dataset {
        let time: Vec<f64> = (0..samples).map(|i| i as f64 * 1e-3).collect();
        let theta = time.iter().map(|t| std::f64::consts::PI - 0.3 * (5.0 * t).cos()).collect();
        Dataset { time, theta, ..Default::default() }
    }

    #[test]
    fn data_that_cannot_be_identified_is_refused_with_the_reason() {
        let opts = Options::default();
        let run = |data: Dataset, opts: &Options| identify(data, ModelConfig::nominal(), opts).map(|_| ()).unwrap_err();
        assert_eq!(run(swing(5), &opts), IdentifyError::TooFewSamples { samples: 5 });
        let e = run(swing(2000), &opts);
        assert_eq!(e, IdentifyError::TooFewWindows { windows: 1, horizon: 1.0 });
        assert!(e.to_string().contains("shorter --horizon"), "{e}");
        let negative = Options { horizon: Some(-0.1), ..Options::default() };
        assert_eq!(run(swing(2000), &negative), IdentifyError::Horizon { horizon: -0.1 });
        let ragged = Dataset { theta_dot: Some(vec![0.0; 1999]), ..swing(2000) };
        assert!(matches!(run(ragged, &opts), IdentifyError::SignalLength { signal: "theta_dot", .. }));
    }

    #[test]
    fn windows_stay_inside_their_episode() {
        let mut d = swing(6000);
        d.segments = vec![
            Segment { name: "a".into(), start: 0, end: 2500 },
            Segment { name: "b".into(), start: 2500, end: 6000 },
        ];
        let exp = Experiment::new(d.clone(), 0.5).unwrap();
        let eps = d.episodes();
        assert!(exp.windows.iter().any(|w| w.segment == 1));
        for w in &exp.windows {
            let e = &eps[w.segment];
            assert!(w.start > e.start && w.end < e.end, "{w:?} outside {e:?}");
        }
        d.segments[1].start = 2400;
        assert!(matches!(d.check(), Err(IdentifyError::Segments { .. })));
    }

    #[test]
    fn an_unknown_parameter_is_named_with_the_known_ones() {
        let e = ModelConfig::nominal().set("pendulum_lenght", 0.3).unwrap_err();
        assert_eq!(e.name, "pendulum_lenght");
        assert!(e.to_string().contains("'pendulum_lenght'") && e.to_string().contains("pendulum_length"), "{e}");
    }
}
