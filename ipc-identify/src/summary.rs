//! What `ipc identify` prints in the terminal: the input as read, and the result (cause,
//! parameters with units and intervals, errors in rad and m, per episode).

use crate::data::{Note, Record};
use crate::report::{fitted_parameters, EpisodeScore, FmuCheck};
use crate::Identification;
use ipc_report::format::sig;
use std::fmt::Write;

/// What was read: files, episodes, samples and what the reader did to them.
pub fn input(files: usize, record: &Record) -> String {
    let mut out = String::new();
    // One line of the summary (writing to a String cannot fail).
    macro_rules! w { ($($t:tt)*) => {{ let _ = writeln!(out, $($t)*); }} }
    let d = &record.data;
    w!(
        "read {} file{}: {} episode{}, {} samples, median interval {:.4} s, signals: time, theta{}",
        files,
        if files == 1 { "" } else { "s" },
        d.episodes().len(),
        if d.episodes().len() == 1 { "" } else { "s" },
        d.time.len(),
        record.median_interval,
        [
            ("x", d.x.is_some()),
            ("F", d.force.is_some()),
            ("x_dot", d.x_dot.is_some()),
            ("theta_dot", d.theta_dot.is_some())
        ]
        .iter()
        .filter(|s| s.1)
        .map(|s| format!(", {}", s.0))
        .collect::<String>()
    );
    // Splits and left-out episodes one by one; the frequent bridged gaps and unwrapped angles
    // counted (each is listed in report.html).
    let mut bridged = Vec::new();
    let mut unwrapped = (0, 0);
    for n in &record.notes {
        match n {
            Note::GapBridged { episode, row, .. } => bridged.push(format!("{episode} row {row}")),
            Note::Unwrapped { jumps, .. } => unwrapped = (unwrapped.0 + 1, unwrapped.1 + jumps),
            n => w!("  {n}"),
        }
    }
    if !bridged.is_empty() {
        let shown: Vec<&str> = bridged.iter().take(4).map(String::as_str).collect();
        let more = if bridged.len() > 4 { format!(", {} more", bridged.len() - 4) } else { String::new() };
        w!(
            "  {} short gap{} (samples missing) bridged, the input held: {}{more}",
            bridged.len(),
            if bridged.len() == 1 { "" } else { "s" },
            shown.join(", ")
        );
    }
    if unwrapped.0 > 0 {
        w!(
            "  angle unwrapped (2 pi jumps of a logger's wrapped angle): {} jumps in {} episode{}",
            unwrapped.1,
            unwrapped.0,
            if unwrapped.0 == 1 { "" } else { "s" }
        );
    }
    out
}

/// The result in the terminal: cause, effects with values, units and intervals, the errors in
/// rad and m (held out and per episode).
pub fn result(id: &Identification, scores: &[EpisodeScore], fmu: Option<&FmuCheck>, elapsed: f64) -> String {
    let mut out = String::new();
    // One line of the summary (writing to a String cannot fail).
    macro_rules! w { ($($t:tt)*) => {{ let _ = writeln!(out, $($t)*); }} }
    // What is still unexplained comes first, as in the statement and the report.
    match &id.unexplained {
        Some(u) => w!(
            "still unexplained: the final model's held-out residual is {} times the measurement noise{}",
            sig(u.level, 3),
            if u.correlates_with.is_empty() {
                String::new()
            } else {
                format!("; it follows: {}", u.correlates_with.join(", "))
            }
        ),
        None => w!("the final model's held-out residual is at the measurement-noise level"),
    }
    w!("cause: {}", id.cause());
    for p in fitted_parameters(id) {
        // "1" is the table's unit of a dimensionless ratio.
        let unit = if p.unit == "1" { String::new() } else { format!(" {}", p.unit) };
        w!(
            "  {}: {} = {}{unit} (95 % CI {} .. {})",
            p.effect,
            p.name,
            sig(p.value, 4),
            sig(p.ci95.0, 4),
            sig(p.ci95.1, 4)
        );
    }
    let (tn, xn) = id.channel_rmse_nominal;
    let (te, xe) = id.channel_rmse_extended;
    let x = match (xn, xe) {
        (Some(a), Some(b)) => format!(", cart position {} -> {} m", sig(a, 3), sig(b, 3)),
        _ => String::new(),
    };
    w!(
        "held-out {} s predictions ({} windows): angle {} -> {} rad RMS{x}; gain {} (RMSE in noise units {} -> {})",
        id.horizon,
        id.validation.len(),
        sig(tn, 3),
        sig(te, 3),
        sig(id.rmse_nominal / id.rmse_extended, 3),
        sig(id.rmse_nominal, 4),
        sig(id.rmse_extended, 4)
    );
    if let Some(f) = fmu {
        w!("  the plant FMU itself on the held-out windows: angle {} rad RMS", sig(f.rmse_theta, 3));
    }
    if scores.len() > 1 {
        w!("per episode (all its windows; angle rad, cart position m; nominal -> extended):");
        let width = scores.iter().map(|s| s.name.len()).max().unwrap_or(0);
        for s in scores {
            let line = match (s.nominal, s.extended) {
                _ if s.windows == 0 => {
                    format!("no window: shorter than one {} s window (plus the start-state fit), left out", id.horizon)
                }
                (Some((tn, xn)), Some((te, xe))) => format!(
                    "{} windows ({} held out): angle {tn:.4} -> {te:.4}{}",
                    s.windows,
                    s.held_out,
                    match (xn, xe) {
                        (Some(a), Some(b)) => format!(", position {a:.4} -> {b:.4}"),
                        _ => String::new(),
                    }
                ),
                _ => format!("{} windows: the model cannot be simulated there", s.windows),
            };
            w!("  {:width$}  {line}", s.name);
        }
    }
    w!("identification took {elapsed:.2} s");
    out
}
