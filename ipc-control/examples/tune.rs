//! Development aid: the paper's four cases with the physics and control crates directly
//! (no FMI), to explore design choices quickly. The demo (`ipc demo`) runs through the FMUs.
use ipc_control::{AlgorithmInfo, Controller, ControllerConfig, ALGORITHMS};
use ipc_physics::{Plant, PlantParams, RailFriction, SensorModel, State};

fn run(alg: &'static AlgorithmInfo, case: usize, s_scale: f64, width: f64, comp: f64) -> String {
    let mut params = PlantParams::PAPER;
    let mut sensor = SensorModel::default();
    match case {
        1 => sensor.x_noise_amplitude = 0.003,
        2 => params.rail_friction = RailFriction::PAPER,
        3 => params.pendulum_length = 0.5,
        _ => {}
    }
    let cfg = ControllerConfig { friction_compensation: comp, ..ControllerConfig::PAPER };
    // The fuzzy-set choices are AFSMC gains; SMC runs with its paper gains.
    let mut gains = alg.paper_gains();
    for (g, value) in alg.gains.iter().zip(&mut gains) {
        match g.name {
            "afsmc_s_scale" => *value = s_scale,
            "afsmc_width" => *value = width,
            _ => {}
        }
    }
    let mut ctl = Controller::new(cfg, alg, &gains).unwrap();
    let s0 = State { x: 0.7, x_dot: 0.0, theta: 8f64.to_radians(), theta_dot: 0.0 };
    let mut plant = Plant::new(params, None, 1e-10, s0, 0.0).unwrap();
    let h = 1e-3;
    let (mut peak, mut tv, mut last_f, mut iae_x) = (0.0f64, 0.0, 0.0, 0.0);
    let mut late_x = 0.0f64;
    let mut late_th = 0.0f64;
    let mut sat = 0;
    for i in 0..10000 {
        let t = i as f64 * h;
        let s = plant.state();
        let (xm, thm) = sensor.measure(t, s.x, s.theta);
        let cmd = ctl.evaluate([xm, s.x_dot, thm, s.theta_dot]);
        if cmd.status != ipc_control::Status::Ok {
            sat += 1;
        }
        peak = peak.max(cmd.force.abs());
        if i > 0 {
            tv += (cmd.force - last_f).abs();
        }
        last_f = cmd.force;
        iae_x += s.x.abs() * h;
        if t >= 8.0 {
            late_x = late_x.max(s.x.abs());
            late_th = late_th.max(s.theta.abs());
        }
        ctl.advance(&cmd, h);
        if plant.step(cmd.force, h).is_err() || s.theta.abs() > 1.5 {
            return format!("FELL at {t:.2}");
        }
    }
    let state: Vec<f64> = ctl.state().iter().map(|b| (b * 100.0).round() / 100.0).collect();
    format!("late|x| {late_x:.4} late|th| {late_th:.4} peakF {peak:6.1} TV {tv:8.1} IAEx {iae_x:.3} notok {sat} state {state:?}")
}

fn main() {
    let args: Vec<f64> = std::env::args().skip(1).map(|a| a.parse().unwrap()).collect();
    let (s_scale, width, comp) = (
        args.first().copied().unwrap_or(10.0),
        args.get(1).copied().unwrap_or(1.0),
        args.get(2).copied().unwrap_or(0.0),
    );
    for case in 0..4 {
        for alg in ALGORITHMS {
            println!("case {case} {}: {}", alg.name, run(alg, case, s_scale, width, comp));
        }
    }
}
