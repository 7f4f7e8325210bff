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
