//! How far the measurement-noise estimate (the lack-of-fit level's yardstick) is from the truth
//! on lab records, against how fast the cart responds to its drive: from the samples alone, and
//! from the samples less the true model's simulation ([`Experiment::model_noise`]). The records are those of
//! `tests/common::lab_episodes` (10 episodes of 6 s, encoders only, the command held between
//! samples), whose only noise is the encoders' rounding: q / sqrt(12), q one count. The cart's
//! drive time constant M / c falls from the nominal's to a light cart's under heavy viscous
//! friction (the shared cart-pole's ratios: 6.43 N/N and 71.5 N·s/m per 4.21 kg).
//!
//! `cargo run --release -p ipc-identify --example noise_floor`

#[path = "../tests/common/mod.rs"]
mod common;

use ipc_identify::{Experiment, ModelConfig};

fn main() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/examples/cartpole-ini.toml");
    let table: toml::Table = std::fs::read_to_string(path).expect("the example reads").parse().expect("TOML");
    let mut lab = ModelConfig::nominal();
    for (name, v) in &table {
        lab.set(name, v.as_float().expect("numbers")).unwrap();
    }
    let x_rounding = common::LAB_X_RESOLUTION / 12f64.sqrt();
    let theta_rounding = common::LAB_THETA_RESOLUTION / 12f64.sqrt();
    println!("| cart | M / c | rate | theta: samples | theta: less the model | x: samples | x: less the model |");
    println!("|---|---|---|---|---|---|---|");
    let mut cases = vec![("the nominal model", ModelConfig::nominal())];
    for mass in [4.21, 1.0, 0.5] {
        let mut t = lab;
        for (name, v) in [("cart_mass", mass), ("actuator_gain", 6.43), ("cart_viscous_friction", 71.5)] {
            t.set(name, v).unwrap();
        }
        cases.push((if mass == 4.21 { "the shared cart-pole's fit" } else { "lighter" }, t));
    }
    for (label, truth) in cases {
        let p = &truth.plant;
        let tau = if p.cart_viscous_friction > 0.0 {
            format!("{:.0} ms", 1e3 * (p.cart_mass + p.pendulum_mass) / p.cart_viscous_friction)
        } else {
            "none".into()
        };
        for rate in [50.0, 200.0] {
            let exp = Experiment::new(common::lab_episodes(&truth, 1, 10, 6.0, 1.0 / rate), 1.0).unwrap();
            let (theta, x) = exp.model_noise(&truth).expect("the truth simulates");
            println!(
                "| {label}, {} kg | {tau} | {rate} Hz | {:.2} | {:.2} | {:.2} | {:.2} |",
                p.cart_mass,
                exp.theta_scale / theta_rounding,
                theta / theta_rounding,
                exp.x_scale / x_rounding,
                x.unwrap() / x_rounding
            );
        }
    }
}
