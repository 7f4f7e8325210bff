//! The study's report: one SVG per case (x, θ, F over time, SMC dashed, AFSMC solid),
//! psi_hat.svg, metrics.csv / metrics.json / sensitivity.csv, and report.md / index.html with the
//! verdicts on the paper's claims. Everything is computed in memory; the caller writes the files
//! with [`ipc_report::write_files`].

use super::{claims, Run, SensRun, DEFAULT_DESIGN, LONG_HORIZON, S_SCALES, WIDTHS};
use crate::cases::Value;
use crate::{Case, Metrics, Trace, ALGORITHMS};
use ipc_report::doc::Block;
use ipc_report::format::{csv_field, csv_number, deg, mm, short, sig};
use ipc_report::plot::{self, PlotError};
use ipc_report::Doc;
use serde_json::{json, Value as Json};
use std::path::Path;

const METRIC_HEAD: [&str; 11] = [
    "case",
    "controller",
    "IAE x [m·s]",
    "IAE θ [deg·s]",
    "settling [s]",
    "peak |F| [N]",
    "∫F² dt [N²·s]",
    "chatter TV(F) [N]",
    "stayed up",
    "late |x| [mm]",
    "late |θ| [deg]",
];

fn metric_row(case: &str, controller: &str, m: &Metrics) -> Vec<String> {
    vec![
        format!("`{case}`"),
        controller.to_string(),
        sig(m.iae_x, 3),
        sig(m.iae_theta.to_degrees(), 3),
        claims::settled_cell(m),
        sig(m.peak_force, 3),
        sig(m.effort, 4),
        sig(m.chatter, 4),
        if m.stayed_up { "yes" } else { "no" }.into(),
        mm(m.late_x),
        deg(m.late_theta),
    ]
}

/// A case parameter as a reader wants it: at most 4 significant digits, and the start angles
/// (the FMU takes radians) in degrees, the unit of every angle in the reports.
fn parameter_value(name: &str, x: f64) -> String {
    match name {
        "theta0" => format!("{}°", short(x.to_degrees(), 4)),
        "theta_dot0" => format!("{}°/s", short(x.to_degrees(), 4)),
        _ => short(x, 4),
    }
}

/// One line per claim for the table at the top: the first sentence of the claim's paragraph in
/// `claims` after its verdict word ("**supported** — 2 of 2 controllers settle. ..." gives
/// "2 of 2 controllers settle"), so the table and the section below cannot disagree.
fn claim_reason(claims: &Doc, claim: &str) -> String {
    let para = claims.blocks.iter().skip_while(|b| !matches!(b, Block::Heading(3, t) if t == claim)).find_map(|b| match b {
        Block::Para(t) => Some(t.as_str()),
        _ => None,
    });
    let Some(text) = para else { return "see below".into() };
    let after = text.split_once("** — ").map_or(text, |(_, rest)| rest);
    let first = after.split(". ").next().unwrap_or(after).trim_end_matches('.');
    first.to_string()
}

fn figure_number(paper_ids: &[&str], id: &str) -> Option<usize> {
    paper_ids.iter().position(|p| *p == id).map(|i| i + 3)
}

fn case_svg(case: &Case, runs: &[&Run], figure: Option<usize>) -> Result<String, PlotError> {
    let series = |f: &dyn Fn(&Trace) -> Vec<f64>| -> Vec<plot::Series> {
        runs.iter()
            .map(|r| {
                let smc = r.controller == "SMC";
                plot::Series {
                    label: r.controller.to_string(),
                    color: if smc { plot::SMC_COLOR } else { plot::AFSMC_COLOR },
                    dashed: smc,
                    points: plot::decimate(&r.trace.t, &f(&r.trace), plot::MAX_POINTS),
                }
            })
            .collect()
    };
    let panels = [
        plot::Panel { y_label: "x [m]".into(), series: series(&|t| t.x.clone()) },
        plot::Panel {
            y_label: "θ [deg]".into(),
            series: series(&|t| t.theta.iter().map(|v| v.to_degrees()).collect()),
        },
        plot::Panel { y_label: "F [N]".into(), series: series(&|t| t.force.clone()) },
    ];
    let title = match figure {
        Some(n) => format!("{} (cf. paper Fig. {n})", case.title),
        None => case.title.to_string(),
    };
    plot::panels_svg(&title, case.stop_time, &panels)
}

/// Psi_hat of the runs over [0, t_end]; `marker` draws a vertical grey line at its time with
/// its label in the legend (the start of the window a verdict is judged on).
fn psi_svg(runs: &[&Run], t_end: f64, title: &str, marker: Option<(f64, String)>) -> Result<String, PlotError> {
    let mut series: Vec<plot::Series> = runs
        .iter()
        .enumerate()
        .map(|(i, r)| plot::Series {
            label: r.case.id.to_string(),
            color: plot::CASE_COLORS[i % plot::CASE_COLORS.len()],
            dashed: false,
            points: plot::decimate(&r.trace.t, &r.trace.psi_hat, plot::MAX_POINTS),
        })
        .collect();
    if let Some((at, label)) = marker {
        let values = series.iter().flat_map(|s| s.points.iter().map(|p| p.1)).filter(|v| v.is_finite());
        let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
        if lo <= hi {
            series.push(plot::Series {
                label,
                color: plot::RGBColor(150, 150, 150),
                dashed: false,
                points: vec![(at, lo), (at, hi)],
            });
        }
    }
    let panels = [plot::Panel { y_label: "Psi_hat [m/s²]".into(), series }];
    plot::panels_svg(title, t_end, &panels)
}

fn metrics_csv(runs: &[Run]) -> String {
    let mut o = String::from(
        "case,title,controller,iae_x_m_s,iae_theta_rad_s,settled,settling_time_s,peak_force_n,effort_n2_s,chatter_n,\
         stayed_up,late_x_m,late_theta_rad,saturated_points,psi_hat_final\n",
    );
    for r in runs {
        let m = &r.metrics;
        o += &format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            r.case.id,
            csv_field(r.case.title),
            r.controller,
            csv_number(m.iae_x),
            csv_number(m.iae_theta),
            m.settling_time.is_some(),
            m.settling_time.map(csv_number).unwrap_or_default(),
            csv_number(m.peak_force),
            csv_number(m.effort),
            csv_number(m.chatter),
            m.stayed_up,
            csv_number(m.late_x),
            csv_number(m.late_theta),
            m.saturated_points,
            csv_number(*r.trace.psi_hat.last().unwrap_or(&f64::NAN))
        );
    }
    o
}

fn sensitivity_csv(sens: &[SensRun]) -> String {
    let mut o = String::from(
        "case,afsmc_s_scale,afsmc_width,iae_x_m_s,iae_theta_rad_s,settled,settling_time_s,late_x_m,late_theta_rad,\
         chatter_n,peak_force_n,stayed_up\n",
    );
    for r in sens {
        let m = &r.metrics;
        o += &format!(
            "{},{},{},{},{},{},{},{},{},{},{},{}\n",
            r.case_id,
            r.s_scale,
            r.width,
            csv_number(m.iae_x),
            csv_number(m.iae_theta),
            m.settling_time.is_some(),
            m.settling_time.map(csv_number).unwrap_or_default(),
            csv_number(m.late_x),
            csv_number(m.late_theta),
            csv_number(m.chatter),
            csv_number(m.peak_force),
            m.stayed_up
        );
    }
    o
}


/// A number for JSON: `null` when not finite.
fn json_number(x: f64) -> Json {
    if x.is_finite() {
        json!(x)
    } else {
        Json::Null
    }
}

fn metric_fields(m: &Metrics) -> serde_json::Map<String, Json> {
    let v = json!({
        "iae_x_m_s": json_number(m.iae_x),
        "iae_theta_rad_s": json_number(m.iae_theta),
        "settling_time_s": m.settling_time.map_or(Json::Null, json_number),
        "peak_force_n": json_number(m.peak_force),
        "effort_n2_s": json_number(m.effort),
        "chatter_n": json_number(m.chatter),
        "stayed_up": m.stayed_up,
        "late_x_m": json_number(m.late_x),
        "late_theta_rad": json_number(m.late_theta),
        "saturated_points": m.saturated_points,
    });
    match v {
        Json::Object(map) => map,
        _ => unreachable!("json! of an object literal"),
    }
}

fn metrics_json(runs: &[Run], sens: &[SensRun], long_runs: &[Run], verdicts: &[claims::ClaimResult]) -> String {
    let with = |mut fields: serde_json::Map<String, Json>, extra: Json| {
        if let Json::Object(e) = extra {
            fields.extend(e);
        }
        Json::Object(fields)
    };
    let runs_json: Vec<Json> = runs
        .iter()
        .map(|r| {
            with(
                metric_fields(&r.metrics),
                json!({"case": r.case.id, "title": r.case.title, "controller": r.controller,
                       "psi_hat_final": json_number(*r.trace.psi_hat.last().unwrap_or(&f64::NAN))}),
            )
        })
        .collect();
    let sens_json: Vec<Json> = sens
        .iter()
        .map(|r| {
            with(
                metric_fields(&r.metrics),
                json!({"case": r.case_id, "afsmc_s_scale": json_number(r.s_scale), "afsmc_width": json_number(r.width)}),
            )
        })
        .collect();
    let long_json: Vec<Json> = long_runs
        .iter()
        .filter_map(|l| {
            let paper = runs.iter().find(|r| r.case.id == l.case.id && r.controller == "AFSMC")?;
            let st = claims::psi_stats(paper, l);
            Some(json!({
                "case": l.case.id,
                "horizon_s": json_number(st.long_horizon),
                "psi_hat_paper_end": json_number(st.at_paper_end),
                "psi_hat_long_end": json_number(st.at_long_end),
                "rate_10_20_per_s": json_number(st.rate_long_early),
                "rate_last_10_per_s": json_number(st.rate_long_end),
                "converged": st.converged(),
            }))
        })
        .collect();
    let claims_json: Vec<Json> =
        verdicts.iter().map(|v| json!({"claim": v.claim, "verdict": v.verdict.word()})).collect();
    let doc = json!({
        "settled_definition": {"theta_below_rad": crate::metrics::SETTLED_THETA,
                               "x_below_m": crate::metrics::SETTLED_X, "for_at_least_s": 2},
        "runs": runs_json,
        "afsmc_design_sweep": sens_json,
        "psi_hat_long_horizon": long_json,
        "claims": claims_json,
    });
    let mut text = serde_json::to_string_pretty(&doc).expect("a JSON value serialises");
    text.push('\n');
    text
}

pub type Files = Vec<(String, String)>;

pub fn build_outputs(
    runs: &[Run],
    sens: &[SensRun],
    long_runs: &[Run],
    paper_ids: &[&'static str],
    fmu_dir: &Path,
) -> Result<(Files, Vec<claims::ClaimResult>), PlotError> {
    let mut files: Files = Vec::new();
    let mut cases: Vec<&Case> = Vec::new();
    for r in runs {
        if !cases.iter().any(|c| c.id == r.case.id) {
            cases.push(&r.case);
        }
    }
    let of_case = |id: &str| runs.iter().filter(|r| r.case.id == id).collect::<Vec<_>>();

    let mut d = Doc {
        title: "SMC vs AFSMC on the high-friction inverted pendulum, through the FMUs".into(),
        ..Default::default()
    };
    let grid = match cases.first() {
        Some(c0) if cases.iter().all(|c| c.step == c0.step && c.stop_time == c0.stop_time) => {
            format!("with a {} ms communication step over {} s", c0.step * 1e3, c0.stop_time)
        }
        _ => "with each case's own step and horizon".to_string(),
    };
    d.p(format!(
        "Generated by `ipc demo` from IPC_Plant.fmu and IPC_Controller.fmu in `{}`: {} cases × {} controllers plus a {}-run \
         AFSMC design sweep, each co-simulated {grid} by the native FMI master of `ipc-sim`. \
         Plots: SMC dashed (red), AFSMC solid (blue). Metrics: IAE = ∫|·| dt; settling = first time after which \
         |θ| < {}° and |x| < {} m hold to the end (at least the last 2 s); chatter = total variation Σ|F_k − F_k−1| of the \
         force; late |x|, |θ| = largest magnitudes over the last 2 s, the residual oscillation amplitude. Angles are in \
         degrees throughout (the FMUs take radians); residuals below 0.001° or 1 µm are shown as 0.",
        fmu_dir.display(),
        cases.len(),
        ALGORITHMS.len(),
        sens.len(),
        short(crate::metrics::SETTLED_THETA.to_degrees(), 3),
        crate::metrics::SETTLED_X
    ));
    // The verdicts are computed now but their section stays at the end; the table goes first.
    let mut claims_doc = Doc::default();
    let verdicts = claims::claims_section(&mut claims_doc, runs, long_runs, paper_ids);
    let intro = d.blocks.pop().expect("the intro paragraph was just added");
    d.h(2, "Verdicts on the paper's claims");
    d.table(
        &["claim of the paper", "verdict", "why (details in the last sections)"],
        verdicts
            .iter()
            .map(|v| vec![v.claim.clone(), format!("**{}**", v.verdict.word()), claim_reason(&claims_doc, &v.claim)])
            .collect(),
    );
    d.blocks.push(intro);
    d.h(2, "All runs");
    d.table(&METRIC_HEAD, runs.iter().map(|r| metric_row(r.case.id, r.controller, &r.metrics)).collect());

    for case in &cases {
        let rs = of_case(case.id);
        let fig = figure_number(paper_ids, case.id);
        let svg_name = format!("{}.svg", case.id);
        files.push((svg_name.clone(), case_svg(case, &rs, fig)?));
        d.h(2, format!("Case `{}`: {}", case.id, case.title));
        let mut intro = match fig {
            Some(n) => format!("Paper Figure {n}. "),
            None => "Not in the paper's simulation study. ".to_string(),
        };
        let params: Vec<String> = case
            .parameters
            .iter()
            .map(|(c, n, v)| {
                let v = match v {
                    Value::Real(x) => parameter_value(n, *x),
                    Value::Integer(i) => format!("{i}"),
                };
                format!("{}.{n} = {v}", c.instance_name())
            })
            .collect();
        intro += &format!("Parameters: `{}`.", params.join(", "));
        d.p(intro);
        d.img(&svg_name, format!("x, θ and F over time for case {}", case.id));
        d.table(&METRIC_HEAD, rs.iter().map(|r| metric_row(r.case.id, r.controller, &r.metrics)).collect());
        let sentences: Vec<String> = rs
            .iter()
            .map(|r| {
                let sat = if r.metrics.saturated_points > 0 {
                    format!(" ({} points saturated or out of range)", r.metrics.saturated_points)
                } else {
                    String::new()
                };
                format!("{} {}{sat}", r.controller, claims::settle_text(&r.metrics))
            })
            .collect();
        d.p(format!("{}.", sentences.join("; ")));
    }

    // Figure 7.
    let psi_runs: Vec<&Run> =
        paper_ids.iter().filter_map(|id| runs.iter().find(|r| r.case.id == *id && r.controller == "AFSMC")).collect();
    let t_end = psi_runs.first().map(|r| r.case.stop_time).unwrap_or(10.0);
    files.push((
        "psi_hat.svg".into(),
        psi_svg(
            &psi_runs,
            t_end,
            &format!("AFSMC Psi_hat, paper cases over the paper's {} s (cf. paper Fig. 7)", short(t_end, 3)),
            None,
        )?,
    ));
    let long_refs: Vec<&Run> = long_runs.iter().collect();
    files.push((
        "psi_hat_long.svg".into(),
        psi_svg(
            &long_refs,
            LONG_HORIZON,
            &format!("AFSMC Psi_hat of the paper cases over {LONG_HORIZON} s: the verdict's runs"),
            Some((
                LONG_HORIZON - claims::PSI_WINDOW,
                format!("judged: the last {} s", short(claims::PSI_WINDOW, 3)),
            )),
        )?,
    ));
    d.h(2, "Estimated uncertainty bound Psi_hat (AFSMC)");
    d.p(format!(
        "Paper Figure 7: the AFSMC estimate Psi_hat (eq. 48) in the four paper cases over the paper's {} s. The \
         verdict on its convergence is not judged here but on the runs of the next figure.",
        short(t_end, 3)
    ));
    d.img("psi_hat.svg", format!("Psi_hat over the paper's {} s for the four paper cases", short(t_end, 3)));
    d.p(format!(
        "The same AFSMC runs continued to {LONG_HORIZON} s, to tell a converged Psi_hat from a slowly drifting one \
         (not in the paper): the verdict \"{}\" is judged on the last {} s of these runs, right of the grey line \
         (converged: moved less than {} % of |Psi_hat| there).",
        claims::PSI_CLAIM,
        short(claims::PSI_WINDOW, 3),
        short(claims::PSI_MOVED * 100.0, 3)
    ));
    d.img("psi_hat_long.svg", format!("Psi_hat over {LONG_HORIZON} s for the four paper cases"));
    let mut psi_rows = Vec::new();
    for r in &psi_runs {
        if let Some(l) = long_runs.iter().find(|l| l.case.id == r.case.id) {
            let st = claims::psi_stats(r, l);
            psi_rows.push(vec![
                format!("`{}`", r.case.id),
                sig(st.initial, 3),
                sig(st.at_paper_end, 4),
                sig(st.rate_paper_end, 3),
                sig(st.at_long_end, 4),
                sig(st.rate_long_early, 3),
                sig(st.rate_long_end, 3),
                if st.converged() { "converged" } else { "drifting" }.to_string(),
            ]);
        }
    }
    d.table(
        &[
            "case",
            "Psi_hat(0) [m/s²]",
            "Psi_hat(10 s)",
            "rate 8–10 s [m/s³]",
            &format!("Psi_hat({LONG_HORIZON} s)"),
            "rate 10–20 s [m/s³]",
            &format!("rate {}–{LONG_HORIZON} s [m/s³]", LONG_HORIZON - claims::PSI_WINDOW),
            "state",
        ],
        psi_rows,
    );

    d.blocks.extend(claims_doc.blocks);

    d.h(2, "AFSMC design sensitivity");
    d.p(format!(
        "The paper leaves the normalisation of s before the fuzzy sets and the width of the sets open. AFSMC on the four \
         paper cases with `afsmc_s_scale` ∈ {{{}}} × `afsmc_width` ∈ {{{}}}; the defaults ({}, {}) are marked with *.",
        S_SCALES.map(|v| v.to_string()).join(", "),
        WIDTHS.map(|v| v.to_string()).join(", "),
        DEFAULT_DESIGN.0,
        DEFAULT_DESIGN.1
    ));
    d.table(
        &["case", "s_scale", "width", "IAE x [m·s]", "late |θ| [deg]", "chatter TV(F) [N]", "settling [s]"],
        sens.iter()
            .map(|r| {
                let star = if (r.s_scale, r.width) == DEFAULT_DESIGN { "*" } else { "" };
                vec![
                    format!("`{}`", r.case_id),
                    format!("{}{star}", r.s_scale),
                    format!("{}{star}", r.width),
                    sig(r.metrics.iae_x, 3),
                    deg(r.metrics.late_theta),
                    sig(r.metrics.chatter, 4),
                    claims::settled_cell(&r.metrics),
                ]
            })
            .collect(),
    );
    d.p(claims::sensitivity_sentence(sens, &S_SCALES, &WIDTHS));

    files.push(("metrics.csv".into(), metrics_csv(runs)));
    files.push(("sensitivity.csv".into(), sensitivity_csv(sens)));
    files.push(("metrics.json".into(), metrics_json(runs, sens, long_runs, &verdicts)));
    files.push(("report.md".into(), d.markdown()));
    files.push(("index.html".into(), d.html()));
    Ok((files, verdicts))
}


#[cfg(test)]
mod tests {
    use super::*;
    use crate::cases::{extra_cases, paper_cases};

    /// A run whose numbers a report must tame: residuals of 1e-17 m and 1e-15 rad, a start
    /// angle of 8° = 0.13962634015954636 rad.
    fn run(case: &Case, controller: &'static str, horizon: f64, settle: Option<f64>) -> Run {
        let t: Vec<f64> = (0..=(horizon as usize * 10)).map(|k| k as f64 * 0.1).collect();
        let wave = |a: f64| t.iter().map(|ti| a * (-ti).exp()).collect::<Vec<f64>>();
        let trace = Trace {
            x: wave(0.7),
            x_dot: wave(-0.7),
            theta: wave(0.14),
            theta_dot: wave(-0.14),
            force: wave(30.0),
            s: wave(0.5),
            psi_hat: t.iter().map(|ti| -0.1 - ti).collect(),
            status: vec![0; t.len()],
            t,
        };
        let metrics = Metrics {
            iae_x: 0.7,
            iae_theta: 0.2,
            settling_time: settle,
            peak_force: 32.1,
            effort: 81.3,
            chatter: 79.3,
            stayed_up: true,
            late_theta: 5.8e-15,
            late_x: 2.09e-17,
            saturated_points: 0,
        };
        Run { case: case.clone(), controller, trace, metrics }
    }

    fn outputs() -> (Files, Vec<claims::ClaimResult>) {
        let paper = paper_cases();
        let mut runs = Vec::new();
        for c in paper.iter().chain(&extra_cases()) {
            for (name, _) in ALGORITHMS {
                runs.push(run(c, name, c.stop_time, if name == "SMC" { None } else { Some(2.1) }));
            }
        }
        let long: Vec<Run> = paper.iter().map(|c| run(c, "AFSMC", LONG_HORIZON, Some(2.1))).collect();
        let ids: Vec<&'static str> = paper.iter().map(|c| c.id).collect();
        build_outputs(&runs, &[], &long, &ids, Path::new("fmus")).expect("the report builds")
    }

    fn file<'a>(files: &'a Files, name: &str) -> &'a str {
        &files.iter().find(|(n, _)| n == name).unwrap_or_else(|| panic!("{name} is written")).1
    }

    #[test]
    fn verdicts_come_first_as_a_table_with_a_reason_each() {
        let (files, verdicts) = outputs();
        assert!(verdicts.len() >= 4, "{} verdicts", verdicts.len());
        let md = file(&files, "report.md");
        let lines: Vec<&str> = md.lines().filter(|l| !l.is_empty()).collect();
        assert_eq!(lines[1], "## Verdicts on the paper's claims", "{md}");
        assert!(lines[2].starts_with("| claim of the paper | verdict |"), "{}", lines[2]);
        for (v, row) in verdicts.iter().zip(&lines[4..]) {
            let cells: Vec<&str> = row.trim_matches('|').split(" | ").map(str::trim).collect();
            assert_eq!(cells[0], v.claim);
            assert_eq!(cells[1], format!("**{}**", v.verdict.word()));
            assert!(!cells[2].is_empty() && cells[2] != "see below", "no reason for {}: {row}", v.claim);
        }
        // the same verdicts, with their evidence, still close the report
        assert!(md.find("## What the numbers say about the paper's claims").unwrap() > md.find("## All runs").unwrap());
    }

    /// The Psi_hat verdict is judged on the long runs: its paragraph names their figure, which
    /// is on the page, spans the verdict's horizon and marks the judged window.
    #[test]
    fn the_psi_hat_verdict_points_at_the_figure_of_its_runs() {
        let (files, _) = outputs();
        let md = file(&files, "report.md");
        let figure = format!("Psi_hat over {} s", short(LONG_HORIZON, 3));
        let verdict = md.lines().find(|l| l.contains("to tell convergence from slow drift")).expect("the Psi_hat verdict");
        assert!(verdict.contains(&format!("\"{figure}\"")), "{verdict}");
        assert!(md.contains(&format!("![{figure} for the four paper cases](psi_hat_long.svg)")), "{md}");
        let long = file(&files, "psi_hat_long.svg");
        assert!(long.contains(&format!("judged: the last {} s", short(claims::PSI_WINDOW, 3))), "no window marker");
        let texts: Vec<&str> = long.split("</text>").filter_map(|p| p.rsplit('>').next()).map(str::trim).collect();
        assert!(texts.contains(&short(LONG_HORIZON, 3).as_str()), "the time axis reaches the horizon: {texts:?}");
        let paper = file(&files, "psi_hat.svg");
        assert!(!paper.contains("judged"), "the paper-length figure is not the verdict's");
    }

    #[test]
    fn numbers_are_for_people() {
        let (files, _) = outputs();
        for name in ["report.md", "index.html"] {
            let text = file(&files, name);
            assert!(text.contains("plant.theta0 = 8°"), "{name}: start angle in degrees");
            assert!(!text.contains("0.1396263"), "{name}: a radian value with 17 digits");
            assert!(!text.contains("e-14") && !text.contains("e-15"), "{name}: a residual as an exponent");
            assert!(!text.contains("[1/s]"), "{name}: the rate of Psi_hat has a unit");
            // no number printed with more than 5 digits after the point
            let long = text.as_bytes().windows(7).any(|w| w[0] == b'.' && w[1..].iter().all(u8::is_ascii_digit));
            assert!(!long, "{name}: a number with 6 or more decimals");
        }
        let md = file(&files, "report.md");
        let nominal = md.lines().find(|l| l.starts_with("| `nominal` | SMC |")).expect("a nominal SMC row");
        assert!(nominal.ends_with("| 0 | 0 |"), "late |x| and late |θ| below the resolution print as 0: {nominal}");
        // the machine-readable files keep full precision
        assert!(file(&files, "metrics.csv").contains("2.09e-17"));
    }
}
