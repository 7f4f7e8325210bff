//! `ipc sweep SPEC --out DIR`: robustness sweeps over plant and controller parameters, every run
//! a closed-loop co-simulation through IPC_Plant.fmu and IPC_Controller.fmu.
//!
//! This side checks the SPEC against the FMUs' model descriptions (nothing is written when it is
//! refused), expands it into runs and writes DIR/sweep.json (the manifest), DIR/runs.jsonl (one
//! line per run: id, controller, the FMU parameter assignments) and DIR/spec.toml. It then hands
//! over to the Python driver (the `ipc_sweep` package in python/, run with the project's .venv), which distributes
//! batches of runs on Dask (a local cluster by default, `--scheduler` for an existing one); each
//! batch runs through `ipc sweep-batch` (see [`batch`]) on a worker. Results stream into
//! DIR/results.csv (or results.parquet/), `--resume` skips the runs already there, and the
//! driver writes DIR/report.html at the end.

pub mod batch;
pub mod model;
pub mod rng;
pub mod spec;

use model::Model;
use spec::{Spec, METRICS};
use std::path::{Path, PathBuf};

const USAGE: &str = "\
usage: ipc sweep SPEC.toml --out DIR [options]

Runs every point of SPEC with each controller through IPC_Plant.fmu and IPC_Controller.fmu,
distributed on Dask, and writes DIR/results.csv and DIR/report.html.

options:
  --out DIR             output directory (required)
  --resume              continue the sweep in DIR: runs already in its results are not redone
  --scheduler ADDR      use an existing Dask cluster (tcp://HOST:PORT) instead of a local one;
                        the ipc binary, the FMUs and the task code are shipped to its workers,
                        whose hosts need only python/cluster-requirements.txt (README)
  --workers N           worker processes of the local cluster (default: one per core)
  --in-process          no Dask: run the batches one after the other in the driver
  --format csv|parquet  results file format (default csv; parquet needs pyarrow)
  --batch-seconds S     target simulation time per batch (default 1.0)
  --fmu-dir DIR         where IPC_Plant.fmu and IPC_Controller.fmu are (default target/fmu)
  --python PATH         Python of the driver (default: .venv/bin/python, or $IPC_PYTHON)
  --dry-run             check and expand SPEC, print the summary, write nothing
  --prepare             write DIR/sweep.json and DIR/runs.jsonl but start no run (the driver can
                        then be started by hand: python -m ipc_sweep run DIR --ipc PATH)
  --no-report           do not write DIR/report.html
  --no-progress         no progress bar
";

struct Args {
    spec: PathBuf,
    out: PathBuf,
    resume: bool,
    fmu_dir: PathBuf,
    python: Option<PathBuf>,
    dry_run: bool,
    prepare: bool,
    format: Option<String>,
    /// Options passed through to the driver.
    driver: Vec<String>,
}

fn parse_args(args: &[String]) -> Result<Args, String> {
    let mut spec = None;
    let mut out = None;
    let mut resume = false;
    let mut fmu_dir = crate::bundle::target_dir().join("fmu");
    let mut python = None;
    let mut dry_run = false;
    let mut prepare = false;
    let mut format = None;
    let mut driver = Vec::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = |what: &str| it.next().cloned().ok_or_else(|| format!("{a} needs {what}"));
        match a.as_str() {
            "--out" => out = Some(PathBuf::from(value("a directory")?)),
            "--resume" => resume = true,
            "--fmu-dir" => fmu_dir = PathBuf::from(value("a directory")?),
            "--python" => python = Some(PathBuf::from(value("a path")?)),
            "--dry-run" => dry_run = true,
            "--prepare" => prepare = true,
            "--format" => {
                let f = value("csv or parquet")?;
                if f != "csv" && f != "parquet" {
                    return Err(format!("--format: {f} is neither csv nor parquet"));
                }
                format = Some(f);
            }
            "--scheduler" => {
                let s = value("an address, tcp://HOST:PORT")?;
                driver.extend(["--scheduler".to_string(), s]);
            }
            "--workers" => {
                let n = value("a number")?;
                match n.parse::<usize>() {
                    Ok(k) if k >= 1 => driver.extend(["--workers".to_string(), n]),
                    _ => return Err(format!("--workers: {n} is not a positive number")),
                }
            }
            "--batch-seconds" => {
                let s = value("seconds")?;
                match s.parse::<f64>() {
                    Ok(x) if x > 0.0 && x.is_finite() => driver.extend(["--batch-seconds".to_string(), s]),
                    _ => return Err(format!("--batch-seconds: {s} is not a positive number")),
                }
            }
            "--in-process" | "--no-report" | "--no-progress" => driver.push(a.clone()),
            s if s.starts_with("--") => return Err(format!("unknown option {s}\n\n{USAGE}")),
            s => {
                if spec.is_some() {
                    return Err(format!("one SPEC only, found a second one: {s}"));
                }
                spec = Some(PathBuf::from(s));
            }
        }
    }
    let spec = spec.ok_or_else(|| format!("no SPEC given\n\n{USAGE}"))?;
    let out = out.ok_or_else(|| format!("--out DIR is required\n\n{USAGE}"))?;
    let has = |o: &str| driver.iter().any(|a| a == o);
    if has("--in-process") && has("--scheduler") {
        return Err("--in-process and --scheduler exclude each other".into());
    }
    if has("--workers") && (has("--scheduler") || has("--in-process")) {
        return Err("--workers sizes the local cluster; it does not apply with --scheduler or --in-process".into());
    }
    Ok(Args { spec, out, resume, fmu_dir, python, dry_run, prepare, format, driver })
}

/// The run lines of runs.jsonl.
fn run_lines(spec: &Spec, runs: &[spec::Run]) -> String {
    let mut s = String::with_capacity(runs.len() * 300);
    for r in runs {
        let set: Vec<serde_json::Value> = r
            .assignments
            .iter()
            .map(|(c, n, v)| match v {
                ipc_sim::cases::Value::Real(x) => serde_json::json!([c.instance_name(), n, "real", x]),
                ipc_sim::cases::Value::Integer(i) => serde_json::json!([c.instance_name(), n, "integer", i]),
            })
            .chain(r.flags.iter().map(|(c, n, b)| serde_json::json!([c.instance_name(), n, "boolean", b])))
            .collect();
        let line = serde_json::json!({
            "id": r.id,
            "point": r.point,
            "controller": r.controller,
            "algorithm": r.algorithm,
            "stop_time": spec.stop_time,
            "step": spec.step,
            "x_limit": spec.x_limit,
            "values": r.values.iter().map(spec::AxisValue::json).collect::<Vec<_>>(),
            "set": set,
        });
        s.push_str(&line.to_string());
        s.push('\n');
    }
    s
}

/// Content hash of an FMU archive: its entries' names and uncompressed bytes.
fn fmu_hash(path: &Path) -> Result<String, String> {
    use std::io::Read;
    let file = std::fs::File::open(path).map_err(|e| format!("cannot open {}: {e}", path.display()))?;
    let mut z = zip::ZipArchive::new(file).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut names: Vec<String> = z.file_names().map(str::to_string).collect();
    names.sort();
    let mut all = Vec::new();
    for n in names {
        let mut e = z.by_name(&n).map_err(|e| format!("{}: {e}", path.display()))?;
        all.extend_from_slice(n.as_bytes());
        e.read_to_end(&mut all).map_err(|e| format!("{}: {n}: {e}", path.display()))?;
    }
    Ok(format!("{:016x}", rng::fnv1a(&all)))
}

fn write_atomic(path: &Path, text: &str) -> Result<(), String> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text).map_err(|e| format!("cannot write {}: {e}", tmp.display()))?;
    std::fs::rename(&tmp, path).map_err(|e| format!("cannot write {}: {e}", path.display()))
}

fn absolute(p: &Path) -> Result<PathBuf, String> {
    std::path::absolute(p).map_err(|e| format!("{}: {e}", p.display()))
}

/// Load and check a SPEC file; the error names the file and the field.
pub fn load_spec(path: &Path, plant: &Model, controller: &Model) -> Result<(String, Spec), String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read SPEC {}: {e}", path.display()))?;
    let spec = Spec::parse(&text, plant, controller).map_err(|e| format!("SPEC {}: {e}", path.display()))?;
    Ok((text, spec))
}

/// `ipc sweep SPEC --out DIR [options]`.
pub fn run(args: &[String]) -> Result<(), String> {
    if args.iter().any(|a| a == "-h" || a == "--help") {
        print!("{USAGE}");
        return Ok(());
    }
    let a = parse_args(args).map_err(|e| format!("sweep: {e}"))?;
    let plant_fmu = a.fmu_dir.join("IPC_Plant.fmu");
    let controller_fmu = a.fmu_dir.join("IPC_Controller.fmu");
    let hint = "(build the FMUs with `ipc bundle`, or give --fmu-dir)";
    let plant = model::read_fmu(&plant_fmu).map_err(|e| format!("sweep: {e} {hint}"))?;
    let controller = model::read_fmu(&controller_fmu).map_err(|e| format!("sweep: {e} {hint}"))?;
    let (text, spec) = load_spec(&a.spec, &plant, &controller).map_err(|e| format!("sweep: {e}"))?;
    let runs = spec.expand(&plant, &controller).map_err(|e| format!("sweep: SPEC {}: {e}", a.spec.display()))?;
    let columns = spec.columns();
    let lines = run_lines(&spec, &runs);
    let hash = format!("{:016x}", rng::fnv1a(format!("{}\n{lines}", columns.join(",")).as_bytes()));
    eprintln!("sweep: {}", spec.summary());
    if a.dry_run {
        println!("{} runs; columns: {}", runs.len(), columns.join(","));
        return Ok(());
    }

    // The driver's Python, checked before anything is written.
    let root = crate::bundle::workspace_root();
    let python = a
        .python
        .clone()
        .or_else(|| std::env::var_os("IPC_PYTHON").map(PathBuf::from))
        .unwrap_or_else(|| root.join(".venv/bin/python"));
    if !python.exists() && !a.prepare {
        return Err(format!(
            "sweep: no Python at {} for the Dask driver; run `bash scripts/setup.sh --install` (or give --python / $IPC_PYTHON)",
            python.display()
        ));
    }
    let out = absolute(&a.out)?;
    let manifest_path = out.join("sweep.json");
    let fmu_hashes = [fmu_hash(&plant_fmu)?, fmu_hash(&controller_fmu)?];
    let format = a.format.clone().unwrap_or_else(|| "csv".into());
    if manifest_path.exists() {
        let old: serde_json::Value = std::fs::read_to_string(&manifest_path)
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .ok_or_else(|| format!("sweep: {} is not readable; choose another --out", manifest_path.display()))?;
        if !a.resume {
            return Err(format!(
                "sweep: {} holds a sweep already ({} runs); pass --resume to continue it, or choose another --out",
                out.display(),
                old["runs"]
            ));
        }
        if old["hash"].as_str() != Some(hash.as_str()) {
            return Err(format!(
                "sweep: the runs of {} differ from those of the sweep in {} (the SPEC changed); \
                 --resume continues the same sweep only: choose another --out",
                a.spec.display(),
                out.display()
            ));
        }
        let old_fmus: Vec<&str> =
            old["fmu_hashes"].as_array().map(|v| v.iter().filter_map(|x| x.as_str()).collect()).unwrap_or_default();
        if old_fmus != fmu_hashes.iter().map(String::as_str).collect::<Vec<_>>() {
            return Err(format!(
                "sweep: the FMUs in {} differ from those the sweep in {} started with; the results would mix two models: \
                 choose another --out (or restore the FMUs)",
                a.fmu_dir.display(),
                out.display()
            ));
        }
        let old_format = old["format"].as_str().unwrap_or("csv").to_string();
        if a.format.as_ref().is_some_and(|f| *f != old_format) {
            return Err(format!(
                "sweep: the sweep in {} writes {old_format}; --format cannot change on --resume",
                out.display()
            ));
        }
    } else {
        for f in ["results.csv", "results.parquet"] {
            if out.join(f).exists() {
                return Err(format!(
                    "sweep: {} exists but has no sweep.json; choose another --out",
                    out.join(f).display()
                ));
            }
        }
        std::fs::create_dir_all(&out).map_err(|e| format!("sweep: cannot create {}: {e}", out.display()))?;
        let item_fields = spec.item_fields();
        let manifest = serde_json::json!({
            "format_version": 1,
            "name": spec.name,
            "spec_file": absolute(&a.spec)?,
            "runs": runs.len(),
            "points": spec.point_count(),
            "controllers": spec.controllers.iter().map(|c| &c.0).collect::<Vec<_>>(),
            "sampling": match spec.sampling { spec::Sampling::Grid => "grid", spec::Sampling::Random { .. } => "random" },
            "seed": match spec.sampling { spec::Sampling::Grid => None, spec::Sampling::Random { seed, .. } => Some(seed) },
            "stop_time": spec.stop_time,
            "step": spec.step,
            "steps": spec.steps,
            "columns": columns,
            "item_columns": item_fields,
            "metrics": spec.record,
            "all_metrics": METRICS,
            "axes": spec.axes_json(),
            "fixed": spec.fixed_json(),
            "map": spec.map.as_ref().map(|(x, y)| vec![x, y]),
            "paper_cases": spec.paper_cases(&plant, &controller),
            "thresholds": {
                "settled_theta": ipc_sim::metrics::SETTLED_THETA,
                "settled_x": ipc_sim::metrics::SETTLED_X,
                "late_window": 2.0,
                "x_limit": spec.x_limit,
            },
            "summary": spec.summary(),
            "format": format,
            "hash": hash,
            "fmu_dir": absolute(&a.fmu_dir)?,
            "fmu_hashes": fmu_hashes,
        });
        std::fs::write(out.join("spec.toml"), &text).map_err(|e| format!("sweep: cannot write spec.toml: {e}"))?;
        write_atomic(&out.join("runs.jsonl"), &lines)?;
        // The manifest last: a directory with sweep.json is a complete sweep definition.
        write_atomic(&manifest_path, &format!("{:#}\n", manifest))?;
    }
    drop(lines);
    drop(runs);
    if a.prepare {
        println!("{}", manifest_path.display());
        return Ok(());
    }

    let exe = std::env::current_exe().map_err(|e| format!("sweep: cannot locate the ipc binary: {e}"))?;
    // The checkout's ipc_sweep goes first (the driver matches this binary); a Python with
    // ipc_sweep installed (`pip install ./python`) works without it.
    let mut pythonpath = std::ffi::OsString::from(root.join("python").as_os_str());
    if let Some(old) = std::env::var_os("PYTHONPATH") {
        pythonpath.push(":");
        pythonpath.push(old);
    }
    let mut cmd = std::process::Command::new(&python);
    cmd.args(["-m", "ipc_sweep", "run"]).arg(&out).arg("--ipc").arg(&exe).args(&a.driver).env("PYTHONPATH", pythonpath);
    #[cfg(unix)]
    {
        use std::os::unix::process::CommandExt;
        // The driver takes this process's place: signals (Ctrl-C) and the exit status are its own.
        let e = cmd.exec();
        Err(format!("sweep: cannot start {}: {e}", python.display()))
    }
    #[cfg(not(unix))]
    {
        let status = cmd.status().map_err(|e| format!("sweep: cannot start {}: {e}", python.display()))?;
        std::process::exit(status.code().unwrap_or(1));
    }
}

pub fn run_batch(args: &[String]) -> Result<(), String> {
    batch::run(args)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The model descriptions the bundled FMUs carry, generated from the FMU crates (no
    /// target/fmu needed).
    fn models() -> (Model, Model) {
        let get = |package: &str| {
            let spec = crate::bundle::FMUS.iter().find(|f| f.package == package).unwrap();
            model::parse(&fmi2_export::description::model_description(spec.info)).unwrap()
        };
        let (p, c) = (get("fmu-plant"), get("fmu-controller"));
        assert_eq!((p.name.as_str(), c.name.as_str()), ("IPC_Plant", "IPC_Controller"));
        (p, c)
    }

    fn parse(text: &str) -> Result<Spec, String> {
        let (p, c) = models();
        Spec::parse(text, &p, &c)
    }

    /// Parse and expand: the checks `ipc sweep` makes before anything is written.
    fn check(text: &str) -> Result<usize, String> {
        let (p, c) = models();
        let s = Spec::parse(text, &p, &c)?;
        Ok(s.expand(&p, &c)?.len())
    }

    #[test]
    fn bad_specs_name_the_field() {
        let cases = [
            ("[plant]\npendulum_lenght = 0.5\n", "plant.pendulum_lenght"),
            ("[plant]\npendulum_length = { range = [0.5, 0.3], points = 3 }\n", "empty range"),
            ("[plant]\ncart_mass = -1.0\n", "plant.cart_mass"),
            ("[plant]\ncart_mass = { range = [-1.0, 2.0], points = 3 }\n", "plant.cart_mass"),
            ("[plant]\nx = 0.1\n", "not a parameter"),
            ("[controller]\nalgorithm = 2\n", "sweep] controllers"),
            ("[sweep]\nsampling = \"random\"\nsamples = 5\nseed = 1\n[plant]\ncart_mass = { distribution = \"gamma\", mean = 1 }\n", "unknown distribution"),
            ("[sweep]\nsampling = \"random\"\nsamples = 500\nseed = 1\n[plant]\ncart_mass = { distribution = \"normal\", mean = 0.5, std = 1.0 }\n", "plant.cart_mass"),
            ("[plant]\nfriction_model = \"sticky\"\n", "plant.friction_model"),
            ("[plant]\nend_stops = { range = [0, 1], points = 2 }\n", "a Boolean takes true, false"),
            ("[plant]\nend_stops = [false, 1]\n", "plant.end_stops[1]: expected true or false"),
            ("[scenario]\nstop_time = 1.0\n", "scenario.stop_time"),
            ("[motor]\nx = 1\n", "motor"),
            ("[plant]\npendulum_length = []\n", "empty list"),
            ("[plant]\nfriction_scale = [0.5, 1.0]\nfriction_F0 = [10.0, 12.0]\n", "plant.friction_F0"),
            ("[sweep]\ncontrollers = [\"PID\"]\n", "sweep.controllers[0]"),
            ("[plant]\npendulum_length = { range = [0.2, 0.5], points = 1 }\n", "plant.pendulum_length.points"),
        ];
        for (text, want) in cases {
            match check(text) {
                Ok(_) => panic!("accepted: {text}"),
                Err(e) => assert!(e.contains(want), "{text}: error {e:?} does not name {want:?}"),
            }
        }
    }

    #[test]
    fn boolean_parameters_are_axes_of_two_items() {
        let (p, c) = models();
        let s = parse("[plant]\nend_stops = [false, true]\ncart_fixed = false\nrail_half_length = 0.8\n").unwrap();
        let runs = s.expand(&p, &c).unwrap();
        assert_eq!(runs.len(), 4);
        assert_eq!(s.varied_fields(), vec!["plant.end_stops"]);
        assert!(s.item_fields().contains("plant.end_stops"));
        fn flags(r: &spec::Run) -> Vec<(&'static str, &str, bool)> {
            r.flags.iter().map(|(c, n, b)| (c.instance_name(), n.as_str(), *b)).collect()
        }
        assert_eq!(flags(&runs[0]), vec![("plant", "end_stops", false), ("plant", "cart_fixed", false)]);
        assert_eq!(flags(&runs[3]), vec![("plant", "end_stops", true), ("plant", "cart_fixed", false)]);
        assert_eq!(runs[3].values, vec![spec::AxisValue::Item("true".into(), 1)]);
        assert!(!runs[3].assignments.iter().any(|(_, n, _)| n == "end_stops"));
        let lines = run_lines(&s, &runs);
        let last: serde_json::Value = serde_json::from_str(lines.lines().last().unwrap()).unwrap();
        assert_eq!(last["values"], serde_json::json!(["true"]));
        let set = last["set"].as_array().unwrap();
        assert!(set.contains(&serde_json::json!(["plant", "end_stops", "boolean", true])), "{set:?}");
        assert!(set.contains(&serde_json::json!(["plant", "cart_fixed", "boolean", false])), "{set:?}");
        // a Boolean drawn at random: one of its two values
        let r = parse("[sweep]\nsampling = \"random\"\nsamples = 20\nseed = 5\n[plant]\nend_stops = [false, true]\n")
            .unwrap()
            .expand(&p, &c)
            .unwrap();
        let seen: std::collections::BTreeSet<bool> = r.iter().map(|r| r.flags[0].2).collect();
        assert_eq!(seen.len(), 2);
    }

    #[test]
    fn grid_and_random_expansion() {
        let (p, c) = models();
        let s = parse(
            "[plant]\npendulum_length = { range = [0.3, 0.5], points = 3 }\nfriction_scale = [0.0, 2.0]\n\
             [controller]\npendulum_length = { same_as = \"plant.pendulum_length\" }\n",
        )
        .unwrap();
        assert_eq!(s.point_count(), 6);
        let runs = s.expand(&p, &c).unwrap();
        assert_eq!(runs.len(), 12);
        assert_eq!(runs.iter().map(|r| r.id).collect::<Vec<_>>(), (0..12).collect::<Vec<_>>());
        // point 5: length 0.5, scale 2; the controller knows the length; F0 doubled.
        let r = &runs[11];
        assert_eq!(r.controller, "AFSMC");
        let get = |c: &str, n: &str| {
            r.assignments.iter().find(|(cc, nn, _)| cc.instance_name() == c && nn == n).map(|(_, _, v)| *v)
        };
        use ipc_sim::cases::Value;
        assert_eq!(get("plant", "pendulum_length"), Some(Value::Real(0.5)));
        assert_eq!(get("controller", "pendulum_length"), Some(Value::Real(0.5)));
        assert_eq!(get("plant", "friction_model"), Some(Value::Integer(1)));
        assert_eq!(get("plant", "friction_F0"), Some(Value::Real(2.0 * 11.1216)));
        assert_eq!(get("plant", "theta0"), Some(Value::Real(8f64.to_radians())));
        assert_eq!(s.varied_fields(), vec!["plant.pendulum_length", "plant.friction_scale"]);

        let text = "[sweep]\nsampling = \"random\"\nsamples = 50\nseed = 3\n\
                    [plant]\ncart_mass = { distribution = \"lognormal\", median = 2.1, sigma = 0.2 }\n\
                    pendulum_length = { range = [0.3, 0.6] }\n";
        let a = parse(text).unwrap().expand(&p, &c).unwrap();
        let b = parse(text).unwrap().expand(&p, &c).unwrap();
        assert_eq!(a.len(), 100);
        assert_eq!(
            a.iter().map(|r| r.values.clone()).collect::<Vec<_>>(),
            b.iter().map(|r| r.values.clone()).collect::<Vec<_>>()
        );
        for r in &a {
            let spec::AxisValue::Num(l) = r.values[1] else { panic!() };
            assert!((0.3..0.6).contains(&l));
        }
    }
}
