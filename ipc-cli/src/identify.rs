//! `ipc identify DATA.csv --out DIR`: what the simulation gets wrong, the named cause, the
//! extended model as FMU parameters, and the gain on held-out data.

use ipc_identify::{identify, long_replay, parse_csv, Identification, ModelConfig, Options, ReadOptions};
use plotters::prelude::*;
use serde_json::json;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

const USAGE: &str = "ipc identify DATA.csv --out DIR [--column SIGNAL=NAME]... [--scale SIGNAL=FACTOR]...
    [--theta-offset RAD] [--theta-sign -1] [--params FILE.toml] [--horizon S] [--max-effects N]
    [--threads N] [--fmu IPC_Plant.fmu]
  SIGNAL is one of time, theta, x, F, x_dot, theta_dot. theta must be from the upright (use
  --theta-offset 3.14159 for a log whose zero hangs down). FILE.toml holds nominal parameters
  as plant-FMU variable names, e.g.  pendulum_length = 0.3  cart_mass = 2.4";

struct Args {
    data: PathBuf,
    out: PathBuf,
    read: ReadOptions,
    params: Option<PathBuf>,
    options: Options,
    fmu: Option<PathBuf>,
}

fn parse_args(args: &[String]) -> Result<Args, String> {
    let mut data = None;
    let mut out = None;
    let mut read = ReadOptions::default();
    let mut params = None;
    let mut options = Options::default();
    let mut fmu = None;
    let mut it = args.iter();
    let pair = |v: &str, opt: &str| -> Result<(String, String), String> {
        v.split_once('=')
            .map(|(a, b)| (a.to_string(), b.to_string()))
            .ok_or(format!("{opt} needs SIGNAL=VALUE, got '{v}'"))
    };
    let number = |v: Option<&String>, opt: &str| -> Result<f64, String> {
        let v = v.ok_or(format!("{opt} needs a value"))?;
        v.parse().map_err(|_| format!("{opt}: '{v}' is not a number"))
    };
    while let Some(a) = it.next() {
        match a.as_str() {
            "--out" => out = Some(PathBuf::from(it.next().ok_or("--out needs a directory")?)),
            "--column" => {
                let (k, v) = pair(it.next().ok_or("--column needs SIGNAL=NAME")?, "--column")?;
                read.columns.insert(k, v);
            }
            "--scale" => {
                let (k, v) = pair(it.next().ok_or("--scale needs SIGNAL=FACTOR")?, "--scale")?;
                let f = v.parse().map_err(|_| format!("--scale {k}: '{v}' is not a number"))?;
                read.scale.insert(k, f);
            }
            "--theta-offset" => read.theta_offset = number(it.next(), "--theta-offset")?,
            "--theta-sign" => read.theta_sign = number(it.next(), "--theta-sign")?,
            "--params" => params = Some(PathBuf::from(it.next().ok_or("--params needs a file")?)),
            "--horizon" => options.horizon = Some(number(it.next(), "--horizon")?),
            "--max-effects" => options.max_effects = number(it.next(), "--max-effects")? as usize,
            "--threads" => {
                let n = number(it.next(), "--threads")?;
                if !(n >= 1.0 && n.fract() == 0.0) {
                    return Err(format!("--threads must be a whole number >= 1, got {n}"));
                }
                options.threads = Some(n as usize);
            }
            "--fmu" => fmu = Some(PathBuf::from(it.next().ok_or("--fmu needs a path")?)),
            s if s.starts_with("--") => return Err(format!("unknown option {s}\nusage: {USAGE}")),
            s => {
                if data.replace(PathBuf::from(s)).is_some() {
                    return Err(format!("more than one data file given\nusage: {USAGE}"));
                }
            }
        }
    }
    if read.theta_sign != 1.0 && read.theta_sign != -1.0 {
        return Err(format!("--theta-sign must be 1 or -1, got {}", read.theta_sign));
    }
    Ok(Args {
        data: data.ok_or(format!("no data file given\nusage: {USAGE}"))?,
        out: out.ok_or(format!("--out DIR is required\nusage: {USAGE}"))?,
        read,
        params,
        options,
        fmu,
    })
}

/// Nominal parameters from a flat TOML file of `name = number` lines.
fn read_params(path: &Path) -> Result<ModelConfig, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let table: toml::Table = text.parse().map_err(|e| format!("{}: {e}", path.display()))?;
    let mut cfg = ModelConfig::nominal();
    for (k, v) in table {
        let x = v
            .as_float()
            .or_else(|| v.as_integer().map(|i| i as f64))
            .ok_or(format!("{}: {k} must be a number", path.display()))?;
        cfg.set(&k, x).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    Ok(cfg)
}

pub fn run(args: &[String]) -> Result<(), String> {
    if args.iter().any(|a| a == "--help" || a == "-h") {
        println!("usage: {USAGE}");
        return Ok(());
    }
    let a = parse_args(args)?;
    let text = std::fs::read_to_string(&a.data).map_err(|e| format!("cannot read {}: {e}", a.data.display()))?;
    let data = parse_csv(&text, &a.read).map_err(|e| format!("{}: {e}", a.data.display()))?;
    let nominal = match &a.params {
        Some(p) => read_params(p)?,
        None => ModelConfig::nominal(),
    };
    let started = std::time::Instant::now();
    let id = identify(data, nominal, &a.options).map_err(|e| e.to_string())?;
    let elapsed = started.elapsed().as_secs_f64();
    let fmu_path = a.fmu.clone().or_else(|| {
        let p = crate::bundle::target_dir().join("fmu/IPC_Plant.fmu");
        p.exists().then_some(p)
    });
    let fmu_check = match &fmu_path {
        Some(p) => Some(resimulate_with_fmu(p, &id)?),
        None => None,
    };
    // Everything is computed: now write, each file through a temporary name.
    std::fs::create_dir_all(&a.out).map_err(|e| format!("cannot create {}: {e}", a.out.display()))?;
    let result = result_json(&id, fmu_check.as_ref(), elapsed);
    let files = [
        ("result.json", serde_json::to_string_pretty(&result).unwrap()),
        ("parameters.ssv", ssv(&id)),
        ("start_values.json", serde_json::to_string_pretty(&start_values(&id)).unwrap()),
        ("report.html", report_html(&id, fmu_check.as_ref(), elapsed)),
    ];
    for (name, content) in &files {
        let tmp = a.out.join(format!(".{name}.partial"));
        std::fs::write(&tmp, content).map_err(|e| format!("cannot write {}: {e}", tmp.display()))?;
    }
    for (name, _) in &files {
        std::fs::rename(a.out.join(format!(".{name}.partial")), a.out.join(name))
            .map_err(|e| format!("cannot write {}: {e}", a.out.join(name).display()))?;
    }
    println!(
        "cause: {}; held-out RMSE {:.4} -> {:.4} (gain {:.2}); {:.2} s; report: {}",
        id.cause(),
        id.rmse_nominal,
        id.rmse_extended,
        id.rmse_nominal / id.rmse_extended,
        elapsed,
        a.out.join("report.html").display()
    );
    Ok(())
}

/// Extended model's parameters as plant-FMU start values.
fn fmu_values(id: &Identification) -> Vec<(String, f64)> {
    id.extended.fmu_parameters(id.experiment.cart_fixed)
}

fn is_boolean(name: &str) -> bool {
    name == "cart_fixed"
}

fn start_values(id: &Identification) -> serde_json::Value {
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

fn ssv(id: &Identification) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<ssv:ParameterSet xmlns:ssv=\"http://ssp-standard.org/SSP1/SystemStructureParameterValues\" version=\"1.0\" name=\"identified\">\n  <ssv:Parameters>\n",
    );
    for (k, v) in fmu_values(id) {
        let value = if is_boolean(&k) {
            format!("<ssv:Boolean value=\"{}\"/>", v != 0.0)
        } else if k == "friction_model" {
            "<ssv:Enumeration value=\"paper\"/>".to_string()
        } else {
            format!("<ssv:Real value=\"{v:?}\"/>")
        };
        let _ = writeln!(s, "    <ssv:Parameter name=\"{k}\">{value}</ssv:Parameter>");
    }
    s.push_str("  </ssv:Parameters>\n</ssv:ParameterSet>\n");
    s
}

/// What the plant FMU itself predicts with the extended parameters on the held-out windows.
struct FmuCheck {
    path: PathBuf,
    rmse_theta: f64,
    rmse_theta_internal: f64,
    windows: usize,
}

fn resimulate_with_fmu(path: &Path, id: &Identification) -> Result<FmuCheck, String> {
    use ipc_sim::cases::Value;
    use ipc_sim::master::Fmu;
    let fmu = Fmu::load(path)?;
    let exp = &id.experiment;
    let d = &exp.data;
    let mut sq = 0.0;
    let mut n = 0usize;
    let params = fmu_values(id);
    let offset = id.extended.theta_offset;
    for &wi in &id.validation {
        let w = &exp.windows[wi];
        let mut s = fmu.instantiate("identify")?;
        s.setup(d.time[w.start], d.time[w.end])?;
        for (k, v) in &params {
            let vr = fmu.vr(k)?;
            if is_boolean(k) {
                s.set_boolean(vr, *v != 0.0)?;
            } else if k == "friction_model" {
                s.set(vr, Value::Integer(*v as i32))?;
            } else {
                s.set(vr, Value::Real(*v))?;
            }
        }
        // The same start state the identification's own model uses (refined for this model).
        let st = exp.refined_state(&id.extended, w).unwrap_or(w.state);
        let x_dot = if exp.cart_fixed { 0.0 } else { st.x_dot };
        for (name, v) in [("x0", st.x), ("x_dot0", x_dot), ("theta0", st.theta - offset), ("theta_dot0", st.theta_dot)]
        {
            s.set(fmu.vr(name)?, Value::Real(v))?;
        }
        let force_at = |i: usize| d.force.as_ref().map_or(0.0, |f| f[i]);
        let f_vr = fmu.vr("F")?;
        s.set(f_vr, Value::Real(force_at(w.start)))?;
        s.enter_initialization()?;
        s.exit_initialization()?;
        let th_vr = fmu.vr("theta_meas")?;
        let mut i = w.start;
        let mut out = [0.0];
        for &k in &w.samples {
            if d.force.is_some() {
                while i < k {
                    s.set_reals(&[f_vr], &[force_at(i)])?;
                    s.do_step(d.time[i], d.time[i + 1] - d.time[i])?;
                    i += 1;
                }
            } else {
                s.do_step(d.time[i], d.time[k] - d.time[i])?;
                i = k;
            }
            s.get_reals(&[th_vr], &mut out)?;
            sq += (out[0] - d.theta[k]).powi(2);
            n += 1;
        }
        s.terminate()?;
    }
    Ok(FmuCheck {
        path: path.to_path_buf(),
        rmse_theta: (sq / n.max(1) as f64).sqrt(),
        rmse_theta_internal: id.channel_rmse_extended.0,
        windows: id.validation.len(),
    })
}

fn result_json(id: &Identification, fmu: Option<&FmuCheck>, elapsed: f64) -> serde_json::Value {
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
            json!({ "name": a.effect.name, "description": a.effect.description, "parameters": params, "ci95": ci, "gain": a.gain })
        })
        .collect();
    let candidates: Vec<serde_json::Value> = id
        .rounds
        .iter()
        .enumerate()
        .flat_map(|(r, round)| {
            round.iter().map(move |c| {
                json!({ "round": r + 1, "name": c.effect.name, "gain": finite(c.gain), "p_value": c.p_value,
                        "score": finite(c.score), "significant": c.significant })
            })
        })
        .collect();
    json!({
        "cause": id.cause(),
        "effects": effects,
        "validation": {
            "rmse_nominal": id.rmse_nominal,
            "rmse_extended": id.rmse_extended,
            "gain": id.rmse_nominal / id.rmse_extended,
            "rmse_theta_nominal_rad": id.channel_rmse_nominal.0,
            "rmse_theta_extended_rad": id.channel_rmse_extended.0,
            "rmse_x_nominal_m": id.channel_rmse_nominal.1,
            "rmse_x_extended_m": id.channel_rmse_extended.1,
            "measure": format!("RMSE of the residuals of {} s predictions (multiple shooting, each window's start state estimated for the model from its own samples), each channel in units of its measurement noise (theta {:.3e} rad{}); held-out windows: every second one ({} of {})", id.horizon, id.experiment.theta_scale, if id.experiment.data.x.is_some() { format!(", x {:.3e} m", id.experiment.x_scale) } else { String::new() }, id.validation.len(), id.experiment.windows.len()),
            "fmu_rmse_theta_rad": fmu.map(|f| f.rmse_theta),
        },
        "fmu_parameters": start_values(id),
        "statement": id.statement,
        "candidates": candidates,
        "skipped": id.skipped.iter().map(|(n, why)| json!({"name": n, "reason": why})).collect::<Vec<_>>(),
        "seconds": elapsed,
    })
}

fn finite(x: f64) -> serde_json::Value {
    if x.is_finite() {
        json!(x)
    } else {
        serde_json::Value::Null
    }
}

type Series<'a> = (&'a str, RGBColor, Vec<(f64, f64)>);

/// A line plot as an SVG string.
fn line_plot(title: &str, x_label: &str, y_label: &str, series: &[Series]) -> String {
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, (900, 320)).into_drawing_area();
        let _ = root.fill(&WHITE);
        let pts = series.iter().flat_map(|s| s.2.iter());
        let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for (x, y) in pts {
            if x.is_finite() && y.is_finite() {
                x0 = x0.min(*x);
                x1 = x1.max(*x);
                y0 = y0.min(*y);
                y1 = y1.max(*y);
            }
        }
        if !(x0 < x1) {
            x1 = x0 + 1.0;
        }
        let pad = 0.05 * (y1 - y0).max(1e-9);
        let mut chart = match ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))
        {
            Ok(c) => c,
            Err(_) => return String::new(),
        };
        let _ = chart.configure_mesh().x_desc(x_label).y_desc(y_label).draw();
        for (name, color, pts) in series {
            let color = *color;
            if let Ok(s) = chart.draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2))) {
                s.label(*name).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
            }
        }
        let _ = chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw();
        let _ = root.present();
    }
    buf
}

/// A scatter plot as an SVG string.
fn scatter_plot(title: &str, x_label: &str, y_label: &str, pts: &[(f64, f64)]) -> String {
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, (600, 320)).into_drawing_area();
        let _ = root.fill(&WHITE);
        let fin = pts.iter().filter(|(a, b)| a.is_finite() && b.is_finite());
        let (x0, x1) = fin.clone().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.0), b.max(p.0)));
        let (y0, y1) = fin.clone().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.1), b.max(p.1)));
        if !(x0 < x1 && y0 < y1) {
            return String::new();
        }
        let Ok(mut chart) = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
        else {
            return String::new();
        };
        let _ = chart.configure_mesh().x_desc(x_label).y_desc(y_label).draw();
        let _ = chart.draw_series(fin.map(|p| Circle::new(*p, 1, BLUE.mix(0.4).filled())));
        let _ = root.present();
    }
    buf
}

fn report_html(id: &Identification, fmu: Option<&FmuCheck>, elapsed: f64) -> String {
    let exp = &id.experiment;
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>ipc identify</title>\
         <style>body{{font-family:sans-serif;max-width:70em;margin:2em auto;line-height:1.4}}\
         table{{border-collapse:collapse}}td,th{{border:1px solid #bbb;padding:.2em .5em;text-align:right}}\
         th{{background:#eee}} td:first-child{{text-align:left}}</style></head><body>"
    );
    let _ = write!(h, "<h1>Model identification</h1>");
    let _ = write!(
        h,
        "<p><b>Cause: {}</b>. Held-out prediction RMSE {:.4} (nominal) &rarr; {:.4} (extended): gain {:.2}. \
         Angle: {:.4} &rarr; {:.4} rad RMS{}.</p>",
        id.cause(),
        id.rmse_nominal,
        id.rmse_extended,
        id.rmse_nominal / id.rmse_extended,
        id.channel_rmse_nominal.0,
        id.channel_rmse_extended.0,
        match (id.channel_rmse_nominal.1, id.channel_rmse_extended.1) {
            (Some(a), Some(b)) => format!("; cart position {a:.4} &rarr; {b:.4} m RMS"),
            _ => String::new(),
        }
    );
    let _ = write!(h, "<h2>What the nominal model gets wrong</h2><p>{}</p>", id.statement);
    let _ = write!(
        h,
        "<p>Error measure: multiple shooting. The record ({} samples, {:.1} s) is cut into {} windows of {} s; \
         each is simulated from its start state with the measured force held between samples. The start state is \
         estimated for each model from the window's own samples (positions and velocities first taken from a local \
         quadratic fit over 12 ms, or velocities from the velocity columns; then fitted with the model, within 5 \
         standard deviations of the local fit), jointly with the parameters on the training windows. Residuals \
         are in units of each channel's measurement noise (estimated from the data: theta {:.3e} rad, x {}). \
         Effects are fitted on the even windows and judged on the odd, held-out ones; intervals are 95 % (the larger \
         of the classical and the window-jackknife variance, Student's t).{}</p>",
        exp.data.time.len(),
        exp.data.time.last().unwrap() - exp.data.time[0],
        exp.windows.len(),
        id.horizon,
        exp.theta_scale,
        if exp.data.x.is_some() { format!("{:.3e} m", exp.x_scale) } else { "not measured".to_string() },
        if exp.cart_fixed { " No x column: the cart is taken as fixed." } else { "" }
    );
    // Plot 1: a few held-out windows, measured vs nominal vs extended.
    let mut measured = Vec::new();
    let mut nominal = Vec::new();
    let mut extended = Vec::new();
    for &wi in id.validation.iter().take(3) {
        if let (Some(a), Some(b)) = (exp.window_trace(&id.nominal, wi), exp.window_trace(&id.extended, wi)) {
            measured.extend(a.iter().map(|p| (p.0, p.2)));
            nominal.extend(a.iter().map(|p| (p.0, p.1)));
            extended.extend(b.iter().map(|p| (p.0, p.1)));
            // Break the lines between windows.
            for v in [&mut measured, &mut nominal, &mut extended] {
                v.push((f64::NAN, f64::NAN));
            }
        }
    }
    let split = |v: Vec<(f64, f64)>| v.into_iter().filter(|p| p.0.is_finite()).collect::<Vec<_>>();
    let _ = write!(
        h,
        "<h2>Measured and simulated</h2>{}",
        line_plot(
            "theta over the first held-out windows",
            "t [s]",
            "theta [rad]",
            &[
                ("measured", BLACK, split(measured)),
                ("nominal", RED, split(nominal)),
                ("extended", BLUE, split(extended))
            ]
        )
    );
    if exp.cart_fixed || !exp.data.theta.iter().any(|t| t.cos() > 0.0) {
        if let (Some((t, a)), Some((_, b))) = (long_replay(exp, &id.nominal), long_replay(exp, &id.extended)) {
            let m: Vec<(f64, f64)> =
                exp.data.time.iter().zip(&exp.data.theta).step_by(10).map(|(a, b)| (*a, *b)).collect();
            let _ = write!(
                h,
                "{}",
                line_plot(
                    "whole record replayed from its first state (stable hanging pendulum)",
                    "t [s]",
                    "theta [rad]",
                    &[
                        ("measured", BLACK, m),
                        ("nominal", RED, t.iter().copied().zip(a).collect()),
                        ("extended", BLUE, t.iter().copied().zip(b).collect())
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
            line_plot(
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
                vs_rate.push((rate, sim - meas));
                vs_angle.push((*meas, sim - meas));
            }
        }
    }
    let _ = write!(
        h,
        "<h2>Residuals against the state (nominal model, held-out windows)</h2>{}{}",
        scatter_plot("angle residual vs measured angular rate", "theta_dot [rad/s]", "residual [rad]", &vs_rate),
        scatter_plot("angle residual vs measured angle", "theta [rad]", "residual [rad]", &vs_angle)
    );
    // Tables.
    for (r, round) in id.rounds.iter().enumerate() {
        let _ = write!(
            h,
            "<h2>Round {}: candidates {}</h2><table><tr><th>effect</th><th>gain</th><th>sign-test p</th>\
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
                .map(|f| {
                    (0..f.names.len())
                        .map(|i| {
                            format!("{} = {:.5e} [{:.5e}, {:.5e}]", f.names[i], f.values[i], f.ci95[i].0, f.ci95[i].1)
                        })
                        .collect::<Vec<_>>()
                        .join("<br>")
                })
                .unwrap_or_else(|| "fit failed".into());
            let _ = write!(
                h,
                "<tr><td>{}</td><td>{:.3}</td><td>{:.1e}</td><td>{:.1}</td><td>{}</td><td style=\"text-align:left\">{}</td></tr>",
                c.effect.name,
                c.gain,
                c.p_value,
                c.score,
                if c.significant { "yes" } else { "no" },
                params
            );
        }
        h.push_str("</table>");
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
         significantly many held-out windows (one-sided sign test, p &lt; 0.01) and it lowers the penalised score \
         n ln(MSE) + k ln(n) over the n held-out windows. Confidence intervals: cluster-robust (sandwich) \
         covariance with the windows as clusters. Identification took {elapsed:.2} s.</p></body></html>"
    );
    h
}
