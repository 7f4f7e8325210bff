//! The sweep SPEC (TOML): what to vary, how to sample it, the scenario and what to record.
//! [`Spec::parse`] checks everything against the FMUs' model descriptions before any run starts
//! and names the offending field in every error; [`Spec::expand`] turns a valid SPEC into runs.
//!
//! ```toml
//! [sweep]
//! name = "length x friction"
//! controllers = ["SMC", "AFSMC"]      # every point runs with each (default: both)
//! sampling = "grid"                   # or "random" with samples = N and seed = S
//!
//! [scenario]                          # default: the paper's [0.7 m, 0, 8 deg, 0], 10 s, 1 ms
//! x0 = 0.7
//! theta0_deg = 8.0
//! stop_time = 10.0
//! step = 0.001
//!
//! [plant]                             # any parameter of IPC_Plant, plus friction_scale
//! pendulum_length = { range = [0.2, 0.8], points = 13 }
//! friction_scale = { range = [0.0, 2.0], points = 11 }   # multiplies F0, a, b of the paper curve
//! x_noise_amplitude = 0.003           # a single value: held for every run
//!
//! [controller]                        # any parameter of IPC_Controller except algorithm
//! smc_Q = [4.0, 8.0, 16.0]            # a list of values
//! pendulum_length = { same_as = "plant.pendulum_length" }   # the law knows the true length
//!
//! [metrics]
//! record = ["settling_time", "iae_x", "iae_theta", "peak_force", "chatter"]   # default: all
//! x_limit = 1.0                       # runs whose |x| exceeds it are "off_rail" (default: none)
//!
//! [report]
//! map = ["plant.pendulum_length", "plant.friction_scale"]   # axes of the stability maps
//! ```
//!
//! Random sampling: `range = [lo, hi]` is uniform (`spacing = "log"`: log-uniform),
//! `distribution = "normal"` with `mean`, `std` (optionally `truncate = [lo, hi]`),
//! `distribution = "lognormal"` with `median`, `sigma`; a list of values is drawn from uniformly.
//!
//! The shape of a SPEC (its tables, their keys and the types of their values) is serde's: the
//! derived structs of `file` refuse unknown keys (`deny_unknown_fields`), read through `path_de`
//! so that every such error names its field and an unknown key its closest known one. What the
//! values mean (the FMUs' parameters and bounds, enumeration items, a law's own parameters,
//! which keys a range or a distribution takes) is checked here, over those structs.

mod file;
mod path_de;

use super::model::{Kind, Model, Var};
use super::rng::Rng;
use file::{Bounds, EntryTable, EntryValue, MetricsTable, ReportTable, Scalar, ScenarioTable, SpecFile, SweepTable};
use ipc_sim::cases::{Component, Value};
use path_de::{DeError, DeErrorKind};
use std::collections::BTreeSet;
use std::fmt::Write as _;

/// Every metric a run can record, in column order.
pub const METRICS: [&str; 14] = [
    "stayed_up",
    "settled",
    "settling_time",
    "iae_x",
    "iae_theta",
    "peak_force",
    "effort",
    "chatter",
    "max_abs_x",
    "max_abs_theta",
    "late_x",
    "late_theta",
    "saturated_points",
    "error",
];

/// Parameters that must be strictly positive whatever their declared minimum.
const STRICTLY_POSITIVE: [&str; 3] = ["cart_mass", "pendulum_mass", "pendulum_length"];

/// Scenario keys: (key, plant variable, factor from the key's unit to the variable's, unit).
const SCENARIO_STATE: [(&str, &str, f64, &str); 4] = [
    ("x0", "x0", 1.0, "m"),
    ("x_dot0", "x_dot0", 1.0, "m/s"),
    ("theta0_deg", "theta0", std::f64::consts::PI / 180.0, "deg"),
    ("theta_dot0_deg", "theta_dot0", std::f64::consts::PI / 180.0, "deg/s"),
];
/// The paper's initial state (x0, x_dot0, theta0_deg, theta_dot0_deg), duration and step.
const PAPER_STATE: [f64; 4] = [0.7, 0.0, 8.0, 0.0];
const PAPER_STOP: f64 = 10.0;
const PAPER_STEP: f64 = 1e-3;
/// Settling is judged on the last 2 s of a run (ipc_sim::metrics).
const LATE_WINDOW: f64 = 2.0;
const MAX_RUNS: usize = 2_000_000;

/// The friction curve parameters that plant.friction_scale multiplies.
const FRICTION_CURVE: [&str; 3] = ["friction_F0", "friction_a", "friction_b"];

/// The control law an IPC_Controller parameter belongs to alone, if any: the controller FMU
/// names a law's own gains with the law's name of `ipc_control::ALGORITHMS` in lower case as
/// prefix (`smc_Q` is SMC's, `afsmc_width` AFSMC's); everything else (`gamma`, the design model,
/// `F_max`) every law uses. A sweep varies a law's own parameter only in that law's runs.
pub fn law_of_parameter(name: &str) -> Option<&'static str> {
    ipc_sim::ALGORITHMS
        .iter()
        .map(|(law, _)| *law)
        .find(|law| name.strip_prefix(&law.to_lowercase()).is_some_and(|rest| rest.starts_with('_')))
}

/// A value of a SPEC entry: a number, or an enumeration item (name, value).
#[derive(Clone, Debug, PartialEq)]
pub enum AxisValue {
    Num(f64),
    Item(String, i32),
}

impl AxisValue {
    fn number(&self) -> f64 {
        match self {
            AxisValue::Num(x) => *x,
            AxisValue::Item(_, v) => *v as f64,
        }
    }
    pub fn json(&self) -> serde_json::Value {
        match self {
            AxisValue::Num(x) => serde_json::json!(x),
            AxisValue::Item(name, _) => serde_json::json!(name),
        }
    }
}

/// How an entry's value reaches the FMUs.
#[derive(Clone, Debug)]
enum Target {
    /// An FMU variable; the entry's value times `factor` is set (scenario angles are in degrees).
    Var { component: Component, var: Var, factor: f64 },
    /// plant.friction_scale: friction_model = paper and F0, a, b multiplied by the value.
    FrictionScale,
}

#[derive(Clone, Debug)]
enum Gen {
    Values(Vec<AxisValue>),
    Range { lo: f64, hi: f64, points: usize, log: bool },
    Uniform { lo: f64, hi: f64, log: bool },
    Normal { mean: f64, std: f64, truncate: Option<(f64, f64)> },
    LogNormal { median: f64, sigma: f64 },
    SameAs(String),
}

#[derive(Clone, Debug)]
struct Entry {
    field: String,
    target: Target,
    gen: Gen,
    unit: Option<String>,
    /// The one law that uses this controller parameter ([`law_of_parameter`]).
    law: Option<&'static str>,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Sampling {
    Grid,
    Random { samples: usize, seed: u64 },
}

/// A checked SPEC.
pub struct Spec {
    pub name: String,
    pub controllers: Vec<(String, i32)>,
    pub sampling: Sampling,
    pub stop_time: f64,
    pub step: f64,
    pub steps: usize,
    entries: Vec<Entry>,
    pub record: Vec<&'static str>,
    pub x_limit: Option<f64>,
    pub map: Option<(String, String)>,
    /// The plant's start values of the friction curve parameters (F0, a, b), or the SPEC's.
    friction_base: [f64; 3],
}

/// One run: a point of the sweep with one controller.
pub struct Run {
    pub id: usize,
    pub point: usize,
    pub controller: String,
    pub algorithm: i32,
    pub assignments: Vec<(Component, String, Value)>,
    /// Boolean parameters (fmi2SetBoolean), apart because ipc_sim's Value holds Real and Integer.
    pub flags: Vec<(Component, String, bool)>,
    /// Values of the varied entries, in column order; `None` for a parameter of another law
    /// (an AFSMC run has no smc_Q).
    pub values: Vec<Option<AxisValue>>,
}

fn component_word(c: Component) -> &'static str {
    c.instance_name()
}

/// Why a SPEC is refused. Every variant but [`SpecError::Toml`] names the field (`plant.cart_mass`,
/// `sweep.controllers[1]`, `[metrics]`) that [`SpecError::field`] returns.
#[derive(Debug, thiserror::Error)]
pub enum SpecError {
    #[error("not valid TOML: {0}")]
    Toml(#[from] toml::de::Error),
    #[error("{field}: unknown key{} (expected one of: {})", did_you_mean(.suggestion), .expected.join(", "))]
    UnknownKey { field: String, suggestion: Option<String>, expected: Vec<String> },
    #[error("{field}: unknown parameter: {model} has no parameter {name}{}", did_you_mean(.suggestion))]
    UnknownParameter { field: String, model: String, name: String, suggestion: Option<String> },
    #[error("{field}: expected {expected}, found {found}")]
    WrongType { field: String, expected: String, found: &'static str },
    /// A value the field cannot take, or keys that do not go together (the problem says which).
    #[error("{field}: {problem}")]
    Invalid { field: String, problem: String },
    #[error("{model} has no enumeration parameter algorithm")]
    NoAlgorithm { model: String },
    #[error("the sweep has {runs} runs, more than the {max} one sweep may hold; split it")]
    TooManyRuns { runs: usize, max: usize },
}

impl SpecError {
    /// The SPEC field the error is about (`None` for a TOML syntax error or a whole-sweep limit).
    pub fn field(&self) -> Option<&str> {
        match self {
            SpecError::Toml(_) | SpecError::TooManyRuns { .. } | SpecError::NoAlgorithm { .. } => None,
            SpecError::UnknownKey { field, .. }
            | SpecError::UnknownParameter { field, .. }
            | SpecError::WrongType { field, .. }
            | SpecError::Invalid { field, .. } => Some(field),
        }
    }
}

fn did_you_mean(suggestion: &Option<String>) -> String {
    suggestion.as_ref().map(|s| format!(" (did you mean {s}?)")).unwrap_or_default()
}

fn invalid(field: &str, problem: impl Into<String>) -> SpecError {
    SpecError::Invalid { field: field.to_string(), problem: problem.into() }
}

fn wrong_type(field: &str, expected: &str, found: &Scalar) -> SpecError {
    SpecError::WrongType { field: field.to_string(), expected: expected.to_string(), found: found.type_str() }
}

impl From<DeError> for SpecError {
    fn from(e: DeError) -> SpecError {
        match e.kind {
            DeErrorKind::UnknownKey { key, expected } => SpecError::UnknownKey {
                field: e.field,
                suggestion: closest(&key, expected.iter().copied()),
                expected: expected.iter().map(|k| k.to_string()).collect(),
            },
            DeErrorKind::WrongType { expected, found } => {
                let expected = path_de::expected_words(&expected);
                // A section is named as its header.
                let field =
                    if expected == "a table" && !e.field.contains('.') { format!("[{}]", e.field) } else { e.field };
                SpecError::WrongType { field, expected, found }
            }
            DeErrorKind::Other(problem) => SpecError::Invalid { field: e.field, problem },
        }
    }
}

/// The closest of `candidates` to `name` (edit distance), when close enough to be a typo.
fn closest<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<String> {
    let best = candidates.into_iter().map(|c| (strsim::levenshtein(name, c), c)).min();
    match best {
        Some((d, c)) if d <= 3.max(name.len() / 3) => Some(c.to_string()),
        _ => None,
    }
}

/// " (did you mean X?)" for the closest of `candidates`, when close enough.
fn suggest<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> String {
    did_you_mean(&closest(name, candidates))
}

fn number(v: &Scalar, field: &str) -> Result<f64, SpecError> {
    let x = match v {
        Scalar::Integer(i) => *i as f64,
        Scalar::Float(f) => *f,
        other => return Err(wrong_type(field, "a number", other)),
    };
    finite(x, field)
}

fn finite(x: f64, field: &str) -> Result<f64, SpecError> {
    if !x.is_finite() {
        return Err(invalid(field, format!("{x} is not a finite number")));
    }
    Ok(x)
}

fn positive_int(i: i64, field: &str) -> Result<usize, SpecError> {
    if i >= 1 {
        Ok(i as usize)
    } else {
        Err(invalid(field, format!("must be at least 1, found {i}")))
    }
}

fn pair(b: &Bounds, field: &str) -> Result<(f64, f64), SpecError> {
    match b.0[..] {
        [lo, hi] => Ok((finite(lo, field)?, finite(hi, field)?)),
        _ => Err(invalid(field, format!("expected [low, high], found {} numbers", b.0.len()))),
    }
}

/// The enumeration item named or numbered by `v`.
fn item(v: &Scalar, items: &[(String, i32)], field: &str) -> Result<AxisValue, SpecError> {
    let names = || items.iter().map(|(n, v)| format!("\"{n}\" ({v})")).collect::<Vec<_>>().join(", ");
    match v {
        Scalar::String(s) => {
            items.iter().find(|(n, _)| n == s).map(|(n, v)| AxisValue::Item(n.clone(), *v)).ok_or_else(|| {
                invalid(
                    field,
                    format!(
                        "\"{s}\" is not an item{} (items: {})",
                        suggest(s, items.iter().map(|(n, _)| n.as_str())),
                        names()
                    ),
                )
            })
        }
        Scalar::Integer(i) => items
            .iter()
            .find(|(_, v)| *v as i64 == *i)
            .map(|(n, v)| AxisValue::Item(n.clone(), *v))
            .ok_or_else(|| invalid(field, format!("{i} is not an item value (items: {})", names()))),
        other => Err(wrong_type(field, "an item name", other)),
    }
}

fn boolean_item(b: bool) -> AxisValue {
    AxisValue::Item(if b { "true" } else { "false" }.to_string(), b as i32)
}

/// A single value of an entry whose target has kind `kind`.
fn scalar(v: &Scalar, target: &Target, field: &str) -> Result<AxisValue, SpecError> {
    match target {
        Target::FrictionScale => Ok(AxisValue::Num(number(v, field)?)),
        Target::Var { var, .. } => match &var.kind {
            Kind::Real => Ok(AxisValue::Num(number(v, field)?)),
            Kind::Integer => match v {
                Scalar::Integer(i) if i32::try_from(*i).is_ok() => Ok(AxisValue::Num(*i as f64)),
                other => Err(invalid(field, format!("expected a 32-bit integer, found {other:?}"))),
            },
            Kind::Enumeration(items) => item(v, items, field),
            // A Boolean is an axis of two items, "false" (0) and "true" (1).
            Kind::Boolean => match v {
                Scalar::Boolean(b) => Ok(boolean_item(*b)),
                other => Err(wrong_type(field, "true or false", other)),
            },
            Kind::String => unreachable!("refused when the entry is made"),
        },
    }
}

impl Entry {
    fn is_real(&self) -> bool {
        match &self.target {
            Target::FrictionScale => true,
            Target::Var { var, .. } => var.kind == Kind::Real,
        }
    }

    fn is_integer(&self) -> bool {
        matches!(&self.target, Target::Var { var, .. } if var.kind == Kind::Integer)
    }

    /// Check one value the entry can take; `what` says where it comes from.
    fn check(&self, v: &AxisValue, what: &str) -> Result<(), SpecError> {
        let field = &self.field;
        let x = v.number();
        let unit = self.unit.as_deref().map(|u| format!(" {u}")).unwrap_or_default();
        let at = if what.is_empty() { String::new() } else { format!(" ({what})") };
        match &self.target {
            Target::FrictionScale => {
                if x < 0.0 {
                    return Err(invalid(field, format!("{x}{at} is negative: a friction level cannot be below 0")));
                }
            }
            Target::Var { var, factor, .. } => {
                if matches!(v, AxisValue::Num(_)) && var.kind == Kind::Integer && x.fract() != 0.0 {
                    return Err(invalid(field, format!("{x}{at} is not an integer")));
                }
                let y = x * factor;
                let positive =
                    STRICTLY_POSITIVE.contains(&var.name.as_str()) || var.description.contains("must be > 0");
                if positive && y <= 0.0 {
                    return Err(invalid(field, format!("{x}{unit}{at} is not allowed: {} must be > 0", var.name)));
                }
                if let Some(min) = var.min {
                    if y < min {
                        return Err(invalid(
                            field,
                            format!("{x}{unit}{at} is below the minimum {}{unit} of {}", min / factor, var.name),
                        ));
                    }
                }
                if let Some(max) = var.max {
                    if y > max {
                        return Err(invalid(
                            field,
                            format!("{x}{unit}{at} is above the maximum {}{unit} of {}", max / factor, var.name),
                        ));
                    }
                }
            }
        }
        Ok(())
    }

    /// The values a grid visits; `None` for random-only generators.
    fn grid_values(&self) -> Option<Vec<AxisValue>> {
        match &self.gen {
            Gen::Values(v) => Some(v.clone()),
            Gen::Range { lo, hi, points, log } => Some(
                (0..*points)
                    .map(|i| {
                        let f = i as f64 / (*points - 1) as f64;
                        let x = if i == points - 1 {
                            *hi
                        } else if *log {
                            (lo.ln() + f * (hi.ln() - lo.ln())).exp()
                        } else {
                            lo + f * (hi - lo)
                        };
                        // 12 significant digits: 0.3, not 0.30000000000000004
                        let x = if i == 0 || i == points - 1 { x } else { format!("{x:.11e}").parse().unwrap_or(x) };
                        AxisValue::Num(if self.is_integer() { x.round() } else { x })
                    })
                    .collect(),
            ),
            _ => None,
        }
    }

    /// `n` samples from the entry's generator.
    fn samples(&self, seed: u64, n: usize) -> Result<Vec<AxisValue>, SpecError> {
        let mut rng = Rng::new(seed, &self.field);
        let round = |x: f64| AxisValue::Num(if self.is_integer() { x.round() } else { x });
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            out.push(match &self.gen {
                Gen::Values(v) => v[rng.index(v.len())].clone(),
                Gen::Uniform { lo, hi, log: false } => round(lo + rng.uniform() * (hi - lo)),
                Gen::Uniform { lo, hi, log: true } => round((lo.ln() + rng.uniform() * (hi.ln() - lo.ln())).exp()),
                Gen::Normal { mean, std, truncate } => {
                    let mut tries = 0;
                    loop {
                        let x = mean + std * rng.normal();
                        match truncate {
                            Some((lo, hi)) if x < *lo || x > *hi => {
                                tries += 1;
                                if tries > 10_000 {
                                    return Err(invalid(&self.field, format!("truncate = [{lo}, {hi}] keeps almost nothing of normal(mean {mean}, std {std})")));
                                }
                            }
                            _ => break round(x),
                        }
                    }
                }
                Gen::LogNormal { median, sigma } => round(median * (sigma * rng.normal()).exp()),
                Gen::Range { .. } | Gen::SameAs(_) => unreachable!("refused for random sampling"),
            });
        }
        Ok(out)
    }

    /// The entry takes more than one value.
    fn varies(&self) -> bool {
        match &self.gen {
            Gen::Values(v) => v.len() > 1,
            Gen::SameAs(_) => false,
            _ => true,
        }
    }
}

struct Models<'a> {
    plant: &'a Model,
    controller: &'a Model,
}

impl Models<'_> {
    fn of(&self, c: Component) -> &Model {
        match c {
            Component::Plant => self.plant,
            Component::Controller => self.controller,
        }
    }
}

/// The target of `component.name` (or of plant.friction_scale), and its unit as messages show it.
fn target_of(
    models: &Models,
    component: Component,
    name: &str,
    field: &str,
    scenario: Option<(f64, &str)>,
) -> Result<(Target, Option<String>), SpecError> {
    if component == Component::Plant && name == "friction_scale" && scenario.is_none() {
        return Ok((Target::FrictionScale, None));
    }
    let model = models.of(component);
    let var = model.var(name).ok_or_else(|| {
        let mut names = model.parameter_names();
        if component == Component::Plant {
            names.push("friction_scale");
        }
        SpecError::UnknownParameter {
            field: field.to_string(),
            model: model.name.clone(),
            name: name.to_string(),
            suggestion: closest(name, names.iter().copied()),
        }
    })?;
    if var.causality != "parameter" {
        return Err(invalid(field, format!("{} is an {} of {}, not a parameter", name, var.causality, model.name)));
    }
    if component == Component::Controller && name == "algorithm" {
        return Err(invalid(field, "the controller is chosen with [sweep] controllers = [\"SMC\", \"AFSMC\"]"));
    }
    if var.kind == Kind::String {
        return Err(invalid(field, format!("{name} is a String parameter; the sweep cannot set it")));
    }
    let (factor, unit) = match scenario {
        Some((f, u)) => (f, Some(u.to_string())),
        None => (1.0, var.unit.clone().filter(|u| u != "1")),
    };
    Ok((Target::Var { component, var: var.clone(), factor }, unit))
}

/// Make the entry for `component.name` set to `v` (`field` as named in errors).
fn make_entry(
    models: &Models,
    component: Component,
    name: &str,
    field: String,
    v: &EntryValue,
    sampling: &Sampling,
    scenario: Option<(f64, &str)>,
) -> Result<Entry, SpecError> {
    let (target, unit) = target_of(models, component, name, &field, scenario)?;
    let law = match (&target, component) {
        (Target::Var { var, .. }, Component::Controller) => law_of_parameter(&var.name),
        _ => None,
    };
    let mut entry = Entry { field: field.clone(), target, gen: Gen::Values(vec![]), unit, law };
    entry.gen = match v {
        EntryValue::List(list) => {
            if list.is_empty() {
                return Err(invalid(&field, "empty list of values"));
            }
            let vals = list
                .iter()
                .enumerate()
                .map(|(i, x)| scalar(x, &entry.target, &format!("{field}[{i}]")))
                .collect::<Result<Vec<_>, _>>()?;
            Gen::Values(vals)
        }
        EntryValue::Table(t) => {
            let keys = t.keys();
            if let Some(same) = &t.same_as {
                if keys.len() > 1 {
                    return Err(invalid(&field, "same_as takes no other keys"));
                }
                Gen::SameAs(same.clone())
            } else if let Some(vals) = &t.values {
                if keys.len() > 1 {
                    return Err(invalid(&field, "values takes no other keys"));
                }
                return make_entry(models, component, name, field, vals, sampling, scenario);
            } else {
                generator(&entry, t, sampling)?
            }
        }
        EntryValue::Single(s) => Gen::Values(vec![scalar(s, &entry.target, &field)?]),
    };
    // Every value a grid or a list can take is checked here; random samples after drawing.
    match &entry.gen {
        Gen::Values(v) => {
            for (i, x) in v.iter().enumerate() {
                let what = if v.len() > 1 { format!("value {} of the list", i + 1) } else { String::new() };
                entry.check(x, &what)?;
            }
        }
        Gen::Range { lo, hi, .. } | Gen::Uniform { lo, hi, .. } => {
            entry.check(&AxisValue::Num(*lo), "low bound of the range")?;
            entry.check(&AxisValue::Num(*hi), "high bound of the range")?;
        }
        Gen::Normal { truncate: Some((lo, hi)), .. } => {
            entry.check(&AxisValue::Num(*lo), "low bound of truncate")?;
            entry.check(&AxisValue::Num(*hi), "high bound of truncate")?;
        }
        _ => {}
    }
    Ok(entry)
}

/// The grid range or distribution of an entry's table (neither `values` nor `same_as`): which
/// keys go together under which sampling, and the bounds each needs.
fn generator(entry: &Entry, t: &EntryTable, sampling: &Sampling) -> Result<Gen, SpecError> {
    let field = &entry.field;
    let sub = |k: &str| format!("{field}.{k}");
    if !entry.is_real() && !entry.is_integer() {
        if matches!(&entry.target, Target::Var { var, .. } if var.kind == Kind::Boolean) {
            return Err(invalid(field, "a Boolean takes true, false or [false, true], not a range or distribution"));
        }
        return Err(invalid(field, "an enumeration takes a list of items, not a range or distribution"));
    }
    let random = matches!(sampling, Sampling::Random { .. });
    let spacing = match t.spacing.as_deref() {
        None | Some("linear") => false,
        Some("log") => true,
        Some(other) => return Err(invalid(&sub("spacing"), format!("unknown spacing \"{other}\" (linear or log)"))),
    };
    let dist = t.distribution.as_deref();
    let keys = t.keys();
    let forbid = |forbidden: &[&str], why: &str| -> Result<(), SpecError> {
        match forbidden.iter().find(|k| keys.contains(k)) {
            Some(k) => Err(invalid(&sub(k), format!("not used {why}"))),
            None => Ok(()),
        }
    };
    let given = |x: Option<f64>, k: &str, what: &str| -> Result<f64, SpecError> {
        finite(x.ok_or_else(|| invalid(field, what.to_string()))?, &sub(k))
    };
    let range = || -> Result<(f64, f64), SpecError> {
        let r = t.range.as_ref().ok_or_else(|| invalid(field, "needs range = [low, high]"))?;
        let (lo, hi) = pair(r, &sub("range"))?;
        if lo >= hi {
            return Err(invalid(
                &sub("range"),
                format!("empty range [{lo}, {hi}]: the low bound must be below the high bound"),
            ));
        }
        if spacing && lo <= 0.0 {
            return Err(invalid(&sub("range"), format!("log spacing needs a positive range, found [{lo}, {hi}]")));
        }
        Ok((lo, hi))
    };
    Ok(match dist {
        None if !random => {
            forbid(&["mean", "std", "median", "sigma", "truncate"], "without a distribution")?;
            let (lo, hi) = range()?;
            let points =
                positive_int(t.points.ok_or_else(|| invalid(field, "a grid range needs points = N"))?, &sub("points"))?;
            if points < 2 {
                return Err(invalid(&sub("points"), "a range needs at least 2 points (use a single value instead)"));
            }
            Gen::Range { lo, hi, points, log: spacing }
        }
        Some(d) if !random => {
            return Err(invalid(
                &sub("distribution"),
                format!("distribution \"{d}\" needs [sweep] sampling = \"random\""),
            ))
        }
        None | Some("uniform") | Some("loguniform") => {
            forbid(&["points"], "by random sampling (give samples = N in [sweep])")?;
            forbid(&["mean", "std", "median", "sigma", "truncate"], "by a uniform distribution")?;
            let log = spacing || dist == Some("loguniform");
            let (lo, hi) = range()?;
            if log && lo <= 0.0 {
                return Err(invalid(&sub("range"), format!("loguniform needs a positive range, found [{lo}, {hi}]")));
            }
            Gen::Uniform { lo, hi, log }
        }
        Some("normal") => {
            forbid(&["range", "points", "spacing", "median", "sigma"], "by a normal distribution")?;
            let mean = given(t.mean, "mean", "normal needs mean")?;
            let std = given(t.std, "std", "normal needs std")?;
            if std <= 0.0 {
                return Err(invalid(&sub("std"), format!("must be > 0, found {std}")));
            }
            let truncate = t.truncate.as_ref().map(|b| pair(b, &sub("truncate"))).transpose()?;
            if let Some((lo, hi)) = truncate {
                if lo >= hi {
                    return Err(invalid(&sub("truncate"), format!("empty range [{lo}, {hi}]")));
                }
            }
            Gen::Normal { mean, std, truncate }
        }
        Some("lognormal") => {
            forbid(&["range", "points", "spacing", "mean", "std", "truncate"], "by a lognormal distribution")?;
            let median = given(t.median, "median", "lognormal needs median")?;
            let sigma = given(t.sigma, "sigma", "lognormal needs sigma")?;
            if median <= 0.0 {
                return Err(invalid(&sub("median"), format!("must be > 0, found {median}")));
            }
            if sigma <= 0.0 {
                return Err(invalid(&sub("sigma"), format!("must be > 0, found {sigma}")));
            }
            Gen::LogNormal { median, sigma }
        }
        Some(other) => {
            return Err(invalid(
                &sub("distribution"),
                format!(
                    "unknown distribution \"{other}\"{} (uniform, loguniform, normal, lognormal)",
                    suggest(other, ["uniform", "loguniform", "normal", "lognormal"])
                ),
            ))
        }
    })
}

/// Where each key of `[section]` stands in the text: the entries keep the SPEC's order (the
/// parsed table is sorted by key), so that columns and the default map axes follow it.
fn key_positions(text: &str, section: &str) -> std::collections::HashMap<String, usize> {
    let mut out = std::collections::HashMap::new();
    if let Ok(doc) = toml::de::DeTable::parse(text) {
        for (k, v) in doc.get_ref().iter() {
            if k.get_ref() == section {
                if let toml::de::DeValue::Table(t) = v.get_ref() {
                    for (kk, _) in t.iter() {
                        out.insert(kk.get_ref().to_string(), kk.span().start);
                    }
                }
            }
        }
    }
    out
}

impl Spec {
    /// Parse and check `text` against the two model descriptions.
    pub fn parse(text: &str, plant: &Model, controller: &Model) -> Result<Spec, SpecError> {
        let doc = toml::Value::Table(text.parse::<toml::Table>()?);
        let file: SpecFile = path_de::from_value(&doc, "")?;
        let models = Models { plant, controller };

        let sw = &file.sweep;
        let name = sw.name.clone().unwrap_or_else(|| "sweep".to_string());
        let controllers = controllers(sw, controller)?;
        let sampling = sampling(sw)?;
        let (stop_time, step, steps) = timing(&file.scenario)?;

        // Entries: scenario state, plant, controller; then the paper's initial state where the
        // SPEC does not give one.
        let mut entries = Vec::new();
        for (key, var, factor, unit) in SCENARIO_STATE {
            if let Some(v) = file.scenario.state(key) {
                let field = format!("scenario.{key}");
                entries.push(make_entry(&models, Component::Plant, var, field, v, &sampling, Some((factor, unit)))?);
            }
        }
        for (comp, key, section) in
            [(Component::Plant, "plant", &file.plant), (Component::Controller, "controller", &file.controller)]
        {
            let order = key_positions(text, key);
            let mut items: Vec<&(String, EntryValue)> = section.0.iter().collect();
            items.sort_by_key(|(k, _)| order.get(k.as_str()).copied().unwrap_or(usize::MAX));
            for (name, v) in items {
                entries.push(make_entry(&models, comp, name, format!("{key}.{name}"), v, &sampling, None)?);
            }
        }
        check_one_entry_per_variable(&entries)?;
        for (i, (key, var, factor, unit)) in SCENARIO_STATE.iter().enumerate() {
            let given = entries.iter().any(
                |e| matches!(&e.target, Target::Var { component: Component::Plant, var: v, .. } if v.name == *var),
            );
            if !given {
                let v = EntryValue::Single(Scalar::Float(PAPER_STATE[i]));
                let field = format!("scenario.{key}");
                entries.push(make_entry(&models, Component::Plant, var, field, &v, &sampling, Some((*factor, unit)))?);
            }
        }
        check_same_as(&entries, &models)?;
        let friction_base = friction_base(&entries, plant)?;
        let (record, x_limit) = metrics(&file.metrics)?;
        let map = report_map(&file.report, &entries)?;

        let spec =
            Spec { name, controllers, sampling, stop_time, step, steps, entries, record, x_limit, map, friction_base };
        for e in spec.varied() {
            if let Some(law) = e.law {
                if !spec.controllers.iter().any(|(c, _)| c == law) {
                    return Err(invalid(
                        &e.field,
                        format!(
                            "only {law} uses it, and the sweep runs {} only: add {law} to [sweep] controllers, or \
                         hold {} at one value",
                            spec.controllers.iter().map(|c| c.0.as_str()).collect::<Vec<_>>().join(", "),
                            e.field
                        ),
                    ));
                }
            }
        }
        let runs = spec.run_count();
        if runs > MAX_RUNS {
            return Err(SpecError::TooManyRuns { runs, max: MAX_RUNS });
        }
        Ok(spec)
    }

    fn varied(&self) -> impl Iterator<Item = &Entry> {
        self.entries.iter().filter(|e| e.varies())
    }

    /// Names of the varied entries: the parameter columns of the results.
    pub fn varied_fields(&self) -> Vec<String> {
        self.varied().map(|e| e.field.clone()).collect()
    }

    /// Runs of the law `controller`: on a grid, the points that differ in a parameter it uses
    /// (another law's own parameters do not multiply its runs); every sample when random.
    pub fn runs_of(&self, controller: &str) -> usize {
        match self.sampling {
            Sampling::Grid => self
                .entries
                .iter()
                .filter(|e| e.law.is_none_or(|l| l == controller))
                .map(|e| e.grid_values().map_or(1, |v| v.len()))
                .fold(1usize, |a, b| a.saturating_mul(b)),
            Sampling::Random { samples, .. } => samples,
        }
    }

    /// Runs of the sweep, all controllers.
    pub fn run_count(&self) -> usize {
        self.controllers.iter().map(|(c, _)| self.runs_of(c)).fold(0usize, |a, b| a.saturating_add(b))
    }

    pub fn point_count(&self) -> usize {
        match self.sampling {
            Sampling::Grid => self
                .entries
                .iter()
                .map(|e| e.grid_values().map_or(1, |v| v.len()))
                .fold(1usize, |a, b| a.saturating_mul(b)),
            Sampling::Random { samples, .. } => samples,
        }
    }

    /// Result columns, in order.
    pub fn columns(&self) -> Vec<String> {
        let mut c = vec!["run_id".to_string(), "point".into(), "controller".into()];
        c.extend(self.varied_fields());
        c.push("outcome".into());
        c.extend(self.record.iter().map(|s| s.to_string()));
        c
    }

    /// The value of every entry at every point (entries x points), checked.
    fn entry_values(&self, plant: &Model, controller: &Model) -> Result<Vec<Vec<AxisValue>>, SpecError> {
        let n = self.point_count();
        let mut cols: Vec<Vec<AxisValue>> = Vec::new();
        match self.sampling {
            Sampling::Grid => {
                // First entry varies slowest.
                let mut stride = n;
                for e in &self.entries {
                    match e.grid_values() {
                        Some(l) => {
                            stride /= l.len();
                            cols.push((0..n).map(|p| l[(p / stride) % l.len()].clone()).collect());
                        }
                        None => cols.push(Vec::new()),
                    }
                }
            }
            Sampling::Random { samples, seed } => {
                for e in &self.entries {
                    match e.gen {
                        Gen::SameAs(_) => cols.push(Vec::new()),
                        _ => {
                            let s = e.samples(seed, samples)?;
                            for (p, v) in s.iter().enumerate() {
                                e.check(v, &format!("sample of point {p}"))?;
                            }
                            cols.push(s);
                        }
                    }
                }
            }
        }
        // same_as: the referenced entry's values, or the referenced variable's start value.
        for i in 0..self.entries.len() {
            if let Gen::SameAs(other) = &self.entries[i].gen {
                let vals = match self.entries.iter().position(|e| e.field == *other) {
                    Some(j) => cols[j].clone(),
                    None => {
                        let (c, name) = other.split_once('.').unwrap_or(("", ""));
                        let model = if c == "plant" { plant } else { controller };
                        let var = model.var(name).ok_or_else(|| {
                            invalid(&format!("{}.same_as", self.entries[i].field), format!("no variable {other}"))
                        })?;
                        let x = var.start_number().unwrap_or(0.0);
                        let v = match &var.kind {
                            Kind::Boolean => boolean_item(x != 0.0),
                            Kind::Enumeration(items) => {
                                let name = items
                                    .iter()
                                    .find(|(_, v)| *v as f64 == x)
                                    .map(|(n, _)| n.clone())
                                    .unwrap_or_default();
                                AxisValue::Item(name, x as i32)
                            }
                            _ => AxisValue::Num(x),
                        };
                        vec![v; n]
                    }
                };
                for (p, v) in
                    vals.iter().enumerate().take(if self.entries.iter().any(|e| e.field == *other) { n } else { 1 })
                {
                    self.entries[i].check(v, &format!("same as {other} at point {p}"))?;
                }
                cols[i] = vals;
            }
        }
        Ok(cols)
    }

    /// All runs, in id order (point-major, then the controllers in SPEC order), numbered from 0
    /// without gaps; a grid point that would repeat a law's run (it differs only in another
    /// law's parameter) has no run of that law.
    #[allow(clippy::needless_range_loop)] // cols[entry][point]
    pub fn expand(&self, plant: &Model, controller: &Model) -> Result<Vec<Run>, SpecError> {
        let n = self.point_count();
        let cols = self.entry_values(plant, controller)?;
        let varied: Vec<usize> = (0..self.entries.len()).filter(|&i| self.entries[i].varies()).collect();
        let mut runs = Vec::with_capacity(n * self.controllers.len());
        for p in 0..n {
            let mut assignments: Vec<(Component, String, Value)> = Vec::new();
            let mut flags: Vec<(Component, String, bool)> = Vec::new();
            let scale = self
                .entries
                .iter()
                .position(|e| matches!(e.target, Target::FrictionScale))
                .map(|i| cols[i][p].number());
            for (i, e) in self.entries.iter().enumerate() {
                let v = &cols[i][p];
                match &e.target {
                    Target::FrictionScale => {}
                    Target::Var { component, var, factor } => {
                        if scale.is_some()
                            && *component == Component::Plant
                            && FRICTION_CURVE.contains(&var.name.as_str())
                        {
                            continue; // set from the scale below
                        }
                        if var.kind == Kind::Boolean {
                            flags.push((*component, var.name.clone(), v.number() != 0.0));
                            continue;
                        }
                        let value = match (&var.kind, v) {
                            (Kind::Real, x) => Value::Real(x.number() * factor),
                            (_, x) => Value::Integer(x.number() as i32),
                        };
                        assignments.push((*component, var.name.clone(), value));
                    }
                }
            }
            if let Some(s) = scale {
                let paper = match plant.var("friction_model").map(|v| &v.kind) {
                    Some(Kind::Enumeration(items)) => {
                        items.iter().find(|(n, _)| n == "paper").map(|(_, v)| *v).unwrap_or(1)
                    }
                    _ => 1,
                };
                assignments.retain(|(c, n, _)| !(*c == Component::Plant && n == "friction_model"));
                assignments.push((Component::Plant, "friction_model".into(), Value::Integer(paper)));
                for (k, name) in FRICTION_CURVE.iter().enumerate() {
                    assignments.push((Component::Plant, name.to_string(), Value::Real(s * self.friction_base[k])));
                }
            }
            for (cname, alg) in &self.controllers {
                let foreign = |law: Option<&str>| law.is_some_and(|l| l != cname);
                // On a grid, another law's parameter is held at its first value for this law's
                // runs: the other values would repeat the same run.
                let repeat = self.sampling == Sampling::Grid
                    && varied.iter().any(|&i| {
                        let e = &self.entries[i];
                        foreign(e.law) && e.grid_values().is_some_and(|g| g.first() != Some(&cols[i][p]))
                    });
                if repeat {
                    continue;
                }
                let mine = |c: &Component, n: &str| !(*c == Component::Controller && foreign(law_of_parameter(n)));
                runs.push(Run {
                    id: runs.len(),
                    point: p,
                    controller: cname.clone(),
                    algorithm: *alg,
                    assignments: assignments.iter().filter(|(c, n, _)| mine(c, n)).cloned().collect(),
                    flags: flags.iter().filter(|(c, n, _)| mine(c, n)).cloned().collect(),
                    values: varied
                        .iter()
                        .map(|&i| (!foreign(self.entries[i].law)).then(|| cols[i][p].clone()))
                        .collect(),
                });
            }
        }
        Ok(runs)
    }

    /// Where the paper's four cases lie on the varied axes, and what else they change.
    pub fn paper_cases(&self, plant: &Model, controller: &Model) -> serde_json::Value {
        let mut out = Vec::new();
        for case in ipc_sim::paper_cases() {
            let case_value = |c: Component, name: &str| -> Option<f64> {
                case.parameters.iter().find(|(pc, pn, _)| *pc == c && *pn == name).map(|(_, _, v)| match v {
                    Value::Real(x) => *x,
                    Value::Integer(i) => *i as f64,
                })
            };
            let model = |c: Component| if c == Component::Plant { plant } else { controller };
            let mut coords = serde_json::Map::new();
            for e in self.varied() {
                let v = match &e.target {
                    Target::FrictionScale => {
                        serde_json::json!(if case_value(Component::Plant, "friction_model").unwrap_or(0.0) != 0.0 {
                            1.0
                        } else {
                            0.0
                        })
                    }
                    Target::Var { component, var, factor } => {
                        let x = case_value(*component, &var.name)
                            .or_else(|| model(*component).var(&var.name).and_then(|v| v.start_number()))
                            .unwrap_or(0.0);
                        match &var.kind {
                            Kind::Enumeration(items) => serde_json::json!(items
                                .iter()
                                .find(|(_, v)| *v as f64 == x)
                                .map(|(n, _)| n.clone())
                                .unwrap_or_default()),
                            _ => serde_json::json!(x / factor),
                        }
                    }
                };
                coords.insert(e.field.clone(), v);
            }
            // What the case sets that the sweep holds differently.
            let mut differs = Vec::new();
            for (c, name, v) in &case.parameters {
                let covered = self.varied().any(|e| match &e.target {
                    Target::FrictionScale => {
                        *c == Component::Plant && (*name == "friction_model" || FRICTION_CURVE.contains(name))
                    }
                    Target::Var { component, var, .. } => component == c && var.name == *name,
                });
                if covered {
                    continue;
                }
                let x = match v {
                    Value::Real(x) => *x,
                    Value::Integer(i) => *i as f64,
                };
                let held = self
                    .entries
                    .iter()
                    .find_map(|e| match (&e.target, &e.gen) {
                        (Target::Var { component, var, factor }, Gen::Values(vals))
                            if component == c && var.name == *name =>
                        {
                            vals.first().map(|v| v.number() * factor)
                        }
                        _ => None,
                    })
                    .or_else(|| model(*c).var(name).and_then(|v| v.start_number()))
                    .unwrap_or(0.0);
                if (held - x).abs() > 1e-12 * x.abs().max(1.0) {
                    differs.push(format!("{}.{name} = {x} (the sweep holds {held})", component_word(*c)));
                }
            }
            out.push(serde_json::json!({"id": case.id, "title": case.title, "coords": coords, "differs": differs}));
        }
        serde_json::Value::Array(out)
    }

    /// Description of the varied axes for the manifest.
    pub fn axes_json(&self) -> serde_json::Value {
        let axes: Vec<serde_json::Value> = self
            .varied()
            .map(|e| {
                let (kind, nominal, description) = match &e.target {
                    Target::FrictionScale => ("real", serde_json::json!(0.0), "multiplies F0, a and b of the paper's rail friction curve (friction_model = paper); 0 = no rail friction, 1 = the paper's".to_string()),
                    Target::Var { var, factor, .. } => (
                        match var.kind {
                            Kind::Enumeration(_) | Kind::Boolean => "item",
                            Kind::Integer => "integer",
                            _ => "real",
                        },
                        match var.kind {
                            Kind::Boolean => var.start_number().map(|x| boolean_item(x != 0.0).json()),
                            _ => var.start_number().map(|x| serde_json::json!(x / factor)),
                        }
                        .unwrap_or(serde_json::Value::Null),
                        var.description.clone(),
                    ),
                };
                serde_json::json!({
                    "field": e.field,
                    "kind": kind,
                    "unit": e.unit,
                    "nominal": nominal,
                    "description": description,
                    "grid": e.grid_values().map(|v| v.iter().map(AxisValue::json).collect::<Vec<_>>()),
                    "scale": match e.gen {
                        Gen::Range { log: true, .. } | Gen::Uniform { log: true, .. } | Gen::LogNormal { .. } => "log",
                        _ => "linear",
                    },
                    "range": match e.gen {
                        Gen::Range { lo, hi, .. } | Gen::Uniform { lo, hi, .. } => Some(vec![lo, hi]),
                        Gen::Normal { truncate: Some((lo, hi)), .. } => Some(vec![lo, hi]),
                        _ => None,
                    },
                })
            })
            .collect();
        serde_json::Value::Array(axes)
    }

    /// Entries held at one value, for the manifest and the report.
    pub fn fixed_json(&self) -> serde_json::Value {
        let mut out = Vec::new();
        for e in self.entries.iter().filter(|e| !e.varies()) {
            let v = match &e.gen {
                Gen::Values(v) => v[0].json(),
                Gen::SameAs(o) => serde_json::json!(format!("same as {o}")),
                _ => continue,
            };
            out.push(serde_json::json!({"field": e.field, "value": v, "unit": e.unit}));
        }
        serde_json::Value::Array(out)
    }

    /// A one-paragraph summary for the terminal.
    pub fn summary(&self) -> String {
        let mut s = String::new();
        let points = self.point_count();
        let _ = write!(
            s,
            "{} points, {} controllers ({}) = {} runs of {} s at {} s steps",
            points,
            self.controllers.len(),
            self.controllers.iter().map(|c| format!("{} {}", c.0, self.runs_of(&c.0))).collect::<Vec<_>>().join(", "),
            self.run_count(),
            self.stop_time,
            self.step
        );
        match self.sampling {
            Sampling::Grid => s.push_str(", grid"),
            Sampling::Random { seed, .. } => {
                let _ = write!(s, ", random sampling with seed {seed}");
            }
        }
        let varied = self.varied_fields();
        if !varied.is_empty() {
            let _ = write!(s, "; varied: {}", varied.join(", "));
        }
        s
    }

    /// Fields whose values are strings (enumeration items) rather than numbers.
    pub fn item_fields(&self) -> BTreeSet<String> {
        self.varied()
            .filter(|e| {
                matches!(&e.target, Target::Var { var, .. } if matches!(var.kind, Kind::Enumeration(_) | Kind::Boolean))
            })
            .map(|e| e.field.clone())
            .collect()
    }
}

/// `[sweep] controllers`: law names (or `algorithm` values) of the controller FMU, each once;
/// every law when not given.
fn controllers(sw: &SweepTable, controller: &Model) -> Result<Vec<(String, i32)>, SpecError> {
    let alg_items = match controller.var("algorithm").map(|v| &v.kind) {
        Some(Kind::Enumeration(items)) => items.clone(),
        _ => return Err(SpecError::NoAlgorithm { model: controller.name.clone() }),
    };
    let Some(list) = &sw.controllers else {
        return Ok(ipc_sim::ALGORITHMS.iter().map(|(n, v)| (n.to_string(), *v)).collect());
    };
    if list.is_empty() {
        return Err(invalid("sweep.controllers", "empty list"));
    }
    let mut out: Vec<(String, i32)> = Vec::new();
    for (i, c) in list.iter().enumerate() {
        let field = format!("sweep.controllers[{i}]");
        let AxisValue::Item(n, v) = item(c, &alg_items, &field)? else { unreachable!("item() returns items") };
        if out.iter().any(|(m, _)| *m == n) {
            return Err(invalid(&field, format!("{n} is listed twice")));
        }
        out.push((n, v));
    }
    Ok(out)
}

/// `[sweep] sampling`, with `samples` and `seed` only (and both) for random sampling.
fn sampling(sw: &SweepTable) -> Result<Sampling, SpecError> {
    match sw.sampling.as_deref() {
        None | Some("grid") => {
            for (k, given) in [("samples", sw.samples.is_some()), ("seed", sw.seed.is_some())] {
                if given {
                    return Err(invalid(&format!("sweep.{k}"), "only used with sampling = \"random\""));
                }
            }
            Ok(Sampling::Grid)
        }
        Some("random") => {
            let samples = sw.samples.ok_or_else(|| invalid("sweep.samples", "random sampling needs samples = N"))?;
            let samples = positive_int(samples, "sweep.samples")?;
            let seed = sw.seed.ok_or_else(|| {
                invalid("sweep.seed", "random sampling needs a seed (an integer), so that the sweep can be repeated")
            })?;
            Ok(Sampling::Random { samples, seed: seed as u64 })
        }
        Some(other) => Err(invalid(
            "sweep.sampling",
            format!("unknown sampling \"{other}\"{} (grid or random)", suggest(other, ["grid", "random"])),
        )),
    }
}

/// `[scenario] stop_time` and `step` (the paper's by default), and the steps per run.
fn timing(sc: &ScenarioTable) -> Result<(f64, f64, usize), SpecError> {
    let stop_time = finite(sc.stop_time.unwrap_or(PAPER_STOP), "scenario.stop_time")?;
    let step = finite(sc.step.unwrap_or(PAPER_STEP), "scenario.step")?;
    if step <= 0.0 {
        return Err(invalid("scenario.step", format!("must be > 0, found {step}")));
    }
    if stop_time <= LATE_WINDOW {
        return Err(invalid(
            "scenario.stop_time",
            format!(
                "must be longer than {LATE_WINDOW} s (settling is judged on the last {LATE_WINDOW} s), found {stop_time}"
            ),
        ));
    }
    let steps_f = stop_time / step;
    let steps = steps_f.round() as usize;
    if (steps_f - steps as f64).abs() > 1e-6 * steps_f.max(1.0) {
        return Err(invalid(
            "scenario.step",
            format!("{step} s does not divide stop_time = {stop_time} s into whole steps"),
        ));
    }
    if steps > 100_000_000 {
        return Err(invalid("scenario.step", format!("{steps} steps per run is too many")));
    }
    Ok((stop_time, step, steps))
}

/// Two entries for one FMU variable (a scenario start state and its plant parameter, say).
fn check_one_entry_per_variable(entries: &[Entry]) -> Result<(), SpecError> {
    for (i, a) in entries.iter().enumerate() {
        for b in &entries[..i] {
            if let (Target::Var { component: ca, var: va, .. }, Target::Var { component: cb, var: vb, .. }) =
                (&a.target, &b.target)
            {
                if ca == cb && va.name == vb.name {
                    return Err(invalid(
                        &a.field,
                        format!("sets {}.{} which {} sets already", component_word(*ca), va.name, b.field),
                    ));
                }
            }
        }
    }
    Ok(())
}

/// Each `same_as` names a parameter of the same kind that is not itself a `same_as`.
fn check_same_as(entries: &[Entry], models: &Models) -> Result<(), SpecError> {
    for entry in entries {
        let Gen::SameAs(other) = &entry.gen else { continue };
        let field = &entry.field;
        let (comp, name) = other
            .split_once('.')
            .and_then(|(c, n)| match c {
                "plant" => Some((Component::Plant, n)),
                "controller" => Some((Component::Controller, n)),
                _ => None,
            })
            .ok_or_else(|| {
                invalid(&format!("{field}.same_as"), format!("\"{other}\" is not plant.NAME or controller.NAME"))
            })?;
        let var = models.of(comp).var(name).filter(|v| v.causality == "parameter").ok_or_else(|| {
            invalid(&format!("{field}.same_as"), format!("{} has no parameter {name}", models.of(comp).name))
        })?;
        let Target::Var { var: mine, .. } = &entry.target else {
            return Err(invalid(field, "same_as applies to FMU parameters only"));
        };
        if mine.kind != var.kind {
            return Err(invalid(
                &format!("{field}.same_as"),
                format!("{other} is {}, {field} is {}", var.kind.word(), mine.kind.word()),
            ));
        }
        if entry.field == *other {
            return Err(invalid(&format!("{field}.same_as"), "refers to itself"));
        }
        if entries.iter().any(|e| e.field == *other && matches!(e.gen, Gen::SameAs(_))) {
            return Err(invalid(&format!("{field}.same_as"), format!("{other} is itself a same_as")));
        }
    }
    Ok(())
}

/// The friction curve (F0, a, b) that plant.friction_scale multiplies: the plant's start values
/// or the SPEC's single values. With friction_scale the curve may not vary, nor be switched off.
fn friction_base(entries: &[Entry], plant: &Model) -> Result<[f64; 3], SpecError> {
    let mut base = [0.0; 3];
    for (k, n) in FRICTION_CURVE.iter().enumerate() {
        base[k] = plant.var(n).and_then(|v| v.start_number()).unwrap_or(0.0);
    }
    let Some(fs) = entries.iter().find(|e| matches!(e.target, Target::FrictionScale)) else { return Ok(base) };
    for e in entries {
        let Target::Var { component: Component::Plant, var, .. } = &e.target else { continue };
        if let Some(k) = FRICTION_CURVE.iter().position(|n| *n == var.name) {
            match &e.gen {
                Gen::Values(v) if v.len() == 1 => base[k] = v[0].number(),
                _ => {
                    return Err(invalid(
                        &e.field,
                        format!("cannot vary together with {} (which multiplies it); give it a single value", fs.field),
                    ))
                }
            }
        }
        let none = matches!(&e.gen, Gen::Values(v) if v.iter().any(|x| x.number() == 0.0));
        if var.name == "friction_model" && none {
            return Err(invalid(
                &e.field,
                format!("{} needs the paper friction curve; remove {} or set it to \"paper\"", fs.field, e.field),
            ));
        }
    }
    Ok(base)
}

/// `[metrics]`: the metrics recorded (in column order, each once) and the rail limit.
fn metrics(me: &MetricsTable) -> Result<(Vec<&'static str>, Option<f64>), SpecError> {
    let record = match &me.record {
        None => METRICS.to_vec(),
        Some(list) => {
            let mut out = Vec::new();
            for (i, s) in list.iter().enumerate() {
                let known = METRICS.iter().find(|k| **k == s).ok_or_else(|| {
                    invalid(
                        &format!("metrics.record[{i}]"),
                        format!("unknown metric \"{s}\"{} (known: {})", suggest(s, METRICS), METRICS.join(", ")),
                    )
                })?;
                out.push(*known);
            }
            METRICS.iter().copied().filter(|m| out.contains(m)).collect()
        }
    };
    let x_limit = me.x_limit.map(|x| finite(x, "metrics.x_limit")).transpose()?;
    if let Some(x) = x_limit.filter(|x| *x <= 0.0) {
        return Err(invalid("metrics.x_limit", format!("must be > 0, found {x}")));
    }
    Ok((record, x_limit))
}

/// `[report] map`: two different varied entries, the axes of the stability maps.
fn report_map(re: &ReportTable, entries: &[Entry]) -> Result<Option<(String, String)>, SpecError> {
    let Some(map) = &re.map else { return Ok(None) };
    let [x, y] = &map[..] else {
        return Err(invalid("report.map", "expected two parameter names, [\"plant.X\", \"plant.Y\"]"));
    };
    for (i, f) in [x, y].into_iter().enumerate() {
        match entries.iter().find(|e| e.field == *f) {
            Some(e) if e.varies() => {}
            Some(_) => return Err(invalid(&format!("report.map[{i}]"), format!("{f} is not varied by the sweep"))),
            None => {
                return Err(invalid(
                    &format!("report.map[{i}]"),
                    format!(
                        "{f} is not a parameter of the sweep{}",
                        suggest(f, entries.iter().map(|e| e.field.as_str()))
                    ),
                ))
            }
        }
    }
    if x == y {
        return Err(invalid("report.map", "the two axes are the same"));
    }
    Ok(Some((x.clone(), y.clone())))
}
