//! `ipc identify DATA.csv --out DIR`: what the simulation gets wrong, the named cause, the
//! extended model as FMU parameters, and the gain on held-out data (`ipc_identify`), checked by
//! re-simulating the held-out windows with the plant FMU itself.

use crate::paths::fmu_dir;
use anyhow::{bail, Context, Result};
use fmi2_export::variables::Kind;
use ipc_identify::data::{join, read_record};
use ipc_identify::report::{fmu_values, report_html, result_json, start_values, FmuCheck};
use ipc_identify::{identify, Identification, ModelConfig, Options, ReadOptions};
use std::path::{Path, PathBuf};

const EXAMPLES: &str = "\
SIGNAL is one of time, theta, x, F, x_dot, theta_dot. theta must be from the upright (use
--theta-offset 3.14159 for a log whose zero hangs down). FILE.toml holds nominal parameters as
plant-FMU variable names, e.g.  pendulum_length = 0.3  cart_mass = 2.4

Examples:
  ipc identify swing.csv --out id/ --column theta=angle --theta-offset 3.14159
  ipc identify run.csv --out id/ --scale x=0.001 --params rig.toml --max-effects 3";

#[derive(clap::Args)]
#[command(after_help = EXAMPLES)]
pub struct Args {
    /// The measured records (CSV with a header line): files, folders (their *.csv files) or
    /// glob patterns; each file is an episode of the same rig (parameters shared, its own windows)
    #[arg(value_name = "DATA.csv", required = true, num_args = 1..)]
    data: Vec<PathBuf>,
    /// Output folder: result.json, parameters.ssv, start_values.json, report.html
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// The lab's column name of a signal
    #[arg(long = "column", value_name = "SIGNAL=NAME", value_parser = pair)]
    columns: Vec<(String, String)>,
    /// Factor that takes a signal to SI units (e.g. x=0.001 for mm)
    #[arg(long = "scale", value_name = "SIGNAL=FACTOR", value_parser = scale)]
    scales: Vec<(String, f64)>,
    /// Added to the measured angle (after --theta-sign) to get theta from the upright [rad]
    #[arg(long, value_name = "RAD", default_value_t = 0.0, allow_negative_numbers = true)]
    theta_offset: f64,
    /// -1 when the lab's angle grows the other way round
    #[arg(long, value_name = "1|-1", default_value_t = 1.0, allow_negative_numbers = true, value_parser = sign)]
    theta_sign: f64,
    /// Nominal plant parameters (TOML of plant-FMU variable names)
    #[arg(long, value_name = "FILE.toml")]
    params: Option<PathBuf>,
    /// Prediction horizon [s] (default: 0.3 s near the upright, 1 s hanging down)
    #[arg(long, value_name = "S")]
    horizon: Option<f64>,
    /// Effects accepted at most (the first is the cause)
    #[arg(long, value_name = "N", default_value_t = Options::default().max_effects)]
    max_effects: usize,
    /// Threads that simulate prediction windows (default: one per core; results do not depend on it)
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..))]
    threads: Option<u32>,
    /// The plant FMU to re-simulate the held-out windows with [default: target/fmu/IPC_Plant.fmu if present]
    #[arg(long, value_name = "IPC_Plant.fmu")]
    fmu: Option<PathBuf>,
}

fn pair(v: &str) -> Result<(String, String), String> {
    v.split_once('=').map(|(a, b)| (a.to_string(), b.to_string())).ok_or(format!("needs SIGNAL=VALUE, got '{v}'"))
}

fn scale(v: &str) -> Result<(String, f64), String> {
    let (k, f) = pair(v)?;
    let x = f.parse().map_err(|_| format!("{k}: '{f}' is not a number"))?;
    Ok((k, x))
}

fn sign(v: &str) -> Result<f64, String> {
    match v.parse::<f64>() {
        Ok(s) if s == 1.0 || s == -1.0 => Ok(s),
        _ => Err(format!("must be 1 or -1, got {v}")),
    }
}

/// The files named on the command line: a file as it is, a folder's `*.csv` files, a glob
/// pattern's matches (for a pattern the shell did not expand, e.g. quoted); folders and patterns
/// in natural order (Experiment-2 before Experiment-10). A file named twice is read once.
fn input_files(args: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = Vec::new();
    for arg in args {
        let text = arg.to_string_lossy();
        let mut found: Vec<PathBuf> = if arg.is_dir() {
            std::fs::read_dir(arg)
                .with_context(|| format!("cannot list {}", arg.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.is_file() && p.extension().is_some_and(|x| x.eq_ignore_ascii_case("csv")))
                .collect()
        } else if !arg.exists() && text.contains(['*', '?', '[']) {
            let paths = glob::glob(&text).with_context(|| format!("{text}: not a valid glob pattern"))?;
            paths.filter_map(|p| p.ok()).filter(|p| p.is_file()).collect()
        } else {
            vec![arg.clone()]
        };
        if found.is_empty() {
            bail!(
                "{}: no CSV file there (a folder is read for its *.csv files, a pattern for its matches)",
                arg.display()
            );
        }
        found.sort_by(|a, b| natural_key(a).cmp(&natural_key(b)));
        for f in found {
            if !files.contains(&f) {
                files.push(f);
            }
        }
    }
    Ok(files)
}

/// A path as text with its runs of digits compared as numbers.
fn natural_key(p: &Path) -> Vec<(String, u64)> {
    let s = p.to_string_lossy();
    let mut key = Vec::new();
    let mut text = String::new();
    let mut chars = s.chars().peekable();
    while let Some(c) = chars.next() {
        if c.is_ascii_digit() {
            let mut n = c.to_digit(10).unwrap() as u64;
            while let Some(d) = chars.peek().and_then(|d| d.to_digit(10)) {
                n = n.saturating_mul(10).saturating_add(d as u64);
                chars.next();
            }
            key.push((std::mem::take(&mut text), n));
        } else {
            text.push(c);
        }
    }
    key.push((text, u64::MAX));
    key
}

/// Nominal parameters from a flat TOML file of `name = number` lines.
fn read_params(path: &Path) -> Result<ModelConfig> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let table: toml::Table = text.parse().with_context(|| path.display().to_string())?;
    let mut cfg = ModelConfig::nominal();
    for (k, v) in table {
        let Some(x) = v.as_float().or_else(|| v.as_integer().map(|i| i as f64)) else {
            bail!("{}: {k} must be a number", path.display());
        };
        cfg.set(&k, x).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    }
    Ok(cfg)
}

pub fn run(a: Args) -> Result<()> {
    let mut read = ReadOptions { theta_offset: a.theta_offset, theta_sign: a.theta_sign, ..ReadOptions::default() };
    read.columns.extend(a.columns);
    read.scale.extend(a.scales);
    let options = Options {
        horizon: a.horizon,
        max_effects: a.max_effects,
        threads: a.threads.map(|n| n as usize),
        ..Options::default()
    };
    let files = input_files(&a.data)?;
    let mut records = Vec::with_capacity(files.len());
    for path in &files {
        let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
        let name = path.display().to_string();
        records.push(read_record(&text, &name, &read).map_err(|e| anyhow::anyhow!("{name}: {e}"))?);
    }
    let record = join(records)?;
    let data = record.data.clone();
    let nominal = match &a.params {
        Some(p) => read_params(p)?,
        None => ModelConfig::nominal(),
    };
    let started = std::time::Instant::now();
    let id = identify(data, nominal, &options)?;
    let elapsed = started.elapsed().as_secs_f64();
    let fmu_path = a.fmu.clone().or_else(|| {
        let p = fmu_dir().join("IPC_Plant.fmu");
        p.exists().then_some(p)
    });
    let fmu_check = match &fmu_path {
        Some(p) => Some(
            resimulate_with_fmu(p, &id)
                .map_err(anyhow::Error::msg)
                .with_context(|| format!("re-simulating with {}", p.display()))?,
        ),
        None => None,
    };
    // Everything is computed: now write, all files or none.
    let result = result_json(&id, fmu_check.as_ref(), elapsed);
    let files = [
        ("result.json".to_string(), serde_json::to_string_pretty(&result)?),
        (
            "parameters.ssv".to_string(),
            ipc_package::ssv::fmu_parameter_set(
                &ipc_plant_fmu::INFO,
                "identified",
                format!("ipc identify {}", env!("CARGO_PKG_VERSION")),
                &fmu_values(&id),
            )?,
        ),
        ("start_values.json".to_string(), serde_json::to_string_pretty(&start_values(&id))?),
        ("report.html".to_string(), report_html(&id, fmu_check.as_ref(), elapsed)),
    ];
    ipc_report::write_files(&a.out, &files)?;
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

/// What the plant FMU itself predicts with the extended parameters on the held-out windows.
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
            // Each value is set as the plant FMU declares its variable.
            let kind = ipc_plant_fmu::VARIABLES.iter().find(|d| d.name == k.as_str()).map(|d| d.kind);
            match kind {
                Some(Kind::Boolean) => s.set_boolean(vr, *v != 0.0)?,
                Some(Kind::Integer | Kind::Enumeration(_)) => s.set(vr, Value::Integer(*v as i32))?,
                Some(Kind::Real) => s.set(vr, Value::Real(*v))?,
                Some(Kind::String) | None => return Err(format!("{k} is not a numeric variable of IPC_Plant")),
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
