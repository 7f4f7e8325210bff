//! The panic hook at the FMI boundary (issue 13): a panic inside an FMI call reaches the
//! master's logger with its location, never the host's stderr; panics outside FMI calls go to
//! the hook installed before. One test in its own binary, as the hook is process-wide.

mod common;

use common::*;
use std::sync::atomic::{AtomicUsize, Ordering};

static HOST_HOOK_CALLS: AtomicUsize = AtomicUsize::new(0);

#[test]
fn panics_inside_fmi_calls_go_to_the_logger_not_to_the_host_hook() {
    // The "host's" hook, installed before the first FMI call (which installs ours on top).
    std::panic::set_hook(Box::new(|_| {
        HOST_HOOK_CALLS.fetch_add(1, Ordering::SeqCst);
    }));
    let f = Fmu::new("panics", false);
    f.init();
    assert_eq!(f.set_real(&[vr::u], &[PANIC_U]), OK);
    assert_eq!(f.step(0.0, 0.1), ERROR);
    assert_eq!(HOST_HOOK_CALLS.load(Ordering::SeqCst), 0, "the panic inside fmi2DoStep reached the host's hook");
    assert!(
        f.has_error_with(&["fmi2DoStep", "panic caught", "makes do_step panic", "common/mod.rs:"]),
        "message and location in the log: {}",
        f.log_text()
    );
    // Outside an FMI call the host's hook is in charge.
    let _ = std::panic::catch_unwind(|| panic!("a host panic"));
    assert_eq!(HOST_HOOK_CALLS.load(Ordering::SeqCst), 1);
    let _ = std::panic::take_hook();
}
