//! `ipc identify` on several files of the shared cart-pole recordings (`../shared/data/real`):
//! a folder, a glob pattern, the input checks and an end-to-end run on four episodes.

use std::path::PathBuf;
use std::process::{Command, Output};

#[path = "../../tests/support/real_data.rs"]
mod real_data;

fn episodes_dir(test: &str) -> Option<PathBuf> {
    real_data::real_data("cartpole-ini/episodes", test)
}

/// A fresh folder for one test's files.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ipc-identify-input-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn ipc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ipc")).arg("identify").args(args).output().unwrap()
}

const CARTPOLE: [&str; 8] =
    ["--column", "theta=angle", "--column", "x=position", "--column", "F=Q", "--scale", "F=6.21"];

#[test]
fn a_glob_pattern_reads_its_files_and_the_checks_name_the_missing_force() {
    let Some(episodes) = episodes_dir("a_glob_pattern_reads_its_files_and_the_checks_name_the_missing_force") else { return };
    let pattern = episodes.join("Experiment-[0-3].csv").display().to_string();
    let out_dir = scratch("glob");
    // The pattern is passed unexpanded (no shell): the tool expands it. Without F the moving
    // cart is refused before any fitting, with the fix.
    let out = ipc(&[&pattern, "--out", out_dir.to_str().unwrap(), "--column", "theta=angle", "--column", "x=position"]);
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(!out.status.success());
    assert!(stdout.contains("read 4 files: 4 episodes"), "{stdout}");
    assert!(stdout.contains("angle unwrapped"), "{stdout}");
    assert!(stderr.contains("the cart moves") && stderr.contains("--column F=NAME"), "{stderr}");
    assert!(!out_dir.join("result.json").exists());
    // A pattern or a folder without CSV files, and a missing file, are named.
    let empty = scratch("empty");
    for arg in [empty.join("*.csv").display().to_string(), empty.display().to_string()] {
        let out = ipc(&[&arg, "--out", out_dir.to_str().unwrap()]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && stderr.contains("no CSV file there"), "{stderr}");
    }
    let out = ipc(&[empty.join("gone.csv").to_str().unwrap(), "--out", out_dir.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot read"), "{}", String::from_utf8_lossy(&out.stderr));
}

/// The identification itself on four episodes (about 10 s on a quiet core): every file written,
/// the episodes and their scores in result.json, the report and the terminal.
#[test]
fn four_cartpole_episodes_from_a_folder_end_to_end() {
    let Some(episodes) = episodes_dir("four_cartpole_episodes_from_a_folder_end_to_end") else { return };
    let dir = scratch("folder");
    for k in [0, 1, 2, 10] {
        let name = format!("Experiment-{k}.csv");
        std::fs::copy(episodes.join(&name), dir.join(&name)).unwrap();
    }
    let params = dir.join("rig.toml");
    std::fs::write(&params, "[plant]\ncart_mass = 0.25175\npendulum_mass = 0.06525\npendulum_length = 0.26333\n")
        .unwrap();
    // --out relative to the current folder, the files it wrote named absolute.
    let out_dir = dir.canonicalize().unwrap().join("out");
    let mut args = vec![dir.to_str().unwrap(), "--out", "out"];
    args.extend(CARTPOLE);
    args.extend(["--theta-sign", "-1", "--params", params.to_str().unwrap(), "--max-effects", "1"]);
    let out = Command::new(env!("CARGO_BIN_EXE_ipc")).arg("identify").args(&args).current_dir(&dir).output().unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{stdout}\n{stderr}");
    assert!(stdout.contains("read 4 files: 4 episodes"), "{stdout}");
    // Natural order: Experiment-10 after Experiment-2.
    let order: Vec<usize> = ["Experiment-0.csv", "Experiment-1.csv", "Experiment-2.csv", "Experiment-10.csv"]
        .iter()
        .map(|n| stdout.rfind(&format!("  {n} ")).unwrap_or_else(|| panic!("{n} not listed:\n{stdout}")))
        .collect();
    assert!(order.windows(2).all(|w| w[0] < w[1]), "{stdout}");
    assert!(stdout.contains("held-out") && stdout.contains(" rad RMS") && stdout.contains(" m;"), "{stdout}");
    for f in ["result.json", "parameters.ssv", "start_values.json", "report.html"] {
        assert!(stdout.contains(&format!("wrote {}", out_dir.join(f).display())), "{f}:\n{stdout}");
    }
    let result: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("result.json")).unwrap()).unwrap();
    let episodes = result["episodes"].as_array().unwrap();
    assert_eq!(episodes.len(), 4);
    for e in episodes {
        assert!(e["windows"].as_u64().unwrap() >= 1, "{e}");
        for model in ["rmse_nominal", "rmse_extended"] {
            assert!(e[model]["theta_rad"].as_f64().unwrap() > 0.0, "{e}");
            assert!(e[model]["x_m"].as_f64().unwrap() > 0.0, "{e}");
        }
    }
    assert!(result["reader_notes"].as_array().unwrap().iter().any(|n| n.as_str().unwrap().contains("unwrapped")));
    let html = std::fs::read_to_string(out_dir.join("report.html")).unwrap();
    assert!(html.contains("<h2>Episodes</h2>") && html.contains("Experiment-10.csv"));
    // The fitted model reads back as --params (start_values.json as ipc identify wrote it).
    let again = ipc(&[
        "--params",
        out_dir.join("start_values.json").to_str().unwrap(),
        "--out",
        dir.join("out2").to_str().unwrap(),
        "--horizon",
        "0",
        dir.join("Experiment-0.csv").to_str().unwrap(),
        "--column",
        "theta=angle",
        "--column",
        "x=position",
        "--column",
        "F=Q",
    ]);
    // The parameters are accepted; the run stops at the (deliberately) invalid horizon.
    let stderr = String::from_utf8_lossy(&again.stderr);
    assert!(stderr.contains("--horizon must be > 0"), "{stderr}");
}
