//! What `ipc identify` writes: result.json (the contract fields and every candidate), the plant
//! FMU's start values (start_values.json, parameters.ssv), and report.html with its plots.

use crate::{long_replay, Identification};
use ipc_report::format::sig;
use ipc_report::plot::{line_svg, scatter_svg, BLACK, BLUE, RED};
use serde_json::json;
use std::fmt::Write as _;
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

/// The report's section on lack of fit, proposals and identifiability.
fn beyond_catalogue_html(id: &Identification) -> String {
    let mut h = String::from("<h2>Lack of fit</h2>");
    let _ = write!(h, "<p><b>{}</b></p>", crate::lack_of_fit::sentence(id.unexplained.as_ref(), id.level));
    if let Some(u) = &id.unexplained {
        h.push_str(
            "<table><tr><th>remaining residual follows</th><th>correlation</th><th>z (effective sample size)</th></tr>",
        );
        for f in &u.details {
            let _ = write!(h, "<tr><td>{f}</td><td>{:+.3}</td><td>{:+.1}</td></tr>", f.correlation, f.z);
        }
        let _ = write!(h, "</table><p>A signal is named when |z| &gt; {}.</p>", crate::lack_of_fit::Z_LIMIT);
    }
    if !id.confounded.is_empty() {
        let _ = write!(h, "<h2>Identifiability</h2><p>{}</p>", crate::identifiability::sentence(&id.confounded));
    }
    h.push_str("<h2>Proposals from the residual</h2><p>Sparse regression (thresholded least squares) of the force and torque the measured motion needs beyond each round's model, on named terms; proposed effects are tried first and jointly, then confirmed by the fit and the held-out test.</p><ul>");
    for (r, p) in id.proposals.iter().enumerate() {
        let terms: Vec<String> = p.terms.iter().map(|t| format!("{} ({}, t = {:.1})", t.term, t.effect, t.t)).collect();
        let _ = write!(
            h,
            "<li>Round {}: {}</li>",
            r + 1,
            if terms.is_empty() { "nothing proposed".to_string() } else { terms.join("; ") }
        );
    }
    h.push_str("</ul>");
    h
}

fn finite(x: f64) -> serde_json::Value {
    if x.is_finite() {
        json!(x)
    } else {
        serde_json::Value::Null
    }
}

/// The whole page: findings, plots, rounds, the extended model, then the input's episodes
/// (`scores` and the reader's `notes`) at the end.
pub fn report_html(
    id: &Identification,
    fmu: Option<&FmuCheck>,
    elapsed: f64,
    scores: &[EpisodeScore],
    notes: &[crate::data::Note],
) -> String {
    let exp = &id.experiment;
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>ipc identify</title>\
         <style>body{{font-family:sans-serif;max-width:70em;margin:2em auto;line-height:1.4}}\
         table{{border-collapse:collapse}}td,th{{border:1px solid #bbb;padding:.2em .5em;text-align:right}}\
         th{{background:#eee}} td:first-child{{text-align:left}}td{{white-space:nowrap}}td.wrap{{white-space:normal}}\
         td.params{{white-space:normal;text-align:left;min-width:24em}}\
         .scroll{{overflow-x:auto;max-width:100%}}</style></head><body>"
    );
    let _ = write!(h, "<h1>Model identification</h1>");
    let _ = write!(
        h,
        "<p><b>Cause: {}</b>. Held-out prediction RMSE {} (nominal) &rarr; {} (extended) times the measurement \
         noise: gain {}. Angle: {}&deg; &rarr; {}&deg; RMS ({} &rarr; {} rad){}.</p>",
        id.cause(),
        sig(id.rmse_nominal, 4),
        sig(id.rmse_extended, 4),
        sig(id.rmse_nominal / id.rmse_extended, 3),
        sig(id.channel_rmse_nominal.0.to_degrees(), 3),
        sig(id.channel_rmse_extended.0.to_degrees(), 3),
        sig(id.channel_rmse_nominal.0, 3),
        sig(id.channel_rmse_extended.0, 3),
        match (id.channel_rmse_nominal.1, id.channel_rmse_extended.1) {
            (Some(a), Some(b)) => format!("; cart position {} &rarr; {} mm RMS", sig(a * 1e3, 3), sig(b * 1e3, 3)),
            _ => String::new(),
        }
    );
    let fitted = fitted_parameters(id);
    if !fitted.is_empty() {
        h.push_str(
            "<h2>Fitted parameters</h2><table><tr><th>effect</th><th>parameter</th><th>value</th>\
             <th>95 % interval</th><th>unit</th></tr>",
        );
        for p in fitted {
            let _ = write!(
                h,
                "<tr><td>{}</td><td>{}</td><td>{}</td><td>[{}, {}]</td><td>{}</td></tr>",
                p.effect,
                p.name,
                sig(p.value, 4),
                sig(p.ci95.0, 4),
                sig(p.ci95.1, 4),
                p.unit
            );
        }
        h.push_str("</table>");
    }
    h.push_str(&beyond_catalogue_html(id));
    let _ = write!(h, "<h2>What the nominal model gets wrong</h2><p>{}</p>", id.statement);
    let _ = write!(
        h,
        "<p>Error measure: multiple shooting. The record ({} samples, {:.1} s) is cut into {} windows of {} s; \
         each is simulated from its start state with the measured force held between samples. The start state is \
         a free unknown of each window, fitted for each model to the window's own samples, the start sample \
         included (first guess: a local quadratic fit, or velocities from the velocity columns), jointly with \
         the parameters on the training windows; the lack-of-fit level counts the start states' degrees of \
         freedom. Residuals are in units of each channel's measurement noise (estimated from the data: theta \
         {:.3e} rad, x {}). Effects are fitted on the training windows and judged on the held-out ones ({}): the \
         gain is the geometric mean over the held-out windows of the RMSE ratio, tested window by window (one-sided \
         t test of the log ratios, Bonferroni over the round's candidates). Intervals are 95 % (the larger of the \
         classical and the window-jackknife variance, Student's t).{}</p>",
        exp.data.time.len(),
        exp.data.time.last().unwrap() - exp.data.time[0],
        exp.windows.len(),
        id.horizon,
        exp.theta_scale,
        if exp.data.x.is_some() { format!("{:.3e} m", exp.x_scale) } else { "not measured".to_string() },
        held_out_text(id),
        if exp.cart_fixed { " No x column: the cart is taken as fixed." } else { "" }
    );
    // Plot 1: a few held-out windows, measured vs nominal vs extended.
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
    let _ = write!(
        h,
        "<h2>Measured and simulated</h2>{}",
        line_svg(
            "theta over the first held-out windows",
            "t [s]",
            "theta [deg]",
            // The measurement drawn first: the extended model that matches it stays visible on top.
            &[("measured", BLACK, measured), ("nominal", RED, nominal), ("extended", BLUE, extended)]
        )
    );
    if let Some(e) = crate::describe::free_swing_episode(exp).map(|k| exp.data.episodes()[k].clone()) {
        if let (Some((t, a)), Some((_, b))) = (long_replay(exp, &id.nominal), long_replay(exp, &id.extended)) {
            let m: Vec<(f64, f64)> = exp.data.time[e.start..e.end]
                .iter()
                .zip(&exp.data.theta[e.start..e.end])
                .step_by(10)
                .map(|(a, b)| (*a, b.to_degrees()))
                .collect();
            let _ = write!(
                h,
                "{}",
                line_svg(
                    "the free-swing episode replayed from its first state (stable hanging pendulum)",
                    "t [s]",
                    "theta [deg]",
                    &[
                        ("measured", BLACK, m),
                        ("nominal", RED, t.iter().copied().zip(a.iter().map(|v| v.to_degrees())).collect()),
                        ("extended", BLUE, t.iter().copied().zip(b.iter().map(|v| v.to_degrees())).collect())
                    ]
                )
            );
        }
    }
    // Plot 2: residual RMS per window over time.
    let per_window = |cfg| exp.window_mse(cfg, &(0..exp.windows.len()).collect::<Vec<_>>());
    if let (Some(a), Some(b)) = (per_window(&id.nominal), per_window(&id.extended)) {
        let t: Vec<f64> = exp.windows.iter().map(|w| exp.data.time[w.start]).collect();
        let _ = write!(
            h,
            "<h2>Residuals over time</h2>{}",
            line_svg(
                "RMS normalised residual per window",
                "window start [s]",
                "RMS residual",
                &[
                    ("nominal", RED, t.iter().copied().zip(a.iter().map(|m| m.sqrt())).collect()),
                    ("extended", BLUE, t.iter().copied().zip(b.iter().map(|m| m.sqrt())).collect())
                ]
            )
        );
    }
    // Plot 3: residual against the states (nominal model).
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
    let _ = write!(
        h,
        "<h2>Residuals against the state (nominal model, held-out windows)</h2>{}{}",
        scatter_svg("angle residual vs measured angular rate", "theta_dot [deg/s]", "residual [deg]", &vs_rate),
        scatter_svg("angle residual vs measured angle", "theta [deg]", "residual [deg]", &vs_angle)
    );
    // Tables.
    for (r, round) in id.rounds.iter().enumerate() {
        let _ = write!(
            h,
            "<h2>Round {}: candidates {}</h2><div class=\"scroll\"><table><tr><th>effect</th><th>gain</th><th>p</th>\
             <th>penalised score</th><th>significant</th><th>fitted parameters (95 % CI)</th></tr>",
            r + 1,
            if r == 0 {
                "against the nominal model".to_string()
            } else {
                format!("on top of {}", id.accepted[r - 1].effect.name)
            }
        );
        for c in round {
            let params = c
                .fit
                .as_ref()
                .filter(|_| c.identifiable)
                .map(|f| {
                    (0..f.names.len())
                        .map(|i| {
                            format!(
                                "{} = {} [{}, {}] {}",
                                f.names[i],
                                sig(f.values[i], 4),
                                sig(f.ci95[i].0, 4),
                                sig(f.ci95[i].1, 4),
                                unit_of(f.names[i])
                            )
                        })
                        .collect::<Vec<_>>()
                        .join("<br>")
                })
                .unwrap_or_else(|| {
                    if let Some(decrease) = c.screened {
                        format!("not fitted: its best scanned value lowers the training error by {:.2} %", 100.0 * decrease)
                    } else if c.fit.is_some() {
                        "not identifiable (an interval is unbounded or reaches zero for a positive quantity)".into()
                    } else {
                        "fit failed".into()
                    }
                });
            let _ = write!(
                h,
                "<tr><td class=\"wrap\">{}</td><td>{:.3}</td><td>{:.1e}</td><td>{:.1}</td><td>{}</td><td class=\"params\">{}</td></tr>",
                // A joint effect's long name breaks after each '+', not the parameters' column.
                c.effect.parts().iter().map(|e| e.name).collect::<Vec<_>>().join("+<wbr>"),
                c.gain,
                c.p_value,
                c.score,
                if c.significant { "yes" } else { "no" },
                params
            );
        }
        h.push_str("</table></div>");
    }
    if !id.skipped.is_empty() {
        h.push_str("<h2>Not tried</h2><ul>");
        for (n, why) in &id.skipped {
            let _ = write!(h, "<li><code>{n}</code>: {why}</li>");
        }
        h.push_str("</ul>");
    }
    let _ = write!(
        h,
        "<h2>Extended model</h2><p>Plant FMU start values (also in <code>start_values.json</code> and the SSP \
         parameter set <code>parameters.ssv</code>):</p><pre>{}</pre>",
        serde_json::to_string_pretty(&start_values(id)).unwrap()
    );
    if !id.episode_offsets.is_empty() {
        h.push_str(
            "<h2>Sensor zeros per episode</h2><p>Nuisance parameters of each episode, fitted with the shared physics \
             held; an FMU run of one episode takes its zero as <code>theta_sensor_offset</code>.</p><table><tr>\
             <th>episode</th><th>angle zero [rad]</th><th>95 % interval</th><th>cart zero [mm]</th><th>windows</th></tr>",
        );
        for o in &id.episode_offsets {
            let cart = o.x.map_or("-".to_string(), |(x, (lo, hi))| format!("{:.3} [{:.3}, {:.3}]", 1e3 * x, 1e3 * lo, 1e3 * hi));
            let _ = write!(
                h,
                "<tr><td>{}</td><td>{:.5}</td><td>[{:.5}, {:.5}]</td><td>{cart}</td><td>{}{}</td></tr>",
                ipc_report::doc::escape(&o.name),
                o.theta,
                o.theta_ci95.0,
                o.theta_ci95.1,
                o.windows,
                if o.from_held_out { " (held out)" } else { "" }
            );
        }
        h.push_str("</table>");
    }
    if let Some(f) = fmu {
        let _ = write!(
            h,
            "<p>Re-simulated with the plant FMU itself (<code>{}</code>) on the {} held-out windows: angle RMSE \
             {:.5} rad (the identification's own model: {:.5} rad).</p>",
            f.path.display(),
            f.windows,
            f.rmse_theta,
            f.rmse_theta_internal
        );
    }
    let _ = write!(
        h,
        "<p>Selection rule: an effect is named only if its held-out RMSE gain is at least 1.1, it improves \
         the held-out error significantly (one-sided Student t test over the held-out windows of the log ratio of \
         the two models' mean squared errors, p &lt; {alpha} divided by the candidates of the round that reach the \
         gain) and it lowers the penalised score n ln(MSE) + k ln(n), n the held-out samples' worth in independent \
         ones. {stop}. Confidence intervals: Student t with the larger of the classical variance and the \
         window jackknife (windows as clusters), the start states profiled out. Identification took \
         {elapsed:.2} s.</p>",
        alpha = id.options.alpha,
        stop = id.stop,
    );
    h.push_str(&episodes_html(id, scores, notes));
    h.push_str("</body></html>");
    h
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

/// The HTML section on the input: the episodes with their scores, the reader's notes, and the
/// extended model's parameters with units.
fn episodes_html(id: &Identification, scores: &[EpisodeScore], notes: &[crate::data::Note]) -> String {
    let mut h = String::from(
        "<h2>Episodes</h2><p>Parameters are shared; each episode has its own windows and start states. \
         RMSE over all of an episode's windows.</p><table><tr><th>episode</th><th>samples</th><th>duration [s]</th>\
         <th>windows (held out)</th><th>angle RMSE nominal &rarr; extended [deg]</th>\
         <th>position RMSE nominal &rarr; extended [mm]</th></tr>",
    );
    let fmt_deg = |v: Option<f64>| v.map_or("&ndash;".to_string(), |v| sig(v.to_degrees(), 3));
    let fmt_mm = |v: Option<f64>| v.map_or("&ndash;".to_string(), |v| sig(v * 1e3, 3));
    for s in scores {
        let (theta, x) = if s.windows == 0 {
            (left_out_reason(id.horizon), String::new())
        } else {
            (
                format!("{} &rarr; {}", fmt_deg(s.nominal.map(|c| c.0)), fmt_deg(s.extended.map(|c| c.0))),
                format!("{} &rarr; {}", fmt_mm(s.nominal.and_then(|c| c.1)), fmt_mm(s.extended.and_then(|c| c.1))),
            )
        };
        let _ = write!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{:.2}</td><td>{} ({})</td><td>{theta}</td><td>{x}</td></tr>",
            ipc_report::doc::escape(&s.name),
            s.samples,
            s.duration,
            s.windows,
            s.held_out
        );
    }
    h.push_str("</table>");
    if !notes.is_empty() {
        h.push_str("<h3>What the reader did</h3><ul>");
        for n in notes {
            let _ = write!(h, "<li>{}</li>", ipc_report::doc::escape(&n.to_string()));
        }
        h.push_str("</ul>");
    }
    h.push_str(
        "<h3>Plant FMU start values of the extended model</h3><table><tr><th>variable</th><th>value</th>\
         <th>unit</th></tr>",
    );
    for (name, value) in fmu_values(id) {
        let _ = write!(h, "<tr><td>{name}</td><td>{value}</td><td>{}</td></tr>", unit_of(&name));
    }
    h.push_str("</table>");
    h
}

