//! Preparing a sweep: the SPEC checked against the FMUs' model descriptions (nothing is written
//! when it is refused), expanded into runs, and written into the sweep folder as DIR/sweep.json
//! (the manifest), DIR/runs.jsonl (one line per run: id, controller, the FMU parameter
//! assignments) and DIR/spec.toml. `--resume` checks that the folder holds the same sweep, made
//! with the same FMUs. The Python driver then distributes DIR's runs.

use crate::lock::{DirLock, LockError, LOCK_FILE};
use crate::model::{self, FmuError, Model};
use crate::rng;
use crate::spec::{self, Spec, SpecError, METRICS};
use std::path::{Path, PathBuf};

/// Why a sweep was not prepared; nothing of it was written.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    #[error("{0} (build the FMUs with `ipc bundle`, or give --fmu-dir)")]
    Fmu(FmuError),
    #[error("cannot read SPEC {}: {source}", path.display())]
    ReadSpec { path: PathBuf, source: std::io::Error },
    /// The SPEC is refused (`source.field()` names the field).
    #[error("SPEC {}: {source}", path.display())]
    Spec { path: PathBuf, source: SpecError },
    #[error("a sweep folder (--out DIR) is needed unless it is a dry run")]
    NoFolder,
    #[error(transparent)]
    Lock(#[from] LockError),
    #[error("cannot create {}: {source}", path.display())]
    Create { path: PathBuf, source: std::io::Error },
    #[error("cannot write {}: {source}", path.display())]
    Write { path: PathBuf, source: std::io::Error },
    #[error("{}: {source}", path.display())]
    Path { path: PathBuf, source: std::io::Error },
    #[error("cannot open {}: {source}", path.display())]
    OpenFmu { path: PathBuf, source: std::io::Error },
    #[error("{}: {source}", path.display())]
    FmuArchive { path: PathBuf, source: zip::result::ZipError },
    #[error("{}: {entry}: {source}", path.display())]
    FmuEntry { path: PathBuf, entry: String, source: std::io::Error },
    #[error("{} is not readable; choose another --out", path.display())]
    Manifest { path: PathBuf },
    #[error("{} holds a sweep already ({runs} runs); pass --resume to continue it, or choose another --out", dir.display())]
    Exists { dir: PathBuf, runs: serde_json::Value },
    #[error(
        "the runs of {} differ from those of the sweep in {} (the SPEC changed); --resume continues the same sweep \
         only: choose another --out",
        spec.display(),
        dir.display()
    )]
    SpecChanged { spec: PathBuf, dir: PathBuf },
    #[error(
        "the FMUs in {} differ from those the sweep in {} started with; the results would mix two models: choose \
         another --out (or restore the FMUs)",
        fmu_dir.display(),
        dir.display()
    )]
    FmusChanged { fmu_dir: PathBuf, dir: PathBuf },
    #[error("the sweep in {} writes {format}; --format cannot change on --resume", dir.display())]
    FormatChanged { dir: PathBuf, format: String },
    #[error("{} exists but has no sweep.json; choose another --out", path.display())]
    StrayResults { path: PathBuf },
}

/// What to prepare.
pub struct Request {
    pub spec: PathBuf,
    /// The sweep folder; needed unless `dry_run`.
    pub out: Option<PathBuf>,
    pub fmu_dir: PathBuf,
    pub resume: bool,
    /// Results format, "csv" or "parquet"; `None` keeps the sweep's own (csv for a new one).
    pub format: Option<String>,
    /// Check and expand only; write nothing.
    pub dry_run: bool,
}

/// The outcome of [`prepare`].
pub enum Prepared {
    /// `dry_run`: what the sweep would be.
    DryRun { summary: String, runs: usize, columns: Vec<String> },
    /// The sweep folder holds a complete sweep definition, and this process holds its lock
    /// (hand it to the driver with [`DirLock::hand_over`]).
    Ready { summary: String, dir: PathBuf, manifest: PathBuf, lock: DirLock },
}

/// Check the SPEC and write the sweep folder (or check it on `resume`). Errors name the file,
/// the field and the fix; on error nothing is written.
pub fn prepare(req: &Request) -> Result<Prepared, PlanError> {
    let plant_fmu = req.fmu_dir.join("IPC_Plant.fmu");
    let controller_fmu = req.fmu_dir.join("IPC_Controller.fmu");
    let plant = model::read_fmu(&plant_fmu).map_err(PlanError::Fmu)?;
    let controller = model::read_fmu(&controller_fmu).map_err(PlanError::Fmu)?;
    let (text, spec) = load_spec(&req.spec, &plant, &controller)?;
    let runs = spec.expand(&plant, &controller).map_err(|source| PlanError::Spec { path: req.spec.clone(), source })?;
    let columns = spec.columns();
    let lines = run_lines(&spec, &runs);
    let hash = format!("{:016x}", rng::fnv1a(format!("{}\n{lines}", columns.join(",")).as_bytes()));
    let summary = spec.summary();
    if req.dry_run {
        return Ok(Prepared::DryRun { summary, runs: runs.len(), columns });
    }

    let out = absolute(req.out.as_deref().ok_or(PlanError::NoFolder)?)?;
    // The lock first, so that a second sweep is refused before it reads or writes the folder;
    // what this run created (the lock among it) goes again if the sweep is refused.
    let created_dir = !out.exists();
    std::fs::create_dir_all(&out).map_err(|source| PlanError::Create { path: out.to_path_buf(), source })?;
    let written = [LOCK_FILE, "spec.toml", "runs.jsonl", "runs.tmp", "sweep.json", "sweep.tmp"];
    let created: Vec<PathBuf> = written.iter().map(|f| out.join(f)).filter(|p| !p.exists()).collect();
    let lock = match DirLock::acquire(&out) {
        Ok(lock) => lock,
        Err(e) => {
            // Another sweep may hold the lock file, which stays; the folder goes only if empty.
            if created_dir {
                let _ = std::fs::remove_dir(&out);
            }
            return Err(e.into());
        }
    };
    match write_folder(req, &out, &spec, &text, &runs, &columns, &lines, &hash, &plant, &controller) {
        Ok(manifest) => Ok(Prepared::Ready { summary, dir: out, manifest, lock }),
        Err(e) => {
            for p in &created {
                let _ = std::fs::remove_file(p);
            }
            drop(lock);
            if created_dir {
                let _ = std::fs::remove_dir(&out);
            }
            Err(e)
        }
    }
}

/// Write the sweep folder `out` (or check it on `resume`); returns the manifest's path.
#[allow(clippy::too_many_arguments)]
fn write_folder(
    req: &Request,
    out: &Path,
    spec: &Spec,
    text: &str,
    runs: &[spec::Run],
    columns: &[String],
    lines: &str,
    hash: &str,
    plant: &Model,
    controller: &Model,
) -> Result<PathBuf, PlanError> {
    let plant_fmu = req.fmu_dir.join("IPC_Plant.fmu");
    let controller_fmu = req.fmu_dir.join("IPC_Controller.fmu");
    let manifest_path = out.join("sweep.json");
    let fmu_hashes = [fmu_hash(&plant_fmu)?, fmu_hash(&controller_fmu)?];
    let format = req.format.clone().unwrap_or_else(|| "csv".into());
    if manifest_path.exists() {
        let old: serde_json::Value = std::fs::read_to_string(&manifest_path)
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .ok_or_else(|| PlanError::Manifest { path: manifest_path.clone() })?;
        if !req.resume {
            return Err(PlanError::Exists { dir: out.to_path_buf(), runs: old["runs"].clone() });
        }
        if old["hash"].as_str() != Some(hash) {
            return Err(PlanError::SpecChanged { spec: req.spec.clone(), dir: out.to_path_buf() });
        }
        let old_fmus: Vec<&str> =
            old["fmu_hashes"].as_array().map(|v| v.iter().filter_map(|x| x.as_str()).collect()).unwrap_or_default();
        if old_fmus != fmu_hashes.iter().map(String::as_str).collect::<Vec<_>>() {
            return Err(PlanError::FmusChanged { fmu_dir: req.fmu_dir.clone(), dir: out.to_path_buf() });
        }
        let old_format = old["format"].as_str().unwrap_or("csv").to_string();
        if req.format.as_ref().is_some_and(|f| *f != old_format) {
            return Err(PlanError::FormatChanged { dir: out.to_path_buf(), format: old_format });
        }
    } else {
        for f in ["results.csv", "results.parquet"] {
            if out.join(f).exists() {
                return Err(PlanError::StrayResults { path: out.join(f) });
            }
        }
        std::fs::create_dir_all(&out).map_err(|source| PlanError::Create { path: out.to_path_buf(), source })?;
        let item_fields = spec.item_fields();
        let manifest = serde_json::json!({
            "format_version": 1,
            "name": spec.name,
            "spec_file": absolute(&req.spec)?,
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
            "fmu_dir": absolute(&req.fmu_dir)?,
            "fmu_hashes": fmu_hashes,
        });
        let spec_copy = out.join("spec.toml");
        std::fs::write(&spec_copy, text).map_err(|source| PlanError::Write { path: spec_copy.clone(), source })?;
        write_atomic(&out.join("runs.jsonl"), &lines)?;
        // The manifest last: a directory with sweep.json is a complete sweep definition.
        write_atomic(&manifest_path, &format!("{:#}\n", manifest))?;
    }
    Ok(manifest_path)
}

/// The run lines of runs.jsonl.
pub fn run_lines(spec: &Spec, runs: &[spec::Run]) -> String {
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
            "values": r.values.iter().map(|v| v.as_ref().map_or(serde_json::Value::Null, spec::AxisValue::json)).collect::<Vec<_>>(),
            "set": set,
        });
        s.push_str(&line.to_string());
        s.push('\n');
    }
    s
}

/// Content hash of an FMU archive: its entries' names and uncompressed bytes.
pub fn fmu_hash(path: &Path) -> Result<String, PlanError> {
    use std::io::Read;
    let file = std::fs::File::open(path).map_err(|source| PlanError::OpenFmu { path: path.to_path_buf(), source })?;
    let archive = |source| PlanError::FmuArchive { path: path.to_path_buf(), source };
    let mut z = zip::ZipArchive::new(file).map_err(archive)?;
    let mut names: Vec<String> = z.file_names().map(str::to_string).collect();
    names.sort();
    let mut all = Vec::new();
    for n in names {
        let mut e = z.by_name(&n).map_err(archive)?;
        all.extend_from_slice(n.as_bytes());
        e.read_to_end(&mut all).map_err(|source| PlanError::FmuEntry {
            path: path.to_path_buf(),
            entry: n.clone(),
            source,
        })?;
    }
    Ok(format!("{:016x}", rng::fnv1a(&all)))
}

fn write_atomic(path: &Path, text: &str) -> Result<(), PlanError> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text).map_err(|source| PlanError::Write { path: tmp.clone(), source })?;
    std::fs::rename(&tmp, path).map_err(|source| PlanError::Write { path: path.to_path_buf(), source })
}

fn absolute(p: &Path) -> Result<PathBuf, PlanError> {
    std::path::absolute(p).map_err(|source| PlanError::Path { path: p.to_path_buf(), source })
}

/// Load and check a SPEC file; the error names the file and the field.
pub fn load_spec(path: &Path, plant: &Model, controller: &Model) -> Result<(String, Spec), PlanError> {
    let text =
        std::fs::read_to_string(path).map_err(|source| PlanError::ReadSpec { path: path.to_path_buf(), source })?;
    let spec =
        Spec::parse(&text, plant, controller).map_err(|source| PlanError::Spec { path: path.to_path_buf(), source })?;
    Ok((text, spec))
}
