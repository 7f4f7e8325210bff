//! The arguments of `ipc identify`.

use ipc_identify::checks::Check;
use ipc_identify::data::{EPISODE, SIGNALS};
use ipc_identify::Options;
use std::path::PathBuf;

const EXAMPLES: &str = "\
SIGNAL is one of time, theta, x, F, x_dot, theta_dot (and episode for --column: a column that
labels each row's episode); --column SIGNAL=- leaves a signal out. theta must be from the upright
(use --theta-offset 3.14159 for a log whose zero hangs down). Several files, folders or glob
patterns are episodes of one rig. FILE of --params: TOML (name = value, or a [plant] table),
start_values.json or parameters.ssv as ipc identify writes them, e.g.  pendulum_length = 0.3

Examples:
  ipc identify swing.csv --out id/ --column theta=angle --theta-offset 3.14159
  ipc identify run.csv --out id/ --scale x=0.001 --params rig.toml --max-effects 3
  ipc identify cartpole/episodes/ --out id/ --column theta=angle --column x=position \\
      --column F=Q --scale F=6.21 --theta-sign -1";

#[derive(clap::Args)]
#[command(after_help = EXAMPLES)]
pub struct Args {
    /// The measured records (CSV with a header line): files, folders (their *.csv files) or
    /// glob patterns; each file is an episode of the same rig (parameters shared, its own windows)
    #[arg(value_name = "DATA.csv", required = true, num_args = 1..)]
    pub(super) data: Vec<PathBuf>,
    /// Output folder: result.json, parameters.ssv, start_values.json, report.html
    #[arg(long, value_name = "DIR")]
    pub(super) out: PathBuf,
    /// The lab's column name of a signal
    #[arg(long = "column", value_name = "SIGNAL=NAME", value_parser = column)]
    pub(super) columns: Vec<(String, String)>,
    /// Factor that takes a signal to SI units (e.g. x=0.001 for mm)
    #[arg(long = "scale", value_name = "SIGNAL=FACTOR", value_parser = scale)]
    pub(super) scales: Vec<(String, f64)>,
    /// Added to the measured angle (after --theta-sign) to get theta from the upright [rad]
    #[arg(long, value_name = "RAD", default_value_t = 0.0, allow_negative_numbers = true)]
    pub(super) theta_offset: f64,
    /// -1 when the lab's angle grows the other way round
    #[arg(long, value_name = "1|-1", default_value_t = 1.0, allow_negative_numbers = true, value_parser = sign)]
    pub(super) theta_sign: f64,
    /// Nominal plant parameters as plant-FMU variable names: TOML (top level or a [plant] table),
    /// JSON (start_values.json, result.json) or SSV (parameters.ssv), as ipc identify writes them
    #[arg(long, value_name = "FILE")]
    pub(super) params: Option<PathBuf>,
    /// Prediction horizon [s] (default: 0.3 s near the upright, 1 s hanging down)
    #[arg(long, value_name = "S")]
    pub(super) horizon: Option<f64>,
    /// Effects accepted at most (the first is the cause)
    #[arg(long, value_name = "N", default_value_t = Options::default().max_effects)]
    pub(super) max_effects: usize,
    /// Held-out gain an effect needs to be named (the ratio of held-out prediction errors, nominal
    /// over extended; at least 1). The default asks for 10 % better predictions; a lower value names
    /// smaller effects that are significant on a long record, with the false-discovery calibration
    /// measured only at the default
    #[arg(long, value_name = "G", default_value_t = Options::default().min_gain, value_parser = min_gain)]
    pub(super) min_gain: f64,
    /// Threads that simulate prediction windows (default: one per core; results do not depend on it)
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..))]
    pub(super) threads: Option<u32>,
    /// The plant FMU to re-simulate the held-out windows with [default: IPC_Plant.fmu of the FMU folder of
    /// `ipc --help`, if present]
    #[arg(long, value_name = "IPC_Plant.fmu")]
    pub(super) fmu: Option<PathBuf>,
    /// Skip one of the input checks run before fitting, when it is wrong for this rig (repeatable):
    /// constant (a signal that never changes), interval (time not in s), degrees, force (a moving
    /// cart without F), rest (a free swing about theta = 0: the zero hanging down), or all
    #[arg(long = "skip-check", value_name = "CHECK", value_enum)]
    pub(super) skip_checks: Vec<SkipCheck>,
    /// The cart truly ran free (no force acted on it): skips the check that a moving cart has an F column
    #[arg(long)]
    pub(super) force_free: bool,
}

/// The names of `--skip-check`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub(super) enum SkipCheck {
    Constant,
    Interval,
    Degrees,
    Force,
    Rest,
    All,
}

impl SkipCheck {
    pub(super) fn checks(self) -> Vec<Check> {
        match self {
            SkipCheck::Constant => vec![Check::Constant],
            SkipCheck::Interval => vec![Check::Interval],
            SkipCheck::Degrees => vec![Check::Degrees],
            SkipCheck::Force => vec![Check::Force],
            SkipCheck::Rest => vec![Check::Rest],
            SkipCheck::All => Check::ALL.to_vec(),
        }
    }
}

/// A `--column`, `--scale` or `--theta-sign` value that does not parse (clap prints it).
#[derive(Debug, thiserror::Error)]
pub(super) enum ArgError {
    #[error("needs SIGNAL=VALUE, got '{0}'")]
    NoPair(String),
    #[error("'{0}' is no signal (SIGNAL=NAME: one of {signals}, {EPISODE}; NAME is the file's column)", signals = SIGNALS.join(", "))]
    ColumnSignal(String),
    #[error("'{0}' is no signal (one of {signals})", signals = SIGNALS.join(", "))]
    ScaleSignal(String),
    #[error("{0}: '{1}' is not a number")]
    NotANumber(String, String),
    #[error("must be 1 or -1, got {0}")]
    Sign(String),
    #[error("must be a number of at least 1 (a gain below 1 would name an effect that predicts worse), got {0}")]
    MinGain(String),
}

fn pair(v: &str) -> Result<(String, String), ArgError> {
    v.split_once('=').map(|(a, b)| (a.to_string(), b.to_string())).ok_or_else(|| ArgError::NoPair(v.to_string()))
}

/// SIGNAL=NAME with SIGNAL one of the reader's signals (or the episode label).
fn column(v: &str) -> Result<(String, String), ArgError> {
    let (signal, name) = pair(v)?;
    if !SIGNALS.contains(&signal.as_str()) && signal != EPISODE {
        return Err(ArgError::ColumnSignal(signal));
    }
    Ok((signal, name))
}

fn scale(v: &str) -> Result<(String, f64), ArgError> {
    let (k, f) = pair(v)?;
    if !SIGNALS.contains(&k.as_str()) {
        return Err(ArgError::ScaleSignal(k));
    }
    let x = f.parse().map_err(|_| ArgError::NotANumber(k.clone(), f.clone()))?;
    Ok((k, x))
}

fn min_gain(v: &str) -> Result<f64, ArgError> {
    match v.parse::<f64>() {
        Ok(g) if g >= 1.0 && g.is_finite() => Ok(g),
        _ => Err(ArgError::MinGain(v.to_string())),
    }
}

fn sign(v: &str) -> Result<f64, ArgError> {
    match v.parse::<f64>() {
        Ok(s) if s == 1.0 || s == -1.0 => Ok(s),
        _ => Err(ArgError::Sign(v.to_string())),
    }
}

