//! Work of 1 ms plant steps, bare (`Plant::step`) or through the C functions, for instruction
//! counts on a loaded machine where timings mean little:
//! `valgrind --tool=cachegrind --cache-sim=no target/release/examples/step_cost fmi 20000`
//! (and `bare`, and `0` steps for the fixed cost). Same scenario as benches/step.rs.

use fmi_export::binding::*;
use ipc_physics::{Plant, PlantParams, RailFriction, State};
use ipc_plant::{c_abi, vr, INFO};
use std::hint::black_box;

const H: f64 = 1e-3;

fn force(i: usize) -> f64 {
    15.0 * (std::f64::consts::TAU * 1.5 * i as f64 * H).sin()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mode = args.get(1).map_or("fmi", |s| s.as_str());
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(20_000);
    if mode == "ratio" {
        // Interleaved chunks of 1000 steps, bare and through FMI; the fastest chunk of each
        // approximates an idle machine, their ratio is the FMI overhead.
        let (mut best_bare, mut best_fmi) = (f64::INFINITY, f64::INFINITY);
        for _ in 0..n {
            let t = std::time::Instant::now();
            run_bare(1000);
            best_bare = best_bare.min(t.elapsed().as_secs_f64() / 1000.0);
            best_fmi = best_fmi.min(run_fmi(1000) / 1000.0);
        }
        println!(
            "bare {:.0} ns, fmi {:.0} ns per step, ratio {:.2}",
            best_bare * 1e9,
            best_fmi * 1e9,
            best_fmi / best_bare
        );
        return;
    }
    if mode == "bare" {
        run_bare(n);
        return;
    }
    black_box(run_fmi(n));
}

fn run_bare(n: usize) {
    {
        let params = PlantParams { rail_friction: RailFriction::PAPER, ..PlantParams::PAPER };
        let mut plant = Plant::new(params, None, 1e-10, State { theta: 3.0, ..State::default() }, 0.0).unwrap();
        for i in 0..n {
            plant.step(black_box(force(i)), H).unwrap();
            black_box(plant.state());
        }
    }
}

/// Seconds of the `n` steps through the C functions (set-up excluded).
fn run_fmi(n: usize) -> f64 {
    let guid = std::ffi::CString::new(fmi_export::description::guid(&INFO)).unwrap();
    let callbacks = fmi2CallbackFunctions {
        logger: None,
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: std::ptr::null_mut(),
    };
    unsafe {
        let c = c_abi::fmi2Instantiate(
            c"cost".as_ptr(),
            fmi2Type_fmi2CoSimulation,
            guid.as_ptr(),
            std::ptr::null(),
            &callbacks,
            0,
            0,
        );
        c_abi::fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0);
        c_abi::fmi2SetInteger(c, &vr::friction_model, 1, &1);
        c_abi::fmi2SetReal(c, &vr::theta0, 1, &3.0);
        c_abi::fmi2EnterInitializationMode(c);
        c_abi::fmi2ExitInitializationMode(c);
        let outs = [vr::x, vr::x_dot, vr::theta, vr::theta_dot];
        let mut v = [0.0; 4];
        let t = std::time::Instant::now();
        for i in 0..n {
            c_abi::fmi2SetReal(c, &vr::F, 1, &force(i));
            assert_eq!(c_abi::fmi2DoStep(c, i as f64 * H, H, 1), fmi2Status_fmi2OK);
            c_abi::fmi2GetReal(c, outs.as_ptr(), 4, v.as_mut_ptr());
            black_box(v);
        }
        let elapsed = t.elapsed().as_secs_f64();
        c_abi::fmi2FreeInstance(c);
        elapsed
    }
}
