//! `ipc demo`: the paper's simulation study through the FMUs, written to target/report/.
//!
//! Every case of `paper_cases()` and `extra_cases()` runs with SMC and AFSMC through
//! IPC_Plant.fmu and IPC_Controller.fmu (`ipc_sim::LoopFmus`), then the AFSMC fuzzy-set design
//! (afsmc_s_scale x afsmc_width) is swept on the paper cases. Outputs: one SVG per case (x, θ, F
//! over time, SMC dashed, AFSMC solid), psi_hat.svg, metrics.csv / metrics.json /
//! sensitivity.csv, and report.md / index.html with verdicts on the paper's claims computed
//! from the numbers. All outputs are computed in memory first and then written through
//! temporary files, so a failure leaves no half-written file.

mod claims;
mod doc;
mod plot;

use doc::Doc;
use ipc_sim::cases::{Component, Value};
use ipc_sim::{extra_cases, metrics, paper_cases, Case, LoopFmus, Metrics, Trace, ALGORITHMS};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// One closed-loop run of a case with a controller.
pub struct Run {
    pub case: Case,
    pub controller: &'static str,
    pub trace: Trace,
    pub metrics: Metrics,
}

/// One AFSMC run of the design sweep.
pub struct SensRun {
    pub case_id: &'static str,
    pub s_scale: f64,
    pub width: f64,
    pub metrics: Metrics,
}

/// The fuzzy-set design sweep (defaults 10 and 1).
const S_SCALES: [f64; 3] = [1.0, 10.0, 100.0];
const WIDTHS: [f64; 3] = [0.5, 1.0, 2.0];
const DEFAULT_DESIGN: (f64, f64) = (10.0, 1.0);
/// Horizon of the AFSMC re-runs that tell a converged Psi_hat from a slowly drifting one [s].
const LONG_HORIZON: f64 = 60.0;

const OPTIONS: &str = "options: --fmu-dir DIR (default target/fmu), --out DIR (default target/report)";

/// `ipc demo [--fmu-dir DIR] [--out DIR]`.
pub fn run(args: &[String]) -> Result<(), String> {
    let mut fmu_dir = crate::bundle::target_dir().join("fmu");
    let mut out_dir = crate::bundle::target_dir().join("report");
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--fmu-dir" => fmu_dir = PathBuf::from(it.next().ok_or("ipc demo: --fmu-dir needs a directory")?),
            "--out" => out_dir = PathBuf::from(it.next().ok_or("ipc demo: --out needs a directory")?),
            other => return Err(format!("ipc demo: unknown option {other} ({OPTIONS})")),
        }
    }
    let started = Instant::now();
    let fmus = LoopFmus::load(&fmu_dir).map_err(|e| {
        format!(
            "ipc demo: cannot load IPC_Plant.fmu and IPC_Controller.fmu from {}: {e} (build them with `ipc bundle`)",
            fmu_dir.display()
        )
    })?;

    let paper = paper_cases();
    let paper_ids: Vec<&'static str> = paper.iter().map(|c| c.id).collect();
    let mut runs = Vec::new();
    for case in paper.iter().chain(extra_cases().iter()) {
        for (controller, algorithm) in ALGORITHMS {
            let trace = simulate(&fmus, case, algorithm, controller)?;
            let metrics = metrics(&trace);
            runs.push(Run { case: case.clone(), controller, trace, metrics });
        }
    }
    let afsmc = ALGORITHMS
        .iter()
        .find(|(n, _)| *n == "AFSMC")
        .map(|(_, a)| *a)
        .ok_or("ipc demo: ipc_sim::ALGORITHMS has no AFSMC entry")?;
    let mut sens = Vec::new();
    for case in &paper {
        for &s_scale in &S_SCALES {
            for &width in &WIDTHS {
                let mut c = case.clone();
                c.parameters.push((Component::Controller, "afsmc_s_scale", Value::Real(s_scale)));
                c.parameters.push((Component::Controller, "afsmc_width", Value::Real(width)));
                let label = format!("AFSMC (s_scale {s_scale}, width {width})");
                let trace = simulate(&fmus, &c, afsmc, &label)?;
                sens.push(SensRun { case_id: case.id, s_scale, width, metrics: metrics(&trace) });
            }
        }
    }
    let mut long_runs = Vec::new();
    for case in &paper {
        let mut c = case.clone();
        c.stop_time = LONG_HORIZON;
        let trace = simulate(&fmus, &c, afsmc, &format!("AFSMC ({LONG_HORIZON} s horizon)"))?;
        let metrics = metrics(&trace);
        long_runs.push(Run { case: c, controller: "AFSMC", trace, metrics });
    }
    let sim_seconds = started.elapsed().as_secs_f64();

    let (files, verdicts) = build_outputs(&runs, &sens, &long_runs, &paper_ids, &fmu_dir)?;
    write_all(&out_dir, &files)?;
    let total_seconds = started.elapsed().as_secs_f64();

    println!(
        "ipc demo: {} closed-loop runs through the FMUs in {} ({} cases x {} controllers, {} AFSMC design-sweep runs, \
         {} AFSMC {} s runs); simulation {:.2} s, total {:.2} s",
        runs.len() + sens.len() + long_runs.len(),
        fmu_dir.display(),
        runs.len() / ALGORITHMS.len(),
        ALGORITHMS.len(),
        sens.len(),
        long_runs.len(),
        LONG_HORIZON,
        sim_seconds,
        total_seconds
    );
    for r in &runs {
        println!("  {:22} {:6} {}", r.case.id, r.controller, claims::settle_text(&r.metrics));
    }
    let settled = sens.iter().filter(|r| r.metrics.settling_time.is_some()).count();
    println!("  design sweep: {settled} of {} AFSMC runs settle", sens.len());
    println!("claims:");
    for v in &verdicts {
        println!("  {:60} {}", v.claim, v.verdict.word());
    }
    println!(
        "report: {} (also index.html; {} files in {})",
        out_dir.join("report.md").display(),
        files.len(),
        out_dir.display()
    );
    Ok(())
}

fn simulate(fmus: &LoopFmus, case: &Case, algorithm: i32, controller: &str) -> Result<Trace, String> {
    let trace = fmus.run(case, algorithm).map_err(|e| format!("ipc demo: case {} with {controller}: {e}", case.id))?;
    let n = trace.t.len();
    if n < 2 || [&trace.x, &trace.theta, &trace.force, &trace.psi_hat].iter().any(|v| v.len() != n) {
        return Err(format!(
            "ipc demo: case {} with {controller}: the co-simulation returned a malformed trace",
            case.id
        ));
    }
    Ok(trace)
}

// ---------------------------------------------------------------------------------------------
// Number formatting shared by the report.

/// `x` with `n` significant digits (scientific below 1e-3).
pub fn sig(x: f64, n: usize) -> String {
    if !x.is_finite() {
        return "n/a".into();
    }
    if x == 0.0 {
        return "0".into();
    }
    if x.abs() < 1e-3 {
        return format!("{:.*e}", n.saturating_sub(1), x);
    }
    let mag = x.abs().log10().floor() as i32;
    let decimals = (n as i32 - 1 - mag).max(0) as usize;
    format!("{x:.decimals$}")
}

/// An angle in radians, shown in degrees.
pub fn deg(rad: f64) -> String {
    sig(rad.to_degrees(), 3)
}

/// A length in metres, shown in millimetres.
pub fn mm(m: f64) -> String {
    sig(m * 1e3, 3)
}

/// `a / b` with 3 digits, "n/a" when b is 0.
pub fn ratio(a: f64, b: f64) -> String {
    if b == 0.0 {
        "n/a".into()
    } else {
        sig(a / b, 3)
    }
}

// ---------------------------------------------------------------------------------------------
// Outputs.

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

fn figure_number(paper_ids: &[&str], id: &str) -> Option<usize> {
    paper_ids.iter().position(|p| *p == id).map(|i| i + 3)
}

fn case_svg(case: &Case, runs: &[&Run], figure: Option<usize>) -> Result<String, String> {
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

fn psi_svg(runs: &[&Run], t_end: f64, title: &str) -> Result<String, String> {
    let series = runs
        .iter()
        .enumerate()
        .map(|(i, r)| plot::Series {
            label: r.case.id.to_string(),
            color: plot::CASE_COLORS[i % plot::CASE_COLORS.len()],
            dashed: false,
            points: plot::decimate(&r.trace.t, &r.trace.psi_hat, plot::MAX_POINTS),
        })
        .collect();
    let panels = [plot::Panel { y_label: "Psi_hat [m/s²]".into(), series }];
    plot::panels_svg(title, t_end, &panels)
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// Shortest round-trip form; exponent notation below 1e-4 (valid in CSV and JSON).
fn plain(x: f64) -> String {
    if x != 0.0 && x.abs() < 1e-4 {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

fn num(x: f64) -> String {
    if x.is_finite() {
        plain(x)
    } else {
        String::new()
    }
}

fn json_num(x: f64) -> String {
    if x.is_finite() {
        plain(x)
    } else {
        "null".into()
    }
}

fn json_str(s: &str) -> String {
    let mut o = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => o.push_str("\\\""),
            '\\' => o.push_str("\\\\"),
            '\n' => o.push_str("\\n"),
            c if (c as u32) < 0x20 => o.push_str(&format!("\\u{:04x}", c as u32)),
            c => o.push(c),
        }
    }
    o.push('"');
    o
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
            num(m.iae_x),
            num(m.iae_theta),
            m.settling_time.is_some(),
            m.settling_time.map(num).unwrap_or_default(),
            num(m.peak_force),
            num(m.effort),
            num(m.chatter),
            m.stayed_up,
            num(m.late_x),
            num(m.late_theta),
            m.saturated_points,
            num(*r.trace.psi_hat.last().unwrap_or(&f64::NAN))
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
            num(m.iae_x),
            num(m.iae_theta),
            m.settling_time.is_some(),
            m.settling_time.map(num).unwrap_or_default(),
            num(m.late_x),
            num(m.late_theta),
            num(m.chatter),
            num(m.peak_force),
            m.stayed_up
        );
    }
    o
}

fn metrics_json(runs: &[Run], sens: &[SensRun], long_runs: &[Run], verdicts: &[claims::ClaimResult]) -> String {
    let metric_fields = |m: &Metrics| {
        format!(
            "\"iae_x_m_s\": {}, \"iae_theta_rad_s\": {}, \"settling_time_s\": {}, \"peak_force_n\": {}, \
             \"effort_n2_s\": {}, \"chatter_n\": {}, \"stayed_up\": {}, \"late_x_m\": {}, \"late_theta_rad\": {}, \
             \"saturated_points\": {}",
            json_num(m.iae_x),
            json_num(m.iae_theta),
            m.settling_time.map(json_num).unwrap_or_else(|| "null".into()),
            json_num(m.peak_force),
            json_num(m.effort),
            json_num(m.chatter),
            m.stayed_up,
            json_num(m.late_x),
            json_num(m.late_theta),
            m.saturated_points
        )
    };
    let mut o = String::from("{\n");
    o += &format!(
        "  \"settled_definition\": {{\"theta_below_rad\": {}, \"x_below_m\": {}, \"for_at_least_s\": 2}},\n",
        ipc_sim::metrics::SETTLED_THETA,
        ipc_sim::metrics::SETTLED_X
    );
    o += "  \"runs\": [\n";
    let rows: Vec<String> = runs
        .iter()
        .map(|r| {
            format!(
                "    {{\"case\": {}, \"title\": {}, \"controller\": {}, {}, \"psi_hat_final\": {}}}",
                json_str(r.case.id),
                json_str(r.case.title),
                json_str(r.controller),
                metric_fields(&r.metrics),
                json_num(*r.trace.psi_hat.last().unwrap_or(&f64::NAN))
            )
        })
        .collect();
    o += &rows.join(",\n");
    o += "\n  ],\n  \"afsmc_design_sweep\": [\n";
    let rows: Vec<String> = sens
        .iter()
        .map(|r| {
            format!(
                "    {{\"case\": {}, \"afsmc_s_scale\": {}, \"afsmc_width\": {}, {}}}",
                json_str(r.case_id),
                json_num(r.s_scale),
                json_num(r.width),
                metric_fields(&r.metrics)
            )
        })
        .collect();
    o += &rows.join(",\n");
    o += "\n  ],\n  \"psi_hat_long_horizon\": [\n";
    let rows: Vec<String> = long_runs
        .iter()
        .filter_map(|l| {
            let paper = runs.iter().find(|r| r.case.id == l.case.id && r.controller == "AFSMC")?;
            let st = claims::psi_stats(paper, l);
            Some(format!(
                "    {{\"case\": {}, \"horizon_s\": {}, \"psi_hat_paper_end\": {}, \"psi_hat_long_end\": {}, \
                 \"rate_10_20_per_s\": {}, \"rate_last_10_per_s\": {}, \"converged\": {}}}",
                json_str(l.case.id),
                json_num(st.long_horizon),
                json_num(st.at_paper_end),
                json_num(st.at_long_end),
                json_num(st.rate_long_early),
                json_num(st.rate_long_end),
                st.converged()
            ))
        })
        .collect();
    o += &rows.join(",\n");
    o += "\n  ],\n  \"claims\": [\n";
    let rows: Vec<String> = verdicts
        .iter()
        .map(|v| format!("    {{\"claim\": {}, \"verdict\": {}}}", json_str(&v.claim), json_str(v.verdict.word())))
        .collect();
    o += &rows.join(",\n");
    o += "\n  ]\n}\n";
    o
}

type Files = Vec<(String, String)>;

fn build_outputs(
    runs: &[Run],
    sens: &[SensRun],
    long_runs: &[Run],
    paper_ids: &[&'static str],
    fmu_dir: &Path,
) -> Result<(Files, Vec<claims::ClaimResult>), String> {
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
         |θ| < {} rad and |x| < {} m hold to the end (at least the last 2 s); chatter = total variation Σ|F_k − F_k−1| of the \
         force; late |x|, |θ| = largest magnitudes over the last 2 s, the residual oscillation amplitude.",
        fmu_dir.display(),
        cases.len(),
        ALGORITHMS.len(),
        sens.len(),
        ipc_sim::metrics::SETTLED_THETA,
        ipc_sim::metrics::SETTLED_X
    ));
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
                    Value::Real(x) => format!("{x}"),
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
        psi_svg(&psi_runs, t_end, "AFSMC estimated uncertainty bound Psi_hat, paper cases (cf. paper Fig. 7)")?,
    ));
    let long_refs: Vec<&Run> = long_runs.iter().collect();
    files.push((
        "psi_hat_long.svg".into(),
        psi_svg(&long_refs, LONG_HORIZON, &format!("AFSMC Psi_hat of the paper cases over {LONG_HORIZON} s"))?,
    ));
    d.h(2, "Estimated uncertainty bound Ψ̂ (AFSMC)");
    d.p("Paper Figure 7: the AFSMC estimate Ψ̂ (eq. 48) in the four paper cases.");
    d.img("psi_hat.svg", "Psi_hat over time for the four paper cases");
    d.p(format!(
        "The same AFSMC runs continued to {LONG_HORIZON} s, to tell a converged Ψ̂ from a slowly drifting one \
         (not in the paper)."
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
            "Ψ̂(0)",
            "Ψ̂(10 s)",
            "rate 8–10 s [1/s]",
            &format!("Ψ̂({LONG_HORIZON} s)"),
            "rate 10–20 s [1/s]",
            &format!("rate {}–{LONG_HORIZON} s [1/s]", LONG_HORIZON - 10.0),
            "state",
        ],
        psi_rows,
    );

    let verdicts = claims::claims_section(&mut d, runs, long_runs, paper_ids);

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

/// Write every file to a temporary name in `dir` first; rename them into place only when all
/// were written. On failure the temporary files are removed and no output is replaced.
fn write_all(dir: &Path, files: &[(String, String)]) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("ipc demo: cannot create {}: {e}", dir.display()))?;
    let mut staged: Vec<(PathBuf, PathBuf)> = Vec::new();
    let cleanup = |staged: &[(PathBuf, PathBuf)]| {
        for (tmp, _) in staged {
            let _ = std::fs::remove_file(tmp);
        }
    };
    for (name, content) in files {
        let tmp = dir.join(format!(".{name}.partial"));
        let dst = dir.join(name);
        staged.push((tmp.clone(), dst));
        if let Err(e) = std::fs::write(&tmp, content.as_bytes()) {
            cleanup(&staged);
            return Err(format!("ipc demo: cannot write {}: {e}", tmp.display()));
        }
    }
    for (i, (tmp, dst)) in staged.iter().enumerate() {
        if let Err(e) = std::fs::rename(tmp, dst) {
            cleanup(&staged[i..]);
            return Err(format!("ipc demo: cannot move {} into place: {e}", dst.display()));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn significant_digits() {
        assert_eq!(sig(2.054, 3), "2.05");
        assert_eq!(sig(2630.4, 4), "2630");
        assert_eq!(sig(0.0123456, 3), "0.0123");
        assert_eq!(sig(0.0, 3), "0");
        assert_eq!(sig(1.5e-5, 3), "1.50e-5");
        assert_eq!(sig(f64::NAN, 3), "n/a");
    }

    #[test]
    fn unknown_option_is_named() {
        let e = run(&["--bogus".to_string()]).unwrap_err();
        assert!(e.contains("--bogus"), "{e}");
        let e = run(&["--out".to_string()]).unwrap_err();
        assert!(e.contains("--out"), "{e}");
    }

    #[test]
    fn json_strings_are_escaped() {
        assert_eq!(json_str("a\"b\\c\n"), "\"a\\\"b\\\\c\\n\"");
    }
}
