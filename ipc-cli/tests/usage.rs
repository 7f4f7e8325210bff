//! What a user meets on a mistake, through the built binary: usage errors exit 2, failures 1,
//! every file error names its path once, a refused command leaves nothing behind, a closed
//! pipe is no panic.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn ipc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ipc")).args(args).stdin(Stdio::null()).output().unwrap()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A fresh folder for one test's files.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ipc-usage-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// IPC_Plant.fmu and IPC_Controller.fmu packed with a stand-in library: enough for what reads
/// only their model descriptions (the SPEC check of `ipc sweep`).
fn description_only_fmus(dir: &Path) -> PathBuf {
    let lib = dir.join("libstand-in.so");
    std::fs::write(&lib, b"stand-in").unwrap();
    let fmu_dir = dir.join("fmu");
    for spec in ipc_package::FMUS {
        ipc_package::pack(spec, &lib, &fmu_dir, &Default::default()).unwrap();
    }
    fmu_dir
}

/// A free swing's CSV (time, theta, theta_dot; hanging at pi, 1 s period) written into `dir`:
/// what these tests need is a well-formed log, not a real one (a clone has no ../shared).
fn free_swing(dir: &Path) -> String {
    let mut text = String::from("time,theta,theta_dot\n");
    for i in 0..3000 {
        let t = i as f64 * 1e-3;
        let w = std::f64::consts::TAU;
        let decay = (-0.05 * t).exp();
        text += &format!("{t},{},{}\n", std::f64::consts::PI + 0.5 * (w * t).cos() * decay, -0.5 * w * (w * t).sin() * decay);
    }
    let path = dir.join("free_swing.csv");
    std::fs::write(&path, text).unwrap();
    path.to_str().unwrap().to_string()
}

#[test]
fn usage_errors_exit_2_and_name_the_argument() {
    let cases: [(&[&str], &str); 6] = [
        (&["rig", "--listen", "127.0.0.1:5005"], "only udp://IP:PORT"),
        (&["identify", "data.csv", "--out", "x", "--min-gain", "0.9"], "--min-gain <G>': must be a number of at least 1"),
        (&["rig", "--listen", "udp://127.0.0.1:0", "--set", "pendulum_lenght=0.3"], "pendulum_lenght"),
        (&["rig", "--listen", "udp://127.0.0.1:0", "--fault", "boom:5"], "--fault boom:5: unknown fault"),
        (&["identify", "data.csv", "--out", "x", "--column", "angle=theta"], "'angle' is no signal"),
        (&["sweep", "spec.toml", "--out", "x", "--scheduler", "ucx://head:8786"], "ucx://head:8786"),
    ];
    for (args, says) in cases {
        let out = ipc(args);
        let e = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {e}");
        assert!(e.contains(says), "{args:?}: {e}");
    }
}

/// `--min-gain` reaches the search: the swing's length, named at the default, is not named when
/// the gain asked for is beyond any, and the stop says which gain it asked for.
#[test]
fn min_gain_decides_what_is_named() {
    let dir = scratch("min-gain");
    let swing = free_swing(&dir);
    let result = |out: &str, extra: &[&str]| -> serde_json::Value {
        let out_dir = dir.join(out);
        let mut args = vec!["identify", &swing, "--out", out_dir.to_str().unwrap()];
        args.extend(extra);
        let run = ipc(&args);
        assert!(run.status.success(), "{extra:?}: {}", stderr(&run));
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("result.json")).unwrap()).unwrap()
    };
    let default = result("default", &[]);
    assert_ne!(default["cause"], "none", "{default}");
    let strict = result("strict", &["--min-gain", "1000000"]);
    assert_eq!(strict["cause"], "none", "{strict}");
    assert_eq!(strict["stop"]["kind"], "gain_too_small", "{strict}");
    assert!(strict["stop"]["text"].as_str().unwrap().contains("at least 1000000 counts, `--min-gain`"), "{strict}");
}

#[test]
fn a_column_option_that_does_not_fit_the_file_is_a_usage_error() {
    let swing = free_swing(&scratch("column"));
    let out = ipc(&["identify", &swing, "--out", "x", "--column", "theta=angle"]);
    let e = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{e}");
    assert!(e.contains("'angle'") && e.contains("time, theta, theta_dot"), "{e}");
}

#[test]
fn a_missing_file_is_named_once() {
    let dir = scratch("missing");
    let nope = dir.join("nope");
    let nope_csv = dir.join("nope.csv");
    let cases: [Vec<&str>; 3] = [
        vec!["identify", nope_csv.to_str().unwrap(), "--out", "x"],
        vec!["bundle", "--no-build", "--native", "--extra-binaries", nope.to_str().unwrap()],
        vec!["demo", "--fmu-dir", nope.to_str().unwrap(), "--out", "x"],
    ];
    for args in cases {
        let out = ipc(&args);
        let e = stderr(&out);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {e}");
        assert!(e.contains(nope.to_str().unwrap()), "{args:?}: the path is not named: {e}");
        assert_eq!(e.matches("os error 2").count(), 1, "{args:?}: {e}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_params_value_out_of_range_names_the_parameter_and_its_range() {
    let dir = scratch("params");
    let params = dir.join("P.toml");
    std::fs::write(&params, "cart_mass = -2\n").unwrap();
    let out =
        ipc(&["identify", &free_swing(&dir), "--out", dir.join("id").to_str().unwrap(), "--params", params.to_str().unwrap()]);
    let e = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{e}");
    assert!(e.contains("P.toml: cart_mass: must be a finite value > 0 kg, got -2"), "{e}");
    assert!(!dir.join("id").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_dry_run_needs_no_out() {
    let dir = scratch("dry");
    let fmu_dir = description_only_fmus(&dir);
    let spec = dir.join("spec.toml");
    std::fs::write(&spec, "[plant]\npendulum_length = [0.3, 0.4]\n").unwrap();
    let out = ipc(&["sweep", spec.to_str().unwrap(), "--dry-run", "--fmu-dir", fmu_dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(String::from_utf8_lossy(&out.stdout).starts_with("4 runs"), "{}", String::from_utf8_lossy(&out.stdout));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A SPEC's shape is checked before anything is written: an unknown key is named with its
/// table's closest key, a wrong type down to the list item; both are the file's fault (exit 1).
#[test]
fn a_spec_s_unknown_key_or_wrong_type_is_named_before_anything_is_written() {
    let dir = scratch("spec-shape");
    let fmu_dir = description_only_fmus(&dir);
    let out_dir = dir.join("sweep");
    for (text, says) in [
        ("[sweep]\nsampels = 5\n", "SPEC.toml: sweep.sampels: unknown key (did you mean samples?)"),
        ("[plant]\nend_stops = [false, 1]\n", "SPEC.toml: plant.end_stops[1]: expected true or false, found integer"),
    ] {
        let spec = dir.join("SPEC.toml");
        std::fs::write(&spec, text).unwrap();
        let out = ipc(&[
            "sweep",
            spec.to_str().unwrap(),
            "--out",
            out_dir.to_str().unwrap(),
            "--prepare",
            "--fmu-dir",
            fmu_dir.to_str().unwrap(),
        ]);
        let e = stderr(&out);
        assert_eq!(out.status.code(), Some(1), "{text}: {e}");
        assert!(e.contains(says), "{text}: {e}");
        assert!(!out_dir.exists(), "the sweep folder was created");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_unreachable_scheduler_is_named_before_anything_is_written() {
    let dir = scratch("scheduler");
    let fmu_dir = description_only_fmus(&dir);
    let spec = dir.join("spec.toml");
    std::fs::write(&spec, "[plant]\npendulum_length = [0.3, 0.4]\n").unwrap();
    // A port that was free a moment ago: nothing listens there.
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let address = format!("tcp://127.0.0.1:{port}");
    let out_dir = dir.join("sweep");
    // Any existing file passes the check that a Python is there; the driver is never started.
    let python = env!("CARGO_BIN_EXE_ipc");
    let args = ["sweep", spec.to_str().unwrap(), "--out", out_dir.to_str().unwrap(), "--fmu-dir"];
    let out = ipc(&[&args[..], &[fmu_dir.to_str().unwrap(), "--scheduler", &address, "--python", python]].concat());
    let e = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{e}");
    assert!(e.contains(&format!("the Dask scheduler at {address} cannot be reached")), "{e}");
    assert!(!out_dir.exists(), "the sweep folder was created");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn extra_binaries_that_are_not_libraries_are_refused_by_name() {
    let dir = scratch("extra");
    let extra = dir.join("extra");
    std::fs::create_dir_all(extra.join("win64")).unwrap();
    std::fs::write(extra.join("win64/IPC_Plant.dll"), b"12345678").unwrap();
    let out_dir = dir.join("out");
    let out = ipc(&[
        "bundle",
        "--no-build",
        "--native",
        "--extra-binaries",
        extra.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    let e = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{e}");
    assert!(e.contains("IPC_Plant.dll is a text file (8 bytes), not a win64 library"), "{e}");
    assert!(!out_dir.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `ipc completions zsh | head`: the reader is gone before ipc writes (the read end is closed
/// before the start), so the write meets a broken pipe every time.
#[cfg(unix)]
#[test]
fn a_closed_pipe_ends_the_output_without_a_panic() {
    use std::os::unix::process::ExitStatusExt;
    for args in [&["completions", "zsh"][..], &["--help"][..], &["sweep", "--help"][..]] {
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let out =
            Command::new(env!("CARGO_BIN_EXE_ipc")).args(args).stdout(writer).stderr(Stdio::piped()).output().unwrap();
        let e = stderr(&out);
        assert!(!e.contains("panicked") && !e.contains("Broken pipe"), "{args:?}: {e}");
        let quiet = out.status.success() || out.status.signal() == Some(libc::SIGPIPE);
        assert!(quiet, "{args:?}: {:?} {e}", out.status);
    }
}
