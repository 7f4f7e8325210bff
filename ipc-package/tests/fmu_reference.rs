//! `docs/fmu-reference.md` is the rendering of the FMUs' declarations
//! (`ipc_package::reference::markdown`). This test fails when the committed page differs and
//! prints the one command that rewrites it; with `IPC_WRITE_FMU_REFERENCE=1` it writes the page
//! instead (and says so), so regenerating and checking are the same code.

use ipc_package::reference::{markdown, PAGE, REGENERATE};
use std::path::Path;

#[test]
fn the_committed_fmu_reference_is_the_rendering_of_the_declarations() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("the workspace root");
    let path = root.join(PAGE);
    let rendered = markdown(ipc_package::FMUS);
    if std::env::var_os("IPC_WRITE_FMU_REFERENCE").is_some_and(|v| v == "1") {
        std::fs::write(&path, &rendered).unwrap_or_else(|e| panic!("cannot write {}: {e}", path.display()));
        eprintln!("wrote {}", path.display());
        return;
    }
    let committed = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}; write it with:\n  {REGENERATE}", path.display()));
    if committed != rendered {
        let first = committed
            .lines()
            .zip(rendered.lines())
            .position(|(a, b)| a != b)
            .unwrap_or_else(|| committed.lines().count().min(rendered.lines().count()));
        panic!(
            "{PAGE} is stale: it differs from the FMUs' declarations from line {} on\n  committed: {}\n  declared:  {}\nrewrite it with:\n  {REGENERATE}",
            first + 1,
            committed.lines().nth(first).unwrap_or("(end of file)"),
            rendered.lines().nth(first).unwrap_or("(end of file)"),
        );
    }
}
