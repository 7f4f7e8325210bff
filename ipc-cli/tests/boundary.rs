//! The `ipc` binary links the FMU models for their declarations, never the FMU libraries' C ABI:
//! an `fmi2*` symbol defined in it would be a second copy of an FMU inside the tool.

#[test]
fn the_binary_defines_no_fmi2_function() {
    let exe = env!("CARGO_BIN_EXE_ipc");
    let out = std::process::Command::new("nm")
        .args(["--defined-only", exe])
        .output()
        .expect("nm (binutils) lists the binary's symbols");
    assert!(out.status.success(), "nm failed: {}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.lines().count() > 100, "nm found almost no symbols: the binary may be stripped");
    let fmi: Vec<&str> = text.lines().filter(|l| l.split_whitespace().last().is_some_and(|s| s.starts_with("fmi2"))).collect();
    assert!(fmi.is_empty(), "the ipc binary defines FMI functions: {fmi:?}");
}

/// The linker may drop unreferenced exports, so the symbol check alone would not see a linked FMU
/// library crate: the dependency graph must not contain one either.
#[test]
fn the_binary_does_not_depend_on_an_fmu_library_crate() {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = std::process::Command::new(cargo)
        .args(["tree", "--offline", "-p", "ipc-cli", "-e", "normal", "--prefix", "none", "--format", "{p}"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo tree runs");
    assert!(out.status.success(), "cargo tree failed: {}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("ipc-plant-model"), "the tree should hold the plant model: {text}");
    for lib in ["ipc-plant-fmi2 ", "ipc-controller-fmi2 "] {
        assert!(!text.lines().any(|l| l.starts_with(lib)), "ipc-cli depends on {lib}:\n{text}");
    }
}
