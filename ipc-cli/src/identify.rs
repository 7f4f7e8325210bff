//! `ipc identify FILE [FILE...] --out DIR`: what the simulation gets wrong, the named cause, the
//! extended model as FMU parameters, and the gain on held-out data (`ipc_identify`), checked by
//! re-simulating the held-out windows with the plant FMU itself.

use crate::paths;
use anyhow::{bail, Context, Result};
use fmi2_export::variables::Kind;
use ipc_identify::checks::{failed_checks, Check};
use ipc_identify::data::{join, read_record, Note, Record, EPISODE, SIGNALS};
use ipc_identify::report::{
    episode_scores, episodes_html, episodes_json, fitted_parameters, fmu_values, report_html, result_json,
    start_values, EpisodeScore, FmuCheck,
};
use ipc_identify::{identify_with_progress, Identification, ModelConfig, Options, Progress, ReadError, ReadOptions};
use ipc_report::format::sig;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

mod params;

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
    data: Vec<PathBuf>,
    /// Output folder: result.json, parameters.ssv, start_values.json, report.html
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// The lab's column name of a signal
    #[arg(long = "column", value_name = "SIGNAL=NAME", value_parser = column)]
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
    /// Nominal plant parameters as plant-FMU variable names: TOML (top level or a [plant] table),
    /// JSON (start_values.json, result.json) or SSV (parameters.ssv), as ipc identify writes them
    #[arg(long, value_name = "FILE")]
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
    /// The plant FMU to re-simulate the held-out windows with [default: IPC_Plant.fmu of the FMU folder of
    /// `ipc --help`, if present]
    #[arg(long, value_name = "IPC_Plant.fmu")]
    fmu: Option<PathBuf>,
    /// Skip one of the input checks run before fitting, when it is wrong for this rig (repeatable):
    /// constant (a signal that never changes), interval (time not in s), degrees, force (a moving
    /// cart without F), rest (a free swing about theta = 0: the zero hanging down), or all
    #[arg(long = "skip-check", value_name = "CHECK", value_enum)]
    skip_checks: Vec<SkipCheck>,
    /// The cart truly ran free (no force acted on it): skips the check that a moving cart has an F column
    #[arg(long)]
    force_free: bool,
}

/// The names of `--skip-check`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum SkipCheck {
    Constant,
    Interval,
    Degrees,
    Force,
    Rest,
    All,
}

impl SkipCheck {
    fn checks(self) -> Vec<Check> {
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

fn pair(v: &str) -> Result<(String, String), String> {
    v.split_once('=').map(|(a, b)| (a.to_string(), b.to_string())).ok_or(format!("needs SIGNAL=VALUE, got '{v}'"))
}

/// SIGNAL=NAME with SIGNAL one of the reader's signals (or the episode label).
fn column(v: &str) -> Result<(String, String), String> {
    let (signal, name) = pair(v)?;
    if !SIGNALS.contains(&signal.as_str()) && signal != EPISODE {
        return Err(format!(
            "'{signal}' is no signal (SIGNAL=NAME: one of {}, {EPISODE}; NAME is the file's column)",
            SIGNALS.join(", ")
        ));
    }
    Ok((signal, name))
}

fn scale(v: &str) -> Result<(String, f64), String> {
    let (k, f) = pair(v)?;
    if !SIGNALS.contains(&k.as_str()) {
        return Err(format!("'{k}' is no signal (one of {})", SIGNALS.join(", ")));
    }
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
        found.sort_by_cached_key(|p| natural_key(p));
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
        let name = episode_name(path, &files);
        // A column option that does not fit the file is the command line's mistake (exit 2).
        let usage = |e: &ReadError| match e {
            ReadError::ColumnNotInHeader { .. } | ReadError::RequiredLeftOut { .. } => true,
            ReadError::MissingColumn { signal, .. } => read.columns.contains_key(*signal),
            _ => false,
        };
        let record = read_record(&text, &name, &read).map_err(|e| match usage(&e) {
            true => crate::error::usage(format!("{name}: {e}")),
            false => anyhow::anyhow!("{name}: {e}"),
        })?;
        records.push(record);
    }
    let record = join(records)?;
    print_input(&files, &record);
    let mut skip: Vec<Check> = a.skip_checks.iter().flat_map(|c| c.checks()).collect();
    if a.force_free {
        skip.push(Check::Force);
    }
    // Every failed check at once, so that one run names every mistake.
    let failed = failed_checks(&record, &read, &skip);
    if !failed.is_empty() {
        let each: Vec<String> = failed.iter().map(|e| format!("- {e}")).collect();
        anyhow::bail!("the input looks mis-read (checked before fitting):\n{}", each.join("\n"));
    }
    let nominal = match &a.params {
        Some(p) => {
            let params = params::read_params(p)?;
            let fixed = record.data.x.is_none();
            if let Some(given) = params.cart_fixed.filter(|&c| c != fixed) {
                bail!(
                    "{}: cart_fixed = {given}, but the data {}: the cart is fixed exactly when no x is read \
                     ({}), so remove cart_fixed or change the x column",
                    p.display(),
                    if fixed { "has no x column" } else { "has an x column" },
                    if fixed { "name the column with --column x=NAME" } else { "--column x=- leaves it out" }
                );
            }
            if !params.ignored.is_empty() {
                println!(
                    "{}: not used by the identification (start states come from the data; sensor and numerics are \
                     not fitted): {}",
                    p.display(),
                    params.ignored.join(", ")
                );
            }
            params.config
        }
        None => ModelConfig::nominal(),
    };
    // The FMU to check with, before the fit (which takes a while): a given one must exist.
    let fmu_path = match &a.fmu {
        Some(p) if !p.is_file() => bail!("--fmu {}: no such file", p.display()),
        Some(p) => paths::absolute(p)?,
        None => paths::fmu_dir(None)?.path.join("IPC_Plant.fmu"),
    };
    let fmu_path = if fmu_path.exists() {
        eprintln!("ipc identify: the held-out windows are re-simulated with {}", fmu_path.display());
        Some(fmu_path)
    } else {
        eprintln!("ipc identify: no {} (see ipc --help): no re-simulation with the FMU", fmu_path.display());
        None
    };
    let out = paths::absolute(&a.out)?;
    let started = std::time::Instant::now();
    // Progress on stderr: one updated line on a terminal, a line per candidate in a log.
    let terminal = std::io::stderr().is_terminal();
    let show = |p: &Progress| {
        let line = format!(
            "ipc identify: round {} ({} accepted so far), fitting {}/{}: {} [{:.0} s]",
            p.round,
            p.round - 1,
            p.candidate,
            p.candidates,
            p.effect,
            started.elapsed().as_secs_f64()
        );
        if terminal {
            eprint!("\r\x1b[2K{line}");
        } else {
            eprintln!("{line}");
        }
    };
    let id = identify_with_progress(record.data.clone(), nominal, &options, &show)?;
    if terminal {
        eprintln!();
    }
    let elapsed = started.elapsed().as_secs_f64();
    let fmu_check = match &fmu_path {
        Some(p) => Some(
            resimulate_with_fmu(p, &id)
                .map_err(anyhow::Error::msg)
                .with_context(|| format!("re-simulating with {}", p.display()))?,
        ),
        None => None,
    };
    // Everything is computed: now write, all files or none.
    let scores = episode_scores(&id);
    let mut result = result_json(&id, fmu_check.as_ref(), elapsed);
    let input = episodes_json(&scores, &record.notes, id.horizon);
    if let (Some(obj), serde_json::Value::Object(input)) = (result.as_object_mut(), input) {
        obj.extend(input);
    }
    // The input section goes at the end of the report.
    let html = report_html(&id, fmu_check.as_ref(), elapsed);
    let section = episodes_html(&id, &scores, &record.notes);
    let html = match html.rfind("</body>") {
        Some(i) => format!("{}{section}{}", &html[..i], &html[i..]),
        None => html + &section,
    };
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
        ("report.html".to_string(), html),
    ];
    ipc_report::write_files(&out, &files)?;
    print_result(&id, &scores, fmu_check.as_ref(), elapsed);
    for (name, _) in &files {
        println!("wrote {}", out.join(name).display());
    }
    Ok(())
}

/// What was read: files, episodes, samples and what the reader did to them.
fn print_input(files: &[PathBuf], record: &Record) {
    let d = &record.data;
    println!(
        "read {} file{}: {} episode{}, {} samples, median interval {:.4} s, signals: time, theta{}",
        files.len(),
        if files.len() == 1 { "" } else { "s" },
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
            n => println!("  {n}"),
        }
    }
    if !bridged.is_empty() {
        let shown: Vec<&str> = bridged.iter().take(4).map(String::as_str).collect();
        let more = if bridged.len() > 4 { format!(", {} more", bridged.len() - 4) } else { String::new() };
        println!(
            "  {} short gap{} (samples missing) bridged, the input held: {}{more}",
            bridged.len(),
            if bridged.len() == 1 { "" } else { "s" },
            shown.join(", ")
        );
    }
    if unwrapped.0 > 0 {
        println!(
            "  angle unwrapped (2 pi jumps of a logger's wrapped angle): {} jumps in {} episode{}",
            unwrapped.1,
            unwrapped.0,
            if unwrapped.0 == 1 { "" } else { "s" }
        );
    }
}

/// An episode's name: the file name, or the path as given when two files share a name.
fn episode_name(path: &Path, files: &[PathBuf]) -> String {
    let name = path.file_name().map(|n| n.to_string_lossy().to_string());
    match name {
        Some(n) if files.iter().filter(|f| f.file_name() == path.file_name()).count() == 1 => n,
        _ => path.display().to_string(),
    }
}

/// The result in the terminal: cause, effects with values, units and intervals, the errors in
/// rad and m (held out and per episode).
fn print_result(id: &Identification, scores: &[EpisodeScore], fmu: Option<&FmuCheck>, elapsed: f64) {
    // What is still unexplained comes first, as in the statement and the report.
    match &id.unexplained {
        Some(u) => println!(
            "still unexplained: the final model's held-out residual is {} times the measurement noise{}",
            sig(u.level, 3),
            if u.correlates_with.is_empty() {
                String::new()
            } else {
                format!("; it follows: {}", u.correlates_with.join(", "))
            }
        ),
        None => println!("the final model's held-out residual is at the measurement-noise level"),
    }
    println!("cause: {}", id.cause());
    for p in fitted_parameters(id) {
        // "1" is the table's unit of a dimensionless ratio.
        let unit = if p.unit == "1" { String::new() } else { format!(" {}", p.unit) };
        println!(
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
    println!(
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
        println!("  the plant FMU itself on the held-out windows: angle {} rad RMS", sig(f.rmse_theta, 3));
    }
    if scores.len() > 1 {
        println!("per episode (all its windows; angle rad, cart position m; nominal -> extended):");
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
            println!("  {:width$}  {line}", s.name);
        }
    }
    println!("identification took {elapsed:.2} s");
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
            } else if k > i {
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
