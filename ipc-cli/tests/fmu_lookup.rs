//! Which FMUs `ipc` uses when it is a link into another checkout: the documented order
//! (--fmu-dir, $IPC_FMU_DIR, the checkout containing the current folder, next to the binary),
//! said on standard error with the absolute path on every run.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

/// A second "clone": a workspace with ipc-cli as a member, no FMUs built, and a subfolder.
fn clone_without_fmus(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ipc-fmu-lookup-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("docs/deep")).unwrap();
    std::fs::write(dir.join("Cargo.toml"), "[workspace]\nmembers = [\"ipc-sim\", \"ipc-cli\"]\n").unwrap();
    dir.canonicalize().unwrap()
}

fn demo_in(cwd: &Path, env: &[(&str, &str)]) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_ipc"));
    cmd.arg("demo").current_dir(cwd).stdin(Stdio::null()).env_remove("IPC_FMU_DIR").env_remove("CARGO_TARGET_DIR");
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.output().unwrap()
}

/// The one line naming the FMU folder.
fn fmu_line(out: &Output) -> String {
    let e = String::from_utf8_lossy(&out.stderr);
    e.lines().find(|l| l.starts_with("ipc demo: FMUs from ")).unwrap_or_else(|| panic!("no FMU line: {e}")).to_string()
}

#[test]
fn inside_a_checkout_its_own_fmus_are_used_even_when_not_built() {
    let clone = clone_without_fmus("inside");
    let out = demo_in(&clone.join("docs/deep"), &[]);
    let expected = clone.join("target/fmu");
    assert!(fmu_line(&out).contains(&format!("FMUs from {} (the checkout", expected.display())), "{}", fmu_line(&out));
    // Not this binary's checkout's FMUs: the run fails and says where it looked.
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains(&format!("{}/IPC_Plant.fmu", expected.display())));
    assert!(!clone.join("docs/deep/target").exists(), "a failed demo wrote its report folder");
    std::fs::remove_dir_all(&clone).unwrap();
}

#[test]
fn the_environment_comes_before_the_checkout_and_the_option_before_both() {
    let clone = clone_without_fmus("env");
    let out = demo_in(&clone, &[("IPC_FMU_DIR", "elsewhere/fmu")]);
    // Relative to the current folder, printed absolute.
    let line = fmu_line(&out);
    assert!(line.contains(&format!("FMUs from {} ($IPC_FMU_DIR)", clone.join("elsewhere/fmu").display())), "{line}");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_ipc"));
    let out =
        cmd.args(["demo", "--fmu-dir", "given"]).current_dir(&clone).env("IPC_FMU_DIR", "elsewhere").output().unwrap();
    let line = fmu_line(&out);
    assert!(line.contains(&format!("FMUs from {} (--fmu-dir)", clone.join("given").display())), "{line}");
    std::fs::remove_dir_all(&clone).unwrap();
}

#[test]
fn outside_any_checkout_the_fmus_next_to_the_binary_are_used() {
    // The temporary folder's ancestors hold no workspace with ipc-cli (checked, not assumed).
    let outside = clone_without_fmus("outside");
    std::fs::remove_file(outside.join("Cargo.toml")).unwrap();
    let in_checkout = outside.ancestors().any(|d| {
        std::fs::read_to_string(d.join("Cargo.toml"))
            .is_ok_and(|t| t.contains("[workspace]") && t.contains("\"ipc-cli\""))
    });
    assert!(!in_checkout, "{} lies inside a checkout: the test needs a folder outside one", outside.display());
    let out = demo_in(&outside, &[]);
    let exe = Path::new(env!("CARGO_BIN_EXE_ipc")).canonicalize().unwrap();
    let beside = exe.parent().unwrap().parent().unwrap().join("fmu");
    let line = fmu_line(&out);
    assert!(line.contains(&format!("FMUs from {} (next to the ipc binary", beside.display())), "{line}");
    std::fs::remove_dir_all(&outside).unwrap();
}
