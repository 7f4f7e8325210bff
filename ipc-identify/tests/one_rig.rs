//! One rig, one answer (issue 20 item 9): disjoint subsets of one rig's episodes name the same
//! effects, with values that agree within their intervals.
//!
//! The rig is made like the shared cart-pole (`cartpole-ini`): a light cart on a rail with
//! heavy viscous friction, a weak drive and some dry friction, with the lab's nominal model
//! (`docs/examples/cartpole-ini.toml`) as the starting point, whose cart mass, drive gain and
//! friction are all off. There the cart runs nearly at the speed the command sets, so the drive's
//! gain, the cart's mass and the friction trade off; taken one at a time, each subset entered
//! that ridge at its own point and made up for the rest with the pendulum's inertia, a drag or
//! a drive lag fitted to zero.

mod common;

use common::lab_episodes;
use ipc_identify::{identify, Identification, ModelConfig, Options};

/// The lab's nominal model as shipped for users.
fn lab_nominal() -> ModelConfig {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/examples/cartpole-ini.toml");
    let table: toml::Table = std::fs::read_to_string(path).expect("the example reads").parse().expect("TOML");
    let mut cfg = ModelConfig::nominal();
    for (name, v) in &table {
        cfg.set(name, v.as_float().expect("numbers")).unwrap();
    }
    cfg
}

fn named(id: &Identification) -> Vec<&'static str> {
    let mut n: Vec<&'static str> = id.accepted.iter().map(|a| a.effect.name).collect();
    n.sort_unstable();
    n
}

#[test]
fn subsets_of_one_rigs_episodes_name_the_same_effects_with_agreeing_values() {
    let nominal = lab_nominal();
    let mut truth = nominal;
    for (name, value) in
        [("actuator_gain", 0.6), ("cart_mass", 0.35), ("cart_viscous_friction", 9.0), ("cart_coulomb_friction", 0.3)]
    {
        truth.set(name, value).unwrap();
    }
    // Three subsets of ten 6 s episodes at 50 Hz, no episode shared.
    let ids: Vec<Identification> = (1..=3)
        .map(|seed| identify(lab_episodes(&truth, seed, 10, 6.0, 0.02), nominal, &Options::default()).unwrap())
        .collect();
    for (k, id) in ids.iter().enumerate() {
        println!("subset {}: level {:.3}, named {:?}", k + 1, id.level, named(id));
        if let Some(a) = id.accepted.last() {
            for ((n, v), (lo, hi)) in a.fit.names.iter().zip(&a.fit.values).zip(&a.fit.ci95) {
                println!("  {n} = {v:.4} [{lo:.4}, {hi:.4}]");
            }
        }
        assert!(id.level <= ipc_identify::lack_of_fit::NOISE_LEVEL_LIMIT, "subset {}: {}", k + 1, id.statement);
    }
    let first = named(&ids[0]);
    assert!(!first.is_empty(), "nothing named: {}", ids[0].statement);
    for (k, id) in ids.iter().enumerate().skip(1) {
        assert_eq!(named(id), first, "subset {} names another set than subset 1", k + 1);
    }
    // Each parameter of the final fits, pairwise: the two 95 % intervals overlap (they agree
    // within their intervals; a difference test at 95 % over 3 pairs of 4 parameters would fail
    // one comparison in two by chance alone).
    let interval = |id: &Identification, name: &str| {
        let f = &id.accepted.last().unwrap().fit;
        f.ci95[f.names.iter().position(|n| *n == name).unwrap()]
    };
    for name in ids[0].accepted.last().unwrap().fit.names.clone() {
        for a in 0..ids.len() {
            for b in a + 1..ids.len() {
                let (ia, ib) = (interval(&ids[a], name), interval(&ids[b], name));
                assert!(
                    ia.0.max(ib.0) <= ia.1.min(ib.1),
                    "{name}: subset {} gives [{:.5}, {:.5}], subset {} [{:.5}, {:.5}]",
                    a + 1,
                    ia.0,
                    ia.1,
                    b + 1,
                    ib.0,
                    ib.1
                );
            }
        }
    }
}
