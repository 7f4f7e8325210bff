//! Cost of one 1 ms plant step: the bare physics (`ipc_physics::Plant::step`) against the same
//! step through the FMI 2.0 C functions as a master calls them (set F, fmi2DoStep, get the four
//! state outputs). Scenario: the paper's rail friction, the pendulum swinging from 3.0 rad and a
//! 15 N, 1.5 Hz drive force, so both sliding and sticking occur.
//!
//! Model Exchange: one right-hand side evaluation in the sliding mode, bare
//! (`Plant::rates` plus `Plant::event_indicators`) against `fmi2GetDerivatives` plus
//! `fmi2GetEventIndicators` through the C functions at the same state and force, as a master
//! calls them once per stage. Target: the C ABI costs at most 2x the bare evaluation.

use criterion::{criterion_group, criterion_main, Criterion};
use fmi_export::binding::*;
use ipc_physics::{ActuatorParams, Plant, PlantParams, RailFriction, State};
use ipc_plant::{c_abi, vr, INFO};
use std::hint::black_box;

const H: f64 = 1e-3;
const N: usize = 2000;

fn force(i: usize) -> f64 {
    15.0 * (std::f64::consts::TAU * 1.5 * i as f64 * H).sin()
}

fn bare(c: &mut Criterion) {
    let params = PlantParams { rail_friction: RailFriction::PAPER, ..PlantParams::PAPER };
    let initial = State { theta: 3.0, ..State::default() };
    c.bench_function("plant step 1 ms, bare model", |b| {
        let mut plant = Plant::new(params, None, 1e-10, initial, 0.0).unwrap();
        let mut i = 0;
        b.iter(|| {
            if i == N {
                plant = Plant::new(params, None, 1e-10, initial, 0.0).unwrap();
                i = 0;
            }
            plant.step(black_box(force(i)), H).unwrap();
            i += 1;
            black_box(plant.state())
        })
    });
}

fn fmi(c: &mut Criterion) {
    let guid = std::ffi::CString::new(fmi_export::description::guid(&INFO)).unwrap();
    let callbacks = fmi2CallbackFunctions {
        logger: None,
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: std::ptr::null_mut(),
    };
    let new_instance = || unsafe {
        let inst = c_abi::fmi2Instantiate(
            c"bench".as_ptr(),
            fmi2Type_fmi2CoSimulation,
            guid.as_ptr(),
            std::ptr::null(),
            &callbacks,
            0,
            0,
        );
        assert!(!inst.is_null());
        c_abi::fmi2SetupExperiment(inst, 0, 0.0, 0.0, 0, 0.0);
        c_abi::fmi2SetInteger(inst, &vr::friction_model, 1, &1);
        c_abi::fmi2SetReal(inst, &vr::theta0, 1, &3.0);
        c_abi::fmi2EnterInitializationMode(inst);
        assert_eq!(c_abi::fmi2ExitInitializationMode(inst), fmi2Status_fmi2OK);
        inst
    };
    let outputs = [vr::x, vr::x_dot, vr::theta, vr::theta_dot];
    c.bench_function("plant step 1 ms, through fmi2SetReal + fmi2DoStep + fmi2GetReal", |b| {
        let mut inst = new_instance();
        let mut i = 0;
        let mut y = [0.0; 4];
        b.iter(|| unsafe {
            if i == N {
                c_abi::fmi2FreeInstance(inst);
                inst = new_instance();
                i = 0;
            }
            let f = black_box(force(i));
            c_abi::fmi2SetReal(inst, &vr::F, 1, &f);
            let status = c_abi::fmi2DoStep(inst, i as f64 * H, H, 1);
            debug_assert_eq!(status, fmi2Status_fmi2OK);
            c_abi::fmi2GetReal(inst, outputs.as_ptr(), 4, y.as_mut_ptr());
            i += 1;
            black_box(y)
        });
        unsafe { c_abi::fmi2FreeInstance(inst) };
    });
}

fn me_bare(c: &mut Criterion) {
    let params = PlantParams { rail_friction: RailFriction::PAPER, ..PlantParams::PAPER };
    let initial = State { x_dot: 0.3, theta: 3.0, theta_dot: 0.2, ..State::default() };
    let plant = Plant::new(params, None, 1e-10, initial, 5.0).unwrap();
    c.bench_function("plant ME rates + event indicators, bare model", |b| {
        b.iter(|| {
            let p = black_box(&plant);
            // The drive's static map is part of the right-hand side the FMU evaluates.
            let f = ActuatorParams::IDEAL.force(black_box(5.0));
            black_box((p.rates(f), p.event_indicators(f)))
        })
    });
}

fn me_fmi(c: &mut Criterion) {
    let guid = std::ffi::CString::new(fmi_export::description::guid(&INFO)).unwrap();
    let callbacks = fmi2CallbackFunctions {
        logger: None,
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: std::ptr::null_mut(),
    };
    let inst = unsafe {
        let inst = c_abi::fmi2Instantiate(
            c"bench-me".as_ptr(),
            fmi2Type_fmi2ModelExchange,
            guid.as_ptr(),
            std::ptr::null(),
            &callbacks,
            0,
            0,
        );
        assert!(!inst.is_null());
        c_abi::fmi2SetupExperiment(inst, 0, 0.0, 0.0, 0, 0.0);
        c_abi::fmi2SetInteger(inst, &vr::friction_model, 1, &1);
        c_abi::fmi2SetReal(inst, &vr::theta0, 1, &3.0);
        c_abi::fmi2SetReal(inst, &vr::x_dot0, 1, &0.3);
        c_abi::fmi2SetReal(inst, &vr::theta_dot0, 1, &0.2);
        c_abi::fmi2SetReal(inst, &vr::F, 1, &5.0);
        c_abi::fmi2EnterInitializationMode(inst);
        assert_eq!(c_abi::fmi2ExitInitializationMode(inst), fmi2Status_fmi2OK);
        let mut info = fmi2EventInfo::default();
        assert_eq!(c_abi::fmi2NewDiscreteStates(inst, &mut info), fmi2Status_fmi2OK);
        assert_eq!(c_abi::fmi2EnterContinuousTimeMode(inst), fmi2Status_fmi2OK);
        inst
    };
    c.bench_function("plant ME fmi2GetDerivatives + fmi2GetEventIndicators", |b| {
        let (mut dx, mut z) = ([0.0; 4], [0.0; 4]);
        b.iter(|| unsafe {
            let s1 = c_abi::fmi2GetDerivatives(black_box(inst), dx.as_mut_ptr(), 4);
            let s2 = c_abi::fmi2GetEventIndicators(black_box(inst), z.as_mut_ptr(), 4);
            debug_assert_eq!((s1, s2), (fmi2Status_fmi2OK, fmi2Status_fmi2OK));
            black_box((dx, z))
        })
    });
    unsafe { c_abi::fmi2FreeInstance(inst) };
}

criterion_group!(benches, bare, fmi, me_bare, me_fmi);
criterion_main!(benches);
