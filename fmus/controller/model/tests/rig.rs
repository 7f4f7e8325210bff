//! IPC_Controller's model on a hardware back-end, against the rig emulator in a thread of this
//! process (UDP on 127.0.0.1): the velocity estimator's default, keyed links (the key never in
//! a log or error text). The instance is driven through `fmi_export::instance::Instance`, its
//! log captured through fmi-sys's C logger helper into the `log` crate (Rust cannot define the
//! C-variadic logger callback). Every loop is bounded in steps, every emulator in run time.

use fmi_export::fmi2::abi::{Boolean, Integer, Real};
use fmi_export::instance::Instance;
use fmi_export::Logger;
use ipc_controller_model::{vr, ControllerFmu};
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
        inst.set::<Real>(&[vr::io_timeout], &[0.5]).unwrap();
        Controller { inst, name }
    }

    fn real(&mut self, vr: u32) -> f64 {
        let mut y = [0.0];
        self.inst.get::<Real>(&[vr], &mut y).unwrap();
        y[0]
    }

    fn integer(&mut self, vr: u32) -> i32 {
        let mut y = [0];
        self.inst.get::<Integer>(&[vr], &mut y).unwrap();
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
    c.inst.set::<Integer>(&[vr::velocity_estimator], &[0]).unwrap();
    let text = c.inst.exit_initialization_mode().unwrap_err().message;
    assert!(text.contains("velocity_estimator = none") && text.contains("auto (2, the default)"), "{text}");

    let mut c = Controller::new(&rig.url, true);
    c.inst.set::<Integer>(&[vr::velocity_estimator], &[1]).unwrap();
    c.inst.set::<Real>(&[vr::estimator_cutoff], &[15.0]).unwrap();
    c.inst.exit_initialization_mode().unwrap_or_else(|e| panic!("{e:?}\n{}", c.log()));
    let text = c.log();
    assert!(text.contains("(velocity_estimator = filtered_derivative), cut-off estimator_cutoff = 15 Hz"), "{text}");
}

/// In fmi mode `auto` is `none`: the law uses the velocity inputs.
#[test]
fn auto_in_fmi_mode_uses_the_velocity_inputs() {
    let mut c = Controller::new("fmi", true);
    c.inst.exit_initialization_mode().unwrap();
    c.inst.set::<Real>(&[vr::x_dot, vr::theta_dot], &[0.25, -0.5]).unwrap();
    assert_eq!((c.real(vr::x_dot_used), c.real(vr::theta_dot_used)), (0.25, -0.5));
    assert!(!c.log().contains("filtered derivative"), "{}", c.log());
}

// ---- B: keyed links -------------------------------------------------------------------------

/// A key whose raw bytes are printable, so that "the raw key is not in the text" means something.
const RAW_KEY: &[u8; 32] = b"CorrectHorseBatteryStaple-2024!x";

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// A key file with `RAW_KEY` (or `bytes`) in hex, in a fresh temporary directory.
fn key_file(tag: &str, bytes: &[u8]) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(unique_name(&format!("ipc-rig-key-{}-{tag}", std::process::id())));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("rig.key");
    std::fs::write(&path, format!("{}\n", hex(bytes))).unwrap();
    path
}

fn key_of(bytes: &[u8]) -> ipc_rig::RigKey {
    ipc_rig::RigKey::from_hex(hex(bytes).as_bytes(), "test").unwrap()
}

/// No form of the key in `text`: hex in either case, raw bytes.
fn assert_no_key(text: &str, bytes: &[u8]) {
    let h = hex(bytes);
    for form in [h.clone(), h.to_uppercase(), String::from_utf8_lossy(bytes).into_owned()] {
        assert!(!text.contains(&form), "the key ({form}) appears in: {text}");
    }
    // nor a long piece of it
    assert!(!text.contains(&h[..16]) && !text.contains(&String::from_utf8_lossy(&bytes[..12]).into_owned()), "{text}");
}

/// With the same key on both sides the pendulum is balanced exactly as on an unkeyed link
/// (the same trajectory, bit for bit), the log says the link is keyed, and no form of the key
/// is in the log.
#[test]
fn keyed_link_balances_as_without_a_key() {
    let plain = udp_rig(paper_start());
    let mut c = Controller::new(&plain.url, true);
    c.inst.exit_initialization_mode().unwrap();
    let reference = c.run(0, 6000);

    let path = key_file("balance", RAW_KEY);
    let keyed = LocalRig::spawn_keyed(paper_start(), LocalLink::Udp, Duration::from_secs(60), false, Some(key_of(RAW_KEY))).unwrap();
    let mut c = Controller::new(&keyed.url, true);
    c.inst.set_string(&[vr::io_key_file], vec![path.display().to_string()]).unwrap();
    c.inst.exit_initialization_mode().unwrap_or_else(|e| panic!("{e:?}\n{}", c.log()));
    let theta = c.run(0, 6000);
    assert_eq!(theta, reference);
    let late = theta[5000..].iter().fold(0f64, |a, t| a.max(t.abs()));
    assert!(late < 2f64.to_radians(), "not balanced: {} deg", late.to_degrees());
    assert_eq!((c.integer(vr::fault_code), c.integer(vr::io_auth_failures), c.integer(vr::io_replayed_frames)), (0, 0, 0));
    let text = c.log();
    assert!(text.contains("keyed link (protocol version 2, key file"), "{text}");
    c.inst.terminate().unwrap();
    assert_no_key(&c.log(), RAW_KEY);
    assert_eq!(keyed.finish(), Default::default());
}

/// One side keyed and the other not, or two keys: fmi2ExitInitializationMode fails at once
/// with "keys differ" (not a time-out), naming io_key_file; no form of either key in the error
/// or the log.
#[test]
fn key_mismatch_fails_initialisation_and_names_it() {
    let other: &[u8; 32] = b"AnotherPassphraseOfThirtyTwo!!xy";
    let cases: [(Option<&[u8]>, Option<&[u8]>, &str); 3] = [
        (None, Some(RAW_KEY), "rig is not keyed"),
        (Some(other), Some(RAW_KEY), "different keys"),
        (Some(RAW_KEY), None, "this controller has no key"),
    ];
    for (rig_key, fmu_key, says) in cases {
        let rig = LocalRig::spawn_keyed(paper_start(), LocalLink::Udp, Duration::from_secs(60), false, rig_key.map(key_of)).unwrap();
        let mut c = Controller::new(&rig.url, true);
        // a time-out would take 5 s and say "does not answer"
        c.inst.set::<Real>(&[vr::io_timeout], &[5.0]).unwrap();
        if let Some(k) = fmu_key {
            c.inst.set_string(&[vr::io_key_file], vec![key_file("mismatch", k).display().to_string()]).unwrap();
        }
        let e = c.inst.exit_initialization_mode().unwrap_err().message;
        assert!(e.contains("keys differ") && e.contains(says) && e.contains("io_key_file"), "{says}: {e}");
        assert!(!e.contains("does not answer"), "{e}");
        let all = format!("{e}\n{}", c.log());
        assert_no_key(&all, RAW_KEY);
        assert_no_key(&all, other);
    }
}

/// A forged sensor frame (well formed, tagged with another key) is rejected and counted; the
/// safe state follows, and its first rejection is logged even with loggingOn = false.
#[test]
fn forged_sensor_frame_is_rejected_logged_and_leads_to_the_safe_state() {
    let mut cfg = paper_start();
    cfg.faults.push(ipc_rig_emulator::FaultPlan::parse("forge:100:3").unwrap());
    let rig = LocalRig::spawn_keyed(cfg, LocalLink::Udp, Duration::from_secs(60), false, Some(key_of(RAW_KEY))).unwrap();
    let mut c = Controller::new(&rig.url, false);
    c.inst.set_string(&[vr::io_key_file], vec![key_file("forge", RAW_KEY).display().to_string()]).unwrap();
    c.inst.exit_initialization_mode().unwrap();
    c.run(0, 99);
    assert_eq!((c.integer(vr::fault_code), c.integer(vr::io_auth_failures)), (0, 0));
    c.run(99, 50);
    assert_eq!(c.integer(vr::io_auth_failures), 3);
    assert_eq!(c.integer(vr::fault_code), 256, "{}", c.log());
    assert_eq!(c.integer(vr::status), 3);
    assert_eq!(c.integer(vr::io_corrupt_frames), 0, "a forged frame is not a corrupt one");
    let mut armed = [0];
    c.inst.get::<Boolean>(&[vr::armed], &mut armed).unwrap();
    assert_eq!(armed[0], 0);
    let faults: Vec<String> = logs_of(&c.name).into_iter().map(|(_, m)| m).filter(|m| m.contains("fault:")).collect();
    assert_eq!(faults.len(), 1, "logged once, with logging off: {}", c.log());
    assert!(faults[0].contains("wrong authentication tag"), "{}", faults[0]);
    assert_no_key(&c.log(), RAW_KEY);
}

/// Bad key files are refused at initialisation with io_key_file named and the file's content
/// not quoted.
#[test]
fn bad_key_files_are_refused() {
    let rig = udp_rig(paper_start());
    let short = key_file("short", &RAW_KEY[..8]);
    let dir = std::env::temp_dir().join(unique_name(&format!("ipc-rig-key-{}-bad", std::process::id())));
    std::fs::create_dir_all(&dir).unwrap();
    let not_hex = dir.join("raw.key");
    std::fs::write(&not_hex, RAW_KEY).unwrap(); // raw bytes instead of hex
    for (path, says) in [
        (short.display().to_string(), "is 8 bytes long; at least 16"),
        (not_hex.display().to_string(), "is not hex text"),
        ("/nonexistent/rig.key".to_string(), "cannot read the key file /nonexistent/rig.key"),
    ] {
        let mut c = Controller::new(&rig.url, true);
        c.inst.set_string(&[vr::io_key_file], vec![path.clone()]).unwrap();
        let e = c.inst.exit_initialization_mode().unwrap_err().message;
        assert!(e.contains("io_key_file") && e.contains(says), "{path}: {e}");
        assert_no_key(&format!("{e}\n{}", c.log()), RAW_KEY);
    }
}
