//! The identification's choice of Runge-Kutta pair (`Experiment::choose_method`): the cheaper
//! Bogacki-Shampine pair where the record's samples bound every step (1 kHz), Dormand-Prince
//! where the pair would cut long steps into many (50 Hz); and the choice changes no residual by
//! more than `METHOD_RESIDUAL_LIMIT` noise units, whichever it makes.

mod common;

use ipc_identify::shooting::{Experiment, METHOD_RESIDUAL_LIMIT};
use ipc_identify::ModelConfig;
use ipc_physics::Method;

fn residuals_with(exp: &Experiment, method: Method, cfg: &ModelConfig) -> Vec<f64> {
    let mut e = exp.clone();
    e.method = method;
    let which: Vec<usize> = (0..e.windows.len()).collect();
    e.residuals(cfg, &which).expect("the windows simulate").0
}

#[test]
fn the_cheaper_pair_is_taken_only_where_it_is_cheaper_and_changes_nothing() {
    let nominal = ModelConfig::nominal();
    let fast = Experiment::new(common::lab_record(&nominal, 3, 6.0, 1e-3), 1.0).unwrap();
    let slow = Experiment::new(common::lab_episodes(&nominal, 3, 4, 6.0, 0.02), 0.4).unwrap();
    for (name, exp, expected) in [("1 kHz", fast, Method::BogackiShampine32), ("50 Hz", slow, Method::DormandPrince54)]
    {
        let mut chosen = exp.clone();
        assert_eq!(chosen.choose_method(&nominal), expected, "{name}");
        assert_eq!(chosen.method, expected);
        // On every window, not only the probed ones, the residuals stay within the limit (the
        // refined start states included: both pairs refine to the same optimum).
        let a = residuals_with(&exp, Method::DormandPrince54, &nominal);
        let b = residuals_with(&exp, Method::BogackiShampine32, &nominal);
        let worst = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        if expected == Method::BogackiShampine32 {
            assert!(worst <= METHOD_RESIDUAL_LIMIT, "{name}: the pairs differ by {worst} noise units");
        }
        assert!(a.len() > 100 && a.len() == b.len(), "{name}");
    }
}
