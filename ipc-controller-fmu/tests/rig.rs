//! IPC_Controller's model on a hardware back-end, against the rig emulator in a thread of this
//! process (UDP on 127.0.0.1): the velocity estimator's default, keyed links (the key never in
//! a log or error text). The instance is driven through `fmi2_export::instance::Instance`, its
//! log captured through fmi-sys's C logger helper into the `log` crate (Rust cannot define the
//! C-variadic logger callback). Every loop is bounded in steps, every emulator in run time.

use fmi2_export::instance::Instance;
use fmi2_export::Logger;
use ipc_controller_fmu::{vr, ControllerFmu};
use ipc_rig_emulator::{EmulatorConfig, LocalLink, LocalRig};
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, Once};
use std::time::Duration;

// ---- log capture ------------------------------------------------------------------------

struct Capture;
static CAPTURE: Capture = Capture;
static LOGS: Mutex<BTreeMap<String, Vec<(log::Level, String)>>> = Mutex::new(BTreeMap::new());

impl log::Log for Capture {
    fn enabled(&self, _: &log::Metadata) -> bool {
        true
    }
    fn log(&self, r: &log::Record) {
        // Called from C through fmi-sys: must not panic.
        let mut logs = LOGS.lock().unwrap_or_else(|e| e.into_inner());
        logs.entry(r.target().to_string()).or_default().push((r.level(), r.args().to_string()));
    }
    fn flush(&self) {}
}

fn install_capture() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        log::set_logger(&CAPTURE).expect("no other logger in the test binary");
        log::set_max_level(log::LevelFilter::Trace);
    });
}

fn logs_of(name: &str) -> Vec<(log::Level, String)> {
    LOGS.lock().unwrap_or_else(|e| e.into_inner()).get(name).cloned().unwrap_or_default()
}

fn log_text(name: &str) -> String {
    logs_of(name).iter().map(|(l, m)| format!("[{l}] {m}\n")).collect()
}

fn unique_name(prefix: &str) -> String {
    static N: AtomicU64 = AtomicU64::new(0);
    format!("{prefix}-{}", N.fetch_add(1, Ordering::Relaxed))
}

// ---- an instance --------------------------------------------------------------------------

struct Controller {
    inst: Instance<ControllerFmu>,
    name: String,
}

impl Controller {
    /// Instantiated, experiment set up, in initialisation mode, with `io_backend = url`.
    fn new(url: &str, logging_on: bool) -> Controller {
        install_capture();
        let name = unique_name("rig-test");
        let logger = Logger::new(Some(fmi_sys::fmi2::logger::callback_logger_handler), std::ptr::null_mut(), &name, logging_on);
        let mut inst: Instance<ControllerFmu> = Instance::new(logger, None);
        inst.setup_experiment(None, 0.0, None).unwrap();
        inst.enter_initialization_mode().unwrap();
        inst.set_string(&[vr::io_backend], vec![url.to_string()]).unwrap();
        // generous: a loaded machine must not produce spurious time-outs here
        inst.set_real(&[vr::io_timeout], &[0.5]).unwrap();
        Controller { inst, name }
    }

    fn real(&mut self, vr: u32) -> f64 {
        let mut y = [0.0];
        self.inst.get_real(&[vr], &mut y).unwrap();
        y[0]
    }

    fn integer(&mut self, vr: u32) -> i32 {
        let mut y = [0];
        self.inst.get_integer(&[vr], &mut y).unwrap();
        y[0]
    }

    fn log(&self) -> String {
        log_text(&self.name)
    }

    /// Step `n` times from step `k0` at 1 ms; theta_used after each step.
    fn run(&mut self, k0: usize, n: usize) -> Vec<f64> {
        (k0..k0 + n)
            .map(|k| {
                self.inst.do_step(k as f64 * H, H).unwrap_or_else(|e| panic!("step {k}: {e:?}\n{}", self.log()));
                self.real(vr::theta_used)
            })
            .collect()
    }
}

const H: f64 = 1e-3;

fn paper_start() -> EmulatorConfig {
    let mut c = EmulatorConfig::default();
    c.set("x0", 0.7).unwrap();
    c.set("theta0", 8f64.to_radians()).unwrap();
    c
}

fn udp_rig(config: EmulatorConfig) -> LocalRig {
    LocalRig::spawn(config, LocalLink::Udp, Duration::from_secs(60), false).unwrap()
}

// ---- A: the velocity estimator's default ---------------------------------------------------

/// Only io_backend set: the default `auto` takes the filtered derivative, says so in one log
/// line with the cut-off, and the law balances the pendulum from 8 deg.
#[test]
fn rig_with_defaults_uses_the_filtered_derivative_and_balances() {
    let rig = udp_rig(paper_start());
    let mut c = Controller::new(&rig.url, true);
    c.inst.exit_initialization_mode().unwrap_or_else(|e| panic!("{e:?}\n{}", c.log()));
    let chosen: Vec<String> = logs_of(&c.name)
        .into_iter()
        .map(|(_, m)| m)
        .filter(|m| m.contains("filtered derivative"))
        .collect();
    assert_eq!(chosen.len(), 1, "one line on the estimator: {}", c.log());
    assert!(chosen[0].contains("velocity_estimator = auto") && chosen[0].contains("estimator_cutoff = 20 Hz"), "{}", chosen[0]);
    let theta = c.run(0, 6000);
    let late = theta[5000..].iter().fold(0f64, |a, t| a.max(t.abs()));
    assert!(late < 2f64.to_radians(), "not balanced: |theta| up to {} deg after 5 s", late.to_degrees());
    assert!(c.real(vr::x_dot_used).is_finite());
    assert_eq!(c.integer(vr::fault_code), 0, "{}", c.log());
}

/// An explicit `none` with a rig stays refused, with the fix; an explicit
/// `filtered_derivative` keeps working and names itself.
#[test]
fn explicit_estimator_settings_keep_their_meaning() {
    let rig = udp_rig(paper_start());
    let mut c = Controller::new(&rig.url, true);
    c.inst.set_integer(&[vr::velocity_estimator], &[0]).unwrap();
    let text = c.inst.exit_initialization_mode().unwrap_err().message;
    assert!(text.contains("velocity_estimator = none") && text.contains("auto (2, the default)"), "{text}");

    let mut c = Controller::new(&rig.url, true);
    c.inst.set_integer(&[vr::velocity_estimator], &[1]).unwrap();
    c.inst.set_real(&[vr::estimator_cutoff], &[15.0]).unwrap();
    c.inst.exit_initialization_mode().unwrap_or_else(|e| panic!("{e:?}\n{}", c.log()));
    let text = c.log();
    assert!(text.contains("(velocity_estimator = filtered_derivative), cut-off estimator_cutoff = 15 Hz"), "{text}");
}

/// In fmi mode `auto` is `none`: the law uses the velocity inputs.
#[test]
fn auto_in_fmi_mode_uses_the_velocity_inputs() {
    let mut c = Controller::new("fmi", true);
    c.inst.exit_initialization_mode().unwrap();
    c.inst.set_real(&[vr::x_dot, vr::theta_dot], &[0.25, -0.5]).unwrap();
    assert_eq!((c.real(vr::x_dot_used), c.real(vr::theta_dot_used)), (0.25, -0.5));
    assert!(!c.log().contains("filtered derivative"), "{}", c.log());
}
