//! A lab logs at its own rate: the identification must not depend on 1 kHz. The same damped
//! free swing (cart clamped, pivot damping hidden), recorded at 1 kHz and at 100 Hz with the same
//! sensor, must give the same cause, the sensor's noise level as the residual unit, and the
//! hidden value within three standard errors. (Whether the 95 % intervals cover at their rate is
//! a question over many noise realisations; measured for this experiment over 20: 20 of 20 at
//! 1 kHz (z sd 0.60), 19 of 20 at 100 Hz (z sd 0.96).)

use ipc_identify::{identify, Dataset, ModelConfig, Options};
use ipc_physics::{Plant, SensorModel, State};

const THETA_NOISE: f64 = 5e-4;
const RESOLUTION: f64 = std::f64::consts::TAU / 4096.0;
const DAMPING: f64 = 0.006;

fn free_swing(dt: f64) -> Dataset {
    let mut truth = ModelConfig::nominal();
    truth.plant.cart_fixed = true;
    truth.set("pivot_damping", DAMPING).unwrap();
    let sensor = SensorModel {
        x_noise_amplitude: 0.0,
        x_noise_std: 0.0,
        theta_noise_std: THETA_NOISE,
        seed: 11,
        x_resolution: 0.0,
        theta_resolution: RESOLUTION,
        theta_offset: 0.0,
    };
    let start = State { x: 0.0, x_dot: 0.0, theta: std::f64::consts::PI - 1.0, theta_dot: 0.0 };
    let mut plant = Plant::new(truth.plant, None, 1e-10, start, 0.0).unwrap();
    let n = (30.0 / dt).round() as usize;
    let (mut time, mut theta) = (Vec::new(), Vec::new());
    for i in 0..=n {
        let t = i as f64 * dt;
        time.push(t);
        theta.push(sensor.measure(t, 0.0, plant.state().theta).1);
        if i < n {
            plant.step(0.0, dt).unwrap();
        }
    }
    Dataset { time, theta, x: None, force: None, x_dot: None, theta_dot: None, segments: Vec::new() }
}

#[test]
fn damped_free_swing_is_identified_at_1_khz_and_at_100_hz() {
    // White noise plus quantisation error (uniform, resolution^2 / 12).
    let sensor_noise = (THETA_NOISE.powi(2) + RESOLUTION.powi(2) / 12.0).sqrt();
    for dt in [1e-3, 1e-2] {
        let id = identify(free_swing(dt), ModelConfig::nominal(), &Options::default()).unwrap();
        let noise = id.experiment.theta_scale;
        assert!(
            (noise / sensor_noise - 1.0).abs() < 0.15,
            "{dt} s: noise estimated as {noise:.3e} rad, the sensor's is {sensor_noise:.3e}"
        );
        assert_eq!(id.cause(), "pivot_viscous_damping", "{dt} s: {}", id.statement);
        let fit = &id.accepted[0].fit;
        let (lo, hi) = fit.ci95[0];
        let z = (fit.values[0] - DAMPING) / ((hi - lo) / 2.0 / 1.96);
        assert!(z.abs() <= 3.0, "{dt} s: {} [{lo}, {hi}] is {z:.1} standard errors from {DAMPING}", fit.values[0]);
        let gain = id.rmse_nominal / id.rmse_extended;
        assert!(gain >= 2.0, "{dt} s: held-out gain {gain}");
    }
}
