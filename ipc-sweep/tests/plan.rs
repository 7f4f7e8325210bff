//! The sweep folder: a dry run needs none, a refused sweep leaves nothing it wrote (nor its
//! lock file) behind. The FMUs are packed from the model crates with a stand-in library: the
//! folder is prepared from their model descriptions only.

use ipc_sweep::plan::{prepare, Prepared, Request};
use std::path::{Path, PathBuf};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ipc-sweep-plan-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// IPC_Plant.fmu and IPC_Controller.fmu in `dir`, and a SPEC of 12 runs.
fn fmus_and_spec(dir: &Path) -> (PathBuf, PathBuf) {
    let fmu_dir = dir.join("fmu");
    let lib = dir.join("libstand-in.so");
    std::fs::write(&lib, b"stand-in library").unwrap();
    for spec in ipc_package::FMUS {
        ipc_package::pack(spec, &lib, &fmu_dir, &Default::default()).unwrap();
    }
    let spec = dir.join("spec.toml");
    std::fs::write(
        &spec,
        "[plant]\npendulum_length = { range = [0.3, 0.5], points = 3 }\nfriction_scale = [0.0, 2.0]\n",
    )
    .unwrap();
    (fmu_dir, spec)
}

fn request(spec: &Path, out: Option<PathBuf>, fmu_dir: &Path, dry_run: bool) -> Request {
    Request { spec: spec.to_path_buf(), out, fmu_dir: fmu_dir.to_path_buf(), resume: false, format: None, dry_run }
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

#[test]
fn a_dry_run_needs_no_folder_and_a_sweep_does() {
    let dir = scratch("dry");
    let (fmu_dir, spec) = fmus_and_spec(&dir);
    match prepare(&request(&spec, None, &fmu_dir, true)).unwrap() {
        Prepared::DryRun { runs, .. } => assert_eq!(runs, 12),
        Prepared::Ready { .. } => panic!("a dry run prepared a folder"),
    }
    let e = prepare(&request(&spec, None, &fmu_dir, false)).err().unwrap();
    assert!(matches!(e, ipc_sweep::plan::PlanError::NoFolder), "{e}");
    assert!(e.to_string().contains("--out DIR"), "{e}");
    let out = dir.join("sweep");
    match prepare(&request(&spec, Some(out.clone()), &fmu_dir, false)).unwrap() {
        Prepared::Ready { lock, .. } => drop(lock),
        Prepared::DryRun { .. } => panic!("not a dry run"),
    }
    assert_eq!(names(&out), ["runs.jsonl", "spec.toml", "sweep.json", "sweep.lock"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_sweep_that_fails_half_way_removes_what_it_wrote_and_its_lock() {
    let dir = scratch("half");
    let (fmu_dir, spec) = fmus_and_spec(&dir);
    let out = dir.join("sweep");
    // runs.jsonl goes through runs.tmp: a folder of that name fails the write after spec.toml.
    std::fs::create_dir_all(out.join("runs.tmp")).unwrap();
    let e = prepare(&request(&spec, Some(out.clone()), &fmu_dir, false)).err().unwrap();
    assert!(e.to_string().contains("runs.tmp"), "{e}");
    assert_eq!(names(&out), ["runs.tmp"], "only what was there before stays");
    // The lock is released: the next sweep into the folder is not refused for it.
    std::fs::remove_dir(out.join("runs.tmp")).unwrap();
    assert!(matches!(prepare(&request(&spec, Some(out.clone()), &fmu_dir, false)), Ok(Prepared::Ready { .. })));
    std::fs::remove_dir_all(&dir).unwrap();
}
