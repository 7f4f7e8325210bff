//! Why the search stopped adding effects, as data: each reason with its numbers, a stable
//! `kind` for result.json and tests, and the sentence a person reads ([`std::fmt::Display`]).

use crate::SCREEN_DECREASE;
use std::fmt;

/// The best candidate of the last round, as the held-out test saw it.
#[derive(Clone, Debug, PartialEq)]
pub struct Best {
    /// The candidate's name ([`crate::EffectSet`]'s: a joint one's parts joined by '+').
    pub effect: String,
    /// Geometric mean over the held-out windows of the base-to-candidate RMSE ratio.
    pub gain: f64,
    pub p_value: f64,
    /// Held-out windows it predicts better, of `windows`.
    pub better: usize,
    pub windows: usize,
}

/// Why no (further) effect was accepted.
#[derive(Clone, Debug, PartialEq)]
pub enum StopReason {
    /// Every applicable catalogue effect is in the model.
    AllAccepted,
    /// The base model fails to simulate on the training windows.
    BaseNotSimulable,
    /// `--max-effects` reached.
    MaxEffects { max: usize },
    /// No candidate could be fitted and simulated.
    NoneFitted,
    /// Every candidate was screened out: none lowered the training error by [`SCREEN_DECREASE`];
    /// `largest` is the largest decrease any reached (a fraction).
    AllScreened { largest: f64, min_gain: f64 },
    /// The best held-out gain is below `min_gain`.
    GainTooSmall { best: Best, min_gain: f64 },
    /// The best gain is large enough but not significant at `alpha` (the option's `option_alpha`
    /// divided by the candidates that reach the gain); `data_factor`: how many times as many
    /// held-out windows with the same improvement would make it significant (`None`: it does not
    /// improve the held-out error).
    NotSignificant { best: Best, alpha: f64, option_alpha: f64, data_factor: Option<f64> },
    /// Significant, but the record does not separate its parameters.
    Confounded { best: Best },
    /// Significant, but its extra parameters cost more in the penalised score than they gain.
    ScoreNotLowered { best: Best },
}

impl StopReason {
    /// A stable machine-readable name (result.json's `stop.kind`).
    pub fn kind(&self) -> &'static str {
        match self {
            StopReason::AllAccepted => "all_accepted",
            StopReason::BaseNotSimulable => "base_not_simulable",
            StopReason::MaxEffects { .. } => "max_effects",
            StopReason::NoneFitted => "none_fitted",
            StopReason::AllScreened { .. } => "all_screened",
            StopReason::GainTooSmall { .. } => "gain_too_small",
            StopReason::NotSignificant { .. } => "not_significant",
            StopReason::Confounded { .. } => "confounded",
            StopReason::ScoreNotLowered { .. } => "score_not_lowered",
        }
    }

    /// The last round's best candidate, where the reason is about one.
    pub fn best(&self) -> Option<&Best> {
        match self {
            StopReason::GainTooSmall { best, .. }
            | StopReason::NotSignificant { best, .. }
            | StopReason::Confounded { best }
            | StopReason::ScoreNotLowered { best } => Some(best),
            _ => None,
        }
    }
}

/// The stop with its context: how many effects were accepted before it, and how many of the
/// last round's candidates were screened out unfitted.
#[derive(Clone, Debug, PartialEq)]
pub struct Stop {
    pub reason: StopReason,
    pub accepted: usize,
    pub screened: usize,
}

impl Stop {
    /// result.json's machine-readable form: `kind`, the numbers, and the sentence.
    pub fn json(&self) -> serde_json::Value {
        let mut v = serde_json::json!({ "kind": self.reason.kind(), "accepted_before": self.accepted,
                                        "screened": self.screened, "text": self.to_string() });
        let o = v.as_object_mut().unwrap();
        if let Some(b) = self.reason.best() {
            o.insert(
                "best".into(),
                serde_json::json!({ "effect": b.effect, "gain": b.gain, "p_value": b.p_value,
                                    "windows_better": b.better, "held_out_windows": b.windows }),
            );
        }
        match &self.reason {
            StopReason::MaxEffects { max } => {
                o.insert("max_effects".into(), (*max).into());
            }
            StopReason::AllScreened { largest, .. } => {
                o.insert("largest_decrease".into(), (*largest).into());
            }
            StopReason::NotSignificant { alpha, data_factor, .. } => {
                o.insert("alpha".into(), (*alpha).into());
                o.insert("data_factor".into(), serde_json::json!(data_factor));
            }
            _ => {}
        }
        v
    }
}

impl fmt::Display for Stop {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let what = if self.accepted == 0 { "no effect is named" } else { "no further effect is accepted" };
        let what = if self.screened > 0 {
            format!(
                "{what} ({} candidates were not fitted: none of them lowers the training error by {:.0} % at any \
                 scanned value)",
                self.screened,
                100.0 * SCREEN_DECREASE
            )
        } else {
            what.to_string()
        };
        let on = |b: &Best| {
            format!(
                "on the held-out windows (the geometric mean of the RMSE ratios; better in {} of {} windows)",
                b.better, b.windows
            )
        };
        match &self.reason {
            StopReason::AllAccepted => write!(f, "every applicable catalogue effect is accepted"),
            StopReason::BaseNotSimulable => write!(f, "the base model cannot be simulated on the training windows"),
            StopReason::MaxEffects { max } => {
                write!(f, "stopped at --max-effects {max}: the search accepts at most that many effects")
            }
            StopReason::NoneFitted => {
                let what = if self.accepted == 0 { "no effect is named" } else { "no further effect is accepted" };
                write!(f, "{what}: no candidate could be fitted and simulated")
            }
            StopReason::AllScreened { largest, min_gain } => {
                let what = if self.accepted == 0 { "no effect is named" } else { "no further effect is accepted" };
                write!(
                    f,
                    "{what}: none of the {} candidates lowers the training error by {:.0} % at any scanned value (the \
                     most: {:.2} %), far below the {min_gain}x a named effect must predict better",
                    self.screened,
                    100.0 * SCREEN_DECREASE,
                    100.0 * largest
                )
            }
            StopReason::GainTooSmall { best, min_gain } => write!(
                f,
                "{what}: the best candidate, {}, improves the held-out error only {:.3}x {} (at least {min_gain} counts, \
                 `--min-gain`); more data would not raise a gain that small",
                best.effect,
                best.gain,
                on(best)
            ),
            StopReason::NotSignificant { best, alpha, option_alpha, data_factor } => {
                let more = match data_factor {
                    Some(k) => format!(
                        "about {k:.1} times as many held-out windows with the same improvement would make it significant"
                    ),
                    None => "it does not improve the held-out error".into(),
                };
                write!(
                    f,
                    "{what}: the best candidate, {}, gains {:.2}x {} but p = {:.2e} is not below {alpha:.1e} \
                     ({option_alpha} divided by the {:.0} candidates that reach the gain threshold on the held-out \
                     data): {more}",
                    best.effect,
                    best.gain,
                    on(best),
                    best.p_value,
                    option_alpha / alpha
                )
            }
            StopReason::Confounded { best } => write!(
                f,
                "{what}: the best candidate, {}, gains {:.2}x {} (p = {:.2e}) but this record does not separate its \
                 parameters (see the identifiability statement)",
                best.effect,
                best.gain,
                on(best),
                best.p_value
            ),
            StopReason::ScoreNotLowered { best } => write!(
                f,
                "{what}: the best candidate, {}, gains {:.2}x {} (p = {:.2e}) but does not lower the penalised held-out \
                 score (its extra parameters cost more than they gain)",
                best.effect,
                best.gain,
                on(best),
                best.p_value
            ),
        }
    }
}
