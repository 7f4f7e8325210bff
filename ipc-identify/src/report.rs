//! What `ipc identify` writes: result.json (the contract fields and every candidate), the plant
//! FMU's start values (start_values.json, parameters.ssv), and report.html with its plots. The
//! page is an [`ipc_report::Doc`]: its layout, number formats and escaping are ipc-report's.

use crate::{long_replay, Candidate, Identification};
use ipc_report::doc::{Align, Cell, Table};
use ipc_report::format::{exact, short, sig, signed};
use ipc_report::plot::{line_svg, scatter_svg, BLACK, BLUE, RED};
use ipc_report::Doc;
use serde_json::json;
use std::path::PathBuf;

/// Extended model's parameters as plant-FMU start values.
pub fn fmu_values(id: &Identification) -> Vec<(String, f64)> {
    id.extended.fmu_parameters(id.experiment.cart_fixed)
}

pub fn is_boolean(name: &str) -> bool {
    name == "cart_fixed"
}

pub fn start_values(id: &Identification) -> serde_json::Value {
    let mut m = serde_json::Map::new();
    for (k, v) in fmu_values(id) {
        let value = if is_boolean(&k) {
            json!(v != 0.0)
        } else if k == "friction_model" {
            json!(v as i64)
        } else {
            json!(v)
        };
        m.insert(k, value);
    }
    serde_json::Value::Object(m)
}

/// What the plant FMU itself predicts with the extended parameters on the held-out windows.
pub struct FmuCheck {
    pub path: PathBuf,
    pub rmse_theta: f64,
    pub rmse_theta_internal: f64,
    pub windows: usize,
}

pub fn result_json(id: &Identification, fmu: Option<&FmuCheck>, elapsed: f64) -> serde_json::Value {
    // Values and intervals from the final joint fit (every accepted effect refitted together).
    let last = id.accepted.last().map(|a| &a.fit);
    let effects: Vec<serde_json::Value> = id
        .accepted
        .iter()
        .map(|a| {
            let f = last.unwrap();
            let own: Vec<usize> =
                (0..f.names.len()).filter(|&i| a.effect.params.iter().any(|p| p.name == f.names[i])).collect();
            let params: serde_json::Map<String, serde_json::Value> =
                own.iter().map(|&i| (f.names[i].to_string(), json!(f.values[i]))).collect();
            let ci: serde_json::Map<String, serde_json::Value> =
                own.iter().map(|&i| (f.names[i].to_string(), json!([f.ci95[i].0, f.ci95[i].1]))).collect();
            json!({ "name": a.effect.name, "description": a.effect.description, "parameters": params, "ci95": ci, "gain": a.gain,
                    "identifiable": a.identifiable })
        })
        .collect();
    let candidates: Vec<serde_json::Value> = id
        .rounds
        .iter()
        .enumerate()
        .flat_map(|(r, round)| {
            round.iter().map(move |c| {
                json!({ "round": r + 1, "name": c.effect.to_string(), "gain": finite(c.gain), "p_value": c.p_value,
                        "score": finite(c.score), "significant": c.significant, "identifiable": c.identifiable, "confounded": c.confounded,
                        "held_out_windows": c.comparison.map(|c| c.windows), "windows_better": c.comparison.map(|c| c.better),
                        "screened_decrease": c.screened })
            })
        })
        .collect();
    json!({
        "cause": id.cause(),
        "effects": effects,
        "validation": {
            "rmse_nominal": id.rmse_nominal,
            "rmse_extended": id.rmse_extended,
            "level": id.level,
            "gain": id.rmse_nominal / id.rmse_extended,
            "rmse_theta_nominal_rad": id.channel_rmse_nominal.0,
            "rmse_theta_extended_rad": id.channel_rmse_extended.0,
            "rmse_x_nominal_m": id.channel_rmse_nominal.1,
            "rmse_x_extended_m": id.channel_rmse_extended.1,
            "measure": format!("RMSE of the residuals of {} s predictions (multiple shooting, each window's start state estimated for the model from its own samples), each channel in units of its measurement noise (theta {:.3e} rad{}); held-out windows: {} ({} of {})", id.horizon, id.experiment.theta_scale, if id.experiment.data.x.is_some() { format!(", x {:.3e} m", id.experiment.x_scale) } else { String::new() }, held_out_text(id), id.validation.len(), id.experiment.windows.len()),
            "fmu_rmse_theta_rad": fmu.map(|f| f.rmse_theta),
        },
        "fmu_parameters": start_values(id),
        "statement": id.statement,
        "stop_reason": id.stop.to_string(),
        "stop": id.stop.json(),
        "unexplained": unexplained_json(id),
        "identifiability": id.confounded.iter().map(|c| json!({
            "parameters": [c.parameters.0, c.parameters.1], "correlation": c.correlation,
            "determined": c.determined, "separate_by": c.separate_by })).collect::<Vec<_>>(),
        "proposals": id.proposals.iter().enumerate().map(|(r, p)| json!({
            "round": r + 1, "effects": p.effects,
            "terms": p.terms.iter().map(|t| json!({"term": t.term, "effect": t.effect, "coefficient": t.coefficient, "t": t.t})).collect::<Vec<_>>() })).collect::<Vec<_>>(),
        "candidates": candidates,
        "episode_offsets": id.episode_offsets.iter().map(|o| json!({
            "episode": o.name, "theta_sensor_offset_rad": o.theta, "theta_ci95": [o.theta_ci95.0, o.theta_ci95.1],
            "x_sensor_offset_m": o.x.map(|x| x.0), "x_ci95": o.x.map(|x| [x.1 .0, x.1 .1]),
            "windows": o.windows, "from_held_out": o.from_held_out })).collect::<Vec<_>>(),
        "skipped": id.skipped.iter().map(|(n, why)| json!({"name": n, "reason": why.to_string()})).collect::<Vec<_>>(),
        "seconds": elapsed,
    })
}

/// Which windows are held out, in words.
fn held_out_text(id: &Identification) -> &'static str {
    if id.held_out_episodes {
        "those of every second episode, never seen by the fit"
    } else {
        "every second one"
    }
}

/// `{"level": held-out RMSE in noise units, "correlates_with": [...]}`, or null when the final
/// model's residual is at the noise level and free of structure.
pub fn unexplained_json(id: &Identification) -> serde_json::Value {
    match &id.unexplained {
        None => serde_json::Value::Null,
        Some(u) => json!({ "level": u.level,
                           "correlates_with": u.correlates_with.iter().map(|f| f.to_string()).collect::<Vec<_>>(),
                           "findings": u.correlates_with.iter().map(|f| f.json()).collect::<Vec<_>>() }),
    }
}

fn finite(x: f64) -> serde_json::Value {
    if x.is_finite() {
        json!(x)
    } else {
        serde_json::Value::Null
    }
}

/// The whole page: the cause and the fitted parameters first, what is still unexplained, the
/// plots, each round's candidates, the extended model, then the input's episodes (`scores` and
/// the reader's `notes`) at the end.
pub fn report_html(
    id: &Identification,
    fmu: Option<&FmuCheck>,
    elapsed: f64,
    scores: &[EpisodeScore],
    notes: &[crate::data::Note],
) -> String {
    let mut d = Doc { title: "Model identification".into(), ..Default::default() };
    d.p(format!(
        "**Cause: {}**. Held-out prediction RMSE {} (nominal) → {} (extended) times the measurement noise: gain {} \
         (the lack-of-fit level below, {}, is the same residual with the start states' degrees of freedom counted). \
         Angle: {}° → {}° RMS ({} → {} rad){}.",
        id.cause(),
        sig(id.rmse_nominal, 4),
        sig(id.rmse_extended, 4),
        sig(id.rmse_nominal / id.rmse_extended, 3),
        sig(id.level, 4),
        sig(id.channel_rmse_nominal.0.to_degrees(), 3),
        sig(id.channel_rmse_extended.0.to_degrees(), 3),
        sig(id.channel_rmse_nominal.0, 3),
        sig(id.channel_rmse_extended.0, 3),
        match (id.channel_rmse_nominal.1, id.channel_rmse_extended.1) {
            (Some(a), Some(b)) => format!("; cart position {} → {} mm RMS", sig(a * 1e3, 3), sig(b * 1e3, 3)),
            _ => String::new(),
        }
    ));
    fitted_section(&mut d, id);
    lack_of_fit_section(&mut d, id);
    d.h(2, "What the nominal model gets wrong");
    d.p(&id.statement);
    if id.experiment.cart_fixed {
        d.note("No x column: the cart is taken as fixed.");
    }
    method_details(&mut d, id, elapsed);
    plots_section(&mut d, id);
    for r in 0..id.rounds.len() {
        round_section(&mut d, id, r);
    }
    let mut stop = id.stop.to_string();
    stop[..1].make_ascii_uppercase();
    d.p(format!("**Why the search stopped:** {stop}."));
    if !id.skipped.is_empty() {
        d.h(2, "Not tried");
        d.list(id.skipped.iter().map(|(n, why)| format!("`{n}`: {why}")).collect());
    }
    extended_model_section(&mut d, id);
    if !id.episode_offsets.is_empty() {
        sensor_zeros_section(&mut d, id);
    }
    if let Some(f) = fmu {
        d.p(format!(
            "Re-simulated with the plant FMU itself (`{}`) on the {} held-out windows: angle RMSE {} rad (the \
             identification's own model: {} rad).",
            f.path.display(),
            f.windows,
            sig(f.rmse_theta, 4),
            sig(f.rmse_theta_internal, 4)
        ));
    }
    episodes_section(&mut d, id, scores, notes);
    d.html()
}

/// The accepted effects' parameters from the final joint fit.
fn fitted_section(d: &mut Doc, id: &Identification) {
    let fitted = fitted_parameters(id);
    if fitted.is_empty() {
        return;
    }
    d.h(2, "Fitted parameters");
    // A unit is a word even when it is "1" (a gain).
    let mut t = Table::new(&["effect", "parameter", "value", "95 % interval", "unit"])
        .align(3, Align::Right)
        .align(4, Align::Left);
    for p in fitted {
        t.row(vec![
            Cell::Name(p.effect.into()),
            Cell::Name(p.name.into()),
            sig(p.value, 4).into(),
            interval(p.ci95).into(),
            p.unit.into(),
        ]);
    }
    d.push_table(t);
}

/// `[lo, hi]` in 4 significant digits.
fn interval((lo, hi): (f64, f64)) -> String {
    format!("[{}, {}]", sig(lo, 4), sig(hi, 4))
}

/// What the final model leaves unexplained, what the record does not separate, and what the
/// residual proposed each round.
fn lack_of_fit_section(d: &mut Doc, id: &Identification) {
    d.h(2, "Lack of fit");
    let sentence = crate::lack_of_fit::sentence(id.unexplained.as_ref(), id.level);
    match &id.unexplained {
        // A residual above the noise limits every number of the page: set apart.
        Some(_) => d.warning(format!("**{sentence}**")),
        None => d.p(format!("**{sentence}**")),
    }
    if let Some(u) = &id.unexplained {
        let mut t = Table::new(&["remaining residual follows", "correlation", "z (effective sample size)"]);
        for f in &u.details {
            t.row(vec![f.to_string().into(), signed(f.correlation, 3).into(), signed(f.z, 3).into()]);
        }
        d.push_table(t);
        d.p(format!("A signal is named when |z| > {}.", short(crate::lack_of_fit::Z_LIMIT, 3)));
    }
    if !id.confounded.is_empty() {
        d.h(2, "Identifiability");
        d.p(crate::identifiability::sentence(&id.confounded));
    }
    d.h(2, "Proposals from the residual");
    d.p("Sparse regression (thresholded least squares) of the force and torque the measured motion needs beyond \
         each round's model, on named terms; proposed effects are tried first and jointly, then confirmed by the fit \
         and the held-out test.");
    d.list(
        id.proposals
            .iter()
            .enumerate()
            .map(|(r, p)| {
                let terms: Vec<String> =
                    p.terms.iter().map(|t| format!("{} ({}, t = {})", t.term, t.effect, sig(t.t, 3))).collect();
                let terms = if terms.is_empty() { "nothing proposed".to_string() } else { terms.join("; ") };
                format!("Round {}: {terms}", r + 1)
            })
            .collect(),
    );
}

/// How the error is measured and how effects are chosen: the method, collapsed (the same for
/// every record, with this record's numbers).
fn method_details(d: &mut Doc, id: &Identification, elapsed: f64) {
    let exp = &id.experiment;
    d.details("How the error is measured and effects are chosen", |d| {
        d.p(format!(
            "Error measure: multiple shooting. The record ({} samples, {} s) is cut into {} windows of {} s; each is \
             simulated from its start state with the measured force held between samples. The start state is a free \
             unknown of each window, fitted for each model to the window's own samples, the start sample included \
             (first guess: a local quadratic fit, or velocities from the velocity columns), jointly with the \
             parameters on the training windows; the lack-of-fit level counts the start states' degrees of freedom. \
             Residuals are in units of each channel's measurement noise (estimated from the data: theta {} rad, x \
             {}). Effects are fitted on the training windows and judged on the held-out ones ({}): the gain is the \
             geometric mean over the held-out windows of the RMSE ratio, tested window by window (one-sided t test of \
             the log ratios, Bonferroni over the round's candidates). Intervals are 95 % (the larger of the classical \
             and the window-jackknife variance, Student's t).",
            exp.data.time.len(),
            sig(exp.data.time.last().unwrap() - exp.data.time[0], 3),
            exp.windows.len(),
            id.horizon,
            sig(exp.theta_scale, 4),
            if exp.data.x.is_some() { format!("{} m", sig(exp.x_scale, 4)) } else { "not measured".to_string() },
            held_out_text(id),
        ));
        d.p(format!(
            "Selection rule: an effect is named only if its held-out RMSE gain is at least {}, it improves the \
             held-out error significantly (one-sided Student t test over the held-out windows of the log ratio of the \
             two models' mean squared errors, p < {} divided by the candidates of the round that reach the gain) and \
             it lowers the penalised score n ln(MSE) + k ln(n), n the held-out samples' worth in independent ones. \
             Confidence intervals: Student t with the larger of the classical variance and the window jackknife \
             (windows as clusters), the start states profiled out. Identification took {} s.",
            short(id.options.min_gain, 3),
            short(id.options.alpha, 3),
            sig(elapsed, 3),
        ));
    });
}

/// Measured against simulated angle, and the residuals over time and against the state.
fn plots_section(d: &mut Doc, id: &Identification) {
    let exp = &id.experiment;
    // A few held-out windows, measured vs nominal vs extended.
    let mut measured = Vec::new();
    let mut nominal = Vec::new();
    let mut extended = Vec::new();
    for &wi in id.validation.iter().take(3) {
        if let (Some(a), Some(b)) = (exp.window_trace(&id.nominal, wi), exp.window_trace(&id.extended, wi)) {
            measured.extend(a.iter().map(|p| (p.0, p.2.to_degrees())));
            nominal.extend(a.iter().map(|p| (p.0, p.1.to_degrees())));
            extended.extend(b.iter().map(|p| (p.0, p.1.to_degrees())));
            // Break the lines between windows.
            for v in [&mut measured, &mut nominal, &mut extended] {
                v.push((f64::NAN, f64::NAN));
            }
        }
    }
    d.h(2, "Measured and simulated");
    d.figure(
        line_svg(
            "theta over the first held-out windows",
            "t [s]",
            "theta [deg]",
            // The measurement drawn first: the extended model that matches it stays visible on top.
            &[("measured", BLACK, measured), ("nominal", RED, nominal), ("extended", BLUE, extended)],
        ),
        "The first three held-out windows, each simulated from its own fitted start state: the measurement \
         (black), the nominal model (red) and the extended one (blue, drawn last: where it matches, it covers the \
         measurement).",
    );
    if let Some(e) = crate::describe::free_swing_episode(exp).map(|k| exp.data.episodes()[k].clone()) {
        if let (Some((t, a)), Some((_, b))) = (long_replay(exp, &id.nominal), long_replay(exp, &id.extended)) {
            let m: Vec<(f64, f64)> = exp.data.time[e.start..e.end]
                .iter()
                .zip(&exp.data.theta[e.start..e.end])
                .step_by(10)
                .map(|(a, b)| (*a, b.to_degrees()))
                .collect();
            d.figure(
                line_svg(
                    "the free-swing episode replayed from its first state (stable hanging pendulum)",
                    "t [s]",
                    "theta [deg]",
                    &[
                        ("measured", BLACK, m),
                        ("nominal", RED, t.iter().copied().zip(a.iter().map(|v| v.to_degrees())).collect()),
                        ("extended", BLUE, t.iter().copied().zip(b.iter().map(|v| v.to_degrees())).collect()),
                    ],
                ),
                "The whole free swing simulated from its first state with no correction on the way: how the swing's \
                 decay and period drift away under each model.",
            );
        }
    }
    // Residual RMS per window over time.
    let per_window = |cfg| exp.window_mse(cfg, &(0..exp.windows.len()).collect::<Vec<_>>());
    if let (Some(a), Some(b)) = (per_window(&id.nominal), per_window(&id.extended)) {
        let t: Vec<f64> = exp.windows.iter().map(|w| exp.data.time[w.start]).collect();
        d.h(2, "Residuals over time");
        d.figure(
            line_svg(
                "RMS normalised residual per window",
                "window start [s]",
                "RMS residual",
                &[
                    ("nominal", RED, t.iter().copied().zip(a.iter().map(|m| m.sqrt())).collect()),
                    ("extended", BLUE, t.iter().copied().zip(b.iter().map(|m| m.sqrt())).collect()),
                ],
            ),
            "Each window's RMS residual in units of the measurement noise (1 is the noise level), training and \
             held-out windows alike.",
        );
    }
    // Residual against the states (nominal model).
    let mut vs_rate = Vec::new();
    let mut vs_angle = Vec::new();
    for &wi in &id.validation {
        if let Some(tr) = exp.window_trace(&id.nominal, wi) {
            let w = &exp.windows[wi];
            for ((_, sim, meas), &k) in tr.iter().zip(&w.samples) {
                let rate = exp.data.theta_dot.as_ref().map(|v| v[k]).unwrap_or_else(|| {
                    let (a, b) = (k.saturating_sub(1), (k + 1).min(exp.data.time.len() - 1));
                    (exp.data.theta[b] - exp.data.theta[a]) / (exp.data.time[b] - exp.data.time[a])
                });
                vs_rate.push((rate.to_degrees(), (sim - meas).to_degrees()));
                vs_angle.push((meas.to_degrees(), (sim - meas).to_degrees()));
            }
        }
    }
    d.h(2, "Residuals against the state (nominal model, held-out windows)");
    d.figure(
        scatter_svg("angle residual vs measured angular rate", "theta_dot [deg/s]", "residual [deg]", &vs_rate),
        "Simulated minus measured angle against the measured angular rate: a pattern here is a rate-dependent \
         effect (damping, friction) the nominal model lacks.",
    );
    d.figure(
        scatter_svg("angle residual vs measured angle", "theta [deg]", "residual [deg]", &vs_angle),
        "The same residual against the measured angle (an angle zero, a length).",
    );
}

/// One round's candidates, best score first.
fn round_section(d: &mut Doc, id: &Identification, r: usize) {
    let base = if r == 0 {
        "against the nominal model".to_string()
    } else {
        // The round's base model: what each round before accepted (a joint proposal as a whole).
        let accepted: Vec<String> = id.rounds[..r]
            .iter()
            .filter_map(|round| round.iter().find(|c| c.significant))
            .map(|c| c.effect.to_string())
            .collect();
        format!("on top of {}", accepted.join(", "))
    };
    d.h(2, format!("Round {}: candidates {base}", r + 1));
    let mut t = Table::new(&["effect", "gain", "p", "penalised score", "significant", "fitted parameters (95 % CI)"])
        .align(0, Align::Left)
        .align(5, Align::Left);
    for c in &id.rounds[r] {
        t.row(vec![
            Cell::Joined {
                parts: c.effect.parts().iter().map(|e| e.name.to_string()).collect(),
                separator: "+".into(),
            },
            sig(c.gain, 3).into(),
            sig(c.p_value, 2).into(),
            sig(c.score, 4).into(),
            (if c.significant {
                "yes"
            } else if c.confounded {
                "no: confounded"
            } else {
                "no"
            })
            .into(),
            candidate_parameters(c),
        ]);
    }
    d.push_table(t);
}

/// A candidate's fitted values, one parameter a line, or why there are none.
fn candidate_parameters(c: &Candidate) -> Cell {
    match c.fit.as_ref().filter(|_| c.identifiable) {
        Some(f) => Cell::Lines(
            (0..f.names.len())
                .map(|i| {
                    format!("{} = {} {} {}", f.names[i], sig(f.values[i], 4), interval(f.ci95[i]), unit_of(f.names[i]))
                })
                .map(|line| line.trim_end().to_string())
                .collect(),
        ),
        None if c.screened.is_some() => format!(
            "not fitted: its best scanned value lowers the training error by {} %",
            sig(100.0 * c.screened.unwrap_or(0.0), 2)
        )
        .into(),
        None if c.fit.is_some() => {
            "not identifiable (an interval is unbounded or reaches zero for a positive quantity)".into()
        }
        None => "fit failed".into(),
    }
}

/// The extended model as plant-FMU start values: a table with units, and the file's content.
fn extended_model_section(d: &mut Doc, id: &Identification) {
    d.h(2, "Extended model");
    d.p("Plant FMU start values (also in `start_values.json` and the SSP parameter set `parameters.ssv`):");
    let mut t = Table::new(&["variable", "value", "unit"]).align(2, Align::Left);
    for (name, value) in fmu_values(id) {
        t.row(vec![Cell::Name(name.clone()), exact(value).into(), unit_of(&name).into()]);
    }
    d.push_table(t);
    d.details("start_values.json", |d| d.pre(serde_json::to_string_pretty(&start_values(id)).unwrap()));
}

/// Each episode's own sensor zeros, when they were accepted.
fn sensor_zeros_section(d: &mut Doc, id: &Identification) {
    d.h(2, "Sensor zeros per episode");
    d.p("Nuisance parameters of each episode, fitted with the shared physics held; an FMU run of one episode takes \
         its zero as `theta_sensor_offset`.");
    let mut t =
        Table::new(&["episode", "angle zero [rad]", "95 % interval", "cart zero [mm] (95 % interval)", "windows"])
            .align(0, Align::Left)
            .align(2, Align::Right)
            .align(3, Align::Right)
            .align(4, Align::Right);
    for o in &id.episode_offsets {
        let cart = o.x.map_or("–".to_string(), |(x, (lo, hi))| {
            format!("{} {}", sig(1e3 * x, 4), interval((1e3 * lo, 1e3 * hi)))
        });
        t.row(vec![
            Cell::Name(o.name.clone()),
            sig(o.theta, 4).into(),
            interval(o.theta_ci95).into(),
            cart.into(),
            format!("{}{}", o.windows, if o.from_held_out { " (held out)" } else { "" }).into(),
        ]);
    }
    d.push_table(t);
}

/// The unit of a model parameter (plant-FMU variable name), as `ipc_physics::parameters` or the
/// sensor model gives it; "" for a name that has none.
pub fn unit_of(name: &str) -> &'static str {
    match name {
        "theta_sensor_offset" => "rad",
        _ => ipc_physics::parameters::parameter(name).map_or("", |p| p.unit),
    }
}

/// One accepted effect's fitted parameter, from the final joint fit: (effect, parameter,
/// value, 95 % interval, unit).
pub struct FittedParameter {
    pub effect: &'static str,
    pub name: &'static str,
    pub value: f64,
    pub ci95: (f64, f64),
    pub unit: &'static str,
}

/// The accepted effects' parameters with values, intervals and units (the final joint fit).
pub fn fitted_parameters(id: &Identification) -> Vec<FittedParameter> {
    let Some(f) = id.accepted.last().map(|a| &a.fit) else { return Vec::new() };
    id.accepted
        .iter()
        .flat_map(|a| {
            (0..f.names.len()).filter(|&i| a.effect.params.iter().any(|p| p.name == f.names[i])).map(|i| {
                FittedParameter {
                    effect: a.effect.name,
                    name: f.names[i],
                    value: f.values[i],
                    ci95: f.ci95[i],
                    unit: unit_of(f.names[i]),
                }
            })
        })
        .collect()
}

/// How well the nominal and the extended model predict one episode of the record.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeScore {
    pub name: String,
    pub samples: usize,
    /// Duration [s].
    pub duration: f64,
    /// Its prediction windows, and how many of them are held out.
    pub windows: usize,
    pub held_out: usize,
    /// RMSE over all its windows, per channel in physical units: (theta [rad], x [m]); `None`
    /// with no window or when the model cannot be simulated there.
    pub nominal: Option<(f64, Option<f64>)>,
    pub extended: Option<(f64, Option<f64>)>,
}

/// Each episode's windows and errors (all of its windows: an episode's share of the held-out
/// windows is too small to score it alone).
pub fn episode_scores(id: &Identification) -> Vec<EpisodeScore> {
    let exp = &id.experiment;
    let d = &exp.data;
    d.episodes()
        .iter()
        .enumerate()
        .map(|(k, e)| {
            let windows: Vec<usize> = (0..exp.windows.len()).filter(|&w| exp.windows[w].segment == k).collect();
            let held_out = windows.iter().filter(|w| id.validation.contains(w)).count();
            let score = |cfg| (!windows.is_empty()).then(|| crate::channel_rmse(exp, cfg, &windows)).flatten();
            EpisodeScore {
                name: e.name.clone(),
                samples: e.end - e.start,
                duration: d.time[e.end - 1] - d.time[e.start],
                windows: windows.len(),
                held_out,
                nominal: score(&id.nominal),
                extended: score(&id.extended),
            }
        })
        .collect()
}

fn channel_json(c: Option<(f64, Option<f64>)>) -> serde_json::Value {
    match c {
        Some((theta, x)) => json!({ "theta_rad": theta, "x_m": x }),
        None => serde_json::Value::Null,
    }
}

/// The record's episodes with their scores, and what the reader did (result.json's
/// "episodes" and "input").
pub fn episodes_json(scores: &[EpisodeScore], notes: &[crate::data::Note], horizon: f64) -> serde_json::Value {
    let episodes: Vec<serde_json::Value> = scores
        .iter()
        .map(|s| {
            json!({
                "name": s.name, "samples": s.samples, "duration_s": s.duration, "windows": s.windows,
                "held_out_windows": s.held_out,
                "rmse_nominal": channel_json(s.nominal), "rmse_extended": channel_json(s.extended),
                "left_out": (s.windows == 0).then(|| left_out_reason(horizon)),
            })
        })
        .collect();
    json!({
        "episodes": episodes,
        "episodes_measure": "RMSE over all of the episode's prediction windows, angle in rad, cart position in m",
        "reader_notes": notes.iter().map(|n| n.to_string()).collect::<Vec<_>>(),
    })
}

fn left_out_reason(horizon: f64) -> String {
    format!("shorter than one {horizon} s prediction window (plus the start-state fit): no window, not used")
}

/// The section on the input: the episodes with their scores and the reader's notes.
fn episodes_section(d: &mut Doc, id: &Identification, scores: &[EpisodeScore], notes: &[crate::data::Note]) {
    d.h(2, "Episodes");
    d.p("Parameters are shared; each episode has its own windows and start states. RMSE over all of an episode's \
         windows.");
    let mut t = Table::new(&[
        "episode",
        "samples",
        "duration [s]",
        "windows (held out)",
        "angle RMSE nominal → extended [deg]",
        "position RMSE nominal → extended [mm]",
    ])
    .align(0, Align::Left)
    .align(3, Align::Right)
    .align(4, Align::Right)
    .align(5, Align::Right);
    let fmt_deg = |v: Option<f64>| v.map_or("–".to_string(), |v| sig(v.to_degrees(), 3));
    let fmt_mm = |v: Option<f64>| v.map_or("–".to_string(), |v| sig(v * 1e3, 3));
    let mut left_out = Vec::new();
    for s in scores {
        let (theta, x) = if s.windows == 0 {
            left_out.push(format!("`{}`", s.name));
            ("left out".to_string(), "left out".to_string())
        } else {
            (
                format!("{} → {}", fmt_deg(s.nominal.map(|c| c.0)), fmt_deg(s.extended.map(|c| c.0))),
                match (s.nominal.and_then(|c| c.1), s.extended.and_then(|c| c.1)) {
                    (None, None) => "not measured".to_string(),
                    (a, b) => format!("{} → {}", fmt_mm(a), fmt_mm(b)),
                },
            )
        };
        t.row(vec![
            Cell::Name(s.name.clone()),
            s.samples.to_string().into(),
            sig(s.duration, 3).into(),
            format!("{} ({})", s.windows, s.held_out).into(),
            theta.into(),
            x.into(),
        ]);
    }
    d.push_table(t);
    if !left_out.is_empty() {
        d.warning(format!("Left out: {}: {}.", left_out.join(", "), left_out_reason(id.horizon)));
    }
    if !notes.is_empty() {
        // One line per bridged gap or unwrapped angle: long for a record of many episodes.
        d.details(format!("What the reader did ({} notes)", notes.len()), |d| {
            d.list(notes.iter().map(|n| n.to_string()).collect());
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{identify, Dataset, EffectSet, Options, Segment, CATALOGUE};

    fn catalogue(name: &str) -> &'static crate::Effect {
        CATALOGUE.iter().find(|e| e.name == name).unwrap()
    }

    /// A hanging swing in two episodes, one named with characters HTML must escape; no effect
    /// tried (the page's layout is the subject), then a joint candidate put into round 1.
    fn identification() -> Identification {
        let time: Vec<f64> = (0..3000).map(|i| i as f64 * 1e-3).collect();
        let theta = time.iter().map(|t| std::f64::consts::PI - 0.3 * (5.0 * t).cos()).collect();
        let segments = vec![
            Segment { name: "swing <a> & b.csv".into(), start: 0, end: 1500 },
            Segment { name: "second.csv".into(), start: 1500, end: 3000 },
        ];
        let data = Dataset { time, theta, segments, ..Default::default() };
        let options = Options { horizon: Some(0.2), max_effects: 0, ..Options::default() };
        let mut id = identify(data, crate::ModelConfig::nominal(), &options).unwrap();
        let joint = EffectSet::joint(&[catalogue("pendulum_length"), catalogue("pivot_viscous_damping")]).unwrap();
        id.rounds = vec![vec![Candidate {
            effect: joint,
            screened: None,
            fit: None,
            rmse: 1.0,
            gain: 1.0,
            p_value: 2.5e-7,
            comparison: None,
            score: -1234.56,
            significant: false,
            identifiable: false,
            confounded: false,
        }]];
        id
    }

    #[test]
    fn the_page_is_one_escaped_document_with_typed_joint_names() {
        let id = identification();
        let scores = episode_scores(&id);
        let html = report_html(&id, None, 1.5, &scores, &[]);
        // The episode's name escaped once, never raw.
        assert!(html.contains("swing &lt;a&gt; &amp; b.csv"), "{html}");
        assert!(!html.contains("swing <a>"));
        // The joint candidate: its parts joined, breaking only after each '+'; its p value whole.
        assert!(html.contains("<td class=\"text\">pendulum_length+<wbr>pivot_viscous_damping</td>"), "{html}");
        assert!(html.contains("<td>2.5e-7</td><td>-1235</td>"), "{html}");
        assert!(html.contains("<h2>Round 1: candidates against the nominal model</h2>"), "{html}");
        // Tables scroll in their own box; the episodes' table is there, after the rounds.
        assert!(html.contains("<div class=\"table\"><table>"), "{html}");
        let (round, episodes) = (html.find("<h2>Round 1").unwrap(), html.find("<h2>Episodes</h2>").unwrap());
        assert!(round < episodes);
        // The stop said in words, and the method collapsed.
        assert!(html.contains("<strong>Why the search stopped:</strong> Stopped at --max-effects 0"), "{html}");
        assert!(html.contains("<details>\n<summary>How the error is measured and effects are chosen</summary>"));
        // result.json names the joint candidate as before the names were typed.
        let json = result_json(&id, None, 1.5);
        assert_eq!(json["candidates"][0]["name"], "pendulum_length+pivot_viscous_damping");
    }
}
