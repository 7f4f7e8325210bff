//! Where the tests find the public real recordings, shared by the test crates through
//! `#[path = ".../tests/support/real_data.rs"] mod real_data;`.
//!
//! The recordings are other labs' data and are not committed here. They are looked for, in this
//! order, in `../shared/data/real/` beside the checkout (the team's machines and CI) and in
//! `data/real/` inside it (filled by `bash scripts/get-data.sh`, ignored by git). Where neither
//! holds the file, the test returns early and writes one line to `target/test-skips.txt`, which
//! `scripts/test.sh` counts and lists at the end. Under CI (`CI` set and not "false") a missing
//! recording fails the test instead: there every test must run.

use std::io::Write;
use std::path::{Path, PathBuf};

/// The checkout's root: the parent of the crate whose tests include this file.
fn checkout() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn in_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| !v.is_empty() && v != "false" && v != "0")
}

/// The path of the recording `relative` (e.g. `cartpole-ini/episodes`), or `None` after recording
/// the skip of `test`.
pub fn real_data(relative: &str, test: &str) -> Option<PathBuf> {
    let root = checkout();
    let places = [root.join("../shared/data/real"), root.join("data/real")];
    if let Some(found) = places.iter().map(|dir| dir.join(relative)).find(|p| p.exists()) {
        return Some(found);
    }
    let reason = format!(
        "{test}: needs the recording {relative}, found in neither {} nor {}; \
         fetch it with `bash scripts/get-data.sh`",
        places[0].display(),
        places[1].display()
    );
    assert!(!in_ci(), "under CI every test must run, and this one cannot: {reason}");
    eprintln!("skipped {reason}");
    let log = root.join("target/test-skips.txt");
    if let Ok(mut f) = std::fs::OpenOptions::new().create(true).append(true).open(&log) {
        let _ = writeln!(f, "{reason}");
    }
    None
}
