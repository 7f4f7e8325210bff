//! The paper's simulation study (section 5, Table 2) and experiment scenario as data: which
//! parameters each case sets on which FMU. The demo, the SSP parameter sets and the tests all
//! read this one table.

/// A parameter value for an FMU variable.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value {
    Real(f64),
    Integer(i32),
}

/// Which FMU a parameter belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Component {
    Plant,
    Controller,
}

impl Component {
    pub fn instance_name(self) -> &'static str {
        match self {
            Component::Plant => "plant",
            Component::Controller => "controller",
        }
    }
}

/// One closed-loop scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct Case {
    /// Short identifier used in file names and parameter-set names.
    pub id: &'static str,
    pub title: &'static str,
    pub parameters: Vec<(Component, &'static str, Value)>,
    pub stop_time: f64,
    pub step: f64,
}

/// The controllers compared, as (name, value) of IPC_Controller's `algorithm` enumeration items:
/// every law of `ipc_control::ALGORITHMS`, in its order.
pub const ALGORITHMS: [(&str, i32); ipc_control::ALGORITHMS.len()] = {
    let laws = ipc_control::ALGORITHMS;
    let mut out = [("", 0); ipc_control::ALGORITHMS.len()];
    let mut i = 0;
    while i < out.len() {
        out[i] = (laws[i].name, laws[i].value());
        i += 1;
    }
    out
};

/// Signal connections of the closed loop: (from component, output) -> (to component, input).
/// The controller sees the plant's sensor outputs for the positions and the true velocities.
pub const CONNECTIONS: [(Component, &str, Component, &str); 5] = [
    (Component::Plant, "x_meas", Component::Controller, "x"),
    (Component::Plant, "x_dot", Component::Controller, "x_dot"),
    (Component::Plant, "theta_meas", Component::Controller, "theta"),
    (Component::Plant, "theta_dot", Component::Controller, "theta_dot"),
    (Component::Controller, "F", Component::Plant, "F"),
];

fn initial_state(x: f64, theta_deg: f64) -> Vec<(Component, &'static str, Value)> {
    vec![(Component::Plant, "x0", Value::Real(x)), (Component::Plant, "theta0", Value::Real(theta_deg.to_radians()))]
}

/// The four simulation cases of the paper: initial state [0.7 m, 0, 8 deg, 0], 10 s, 1 ms.
pub fn paper_cases() -> Vec<Case> {
    let base = |id, title, extra: Vec<(Component, &'static str, Value)>| {
        let mut parameters = initial_state(0.7, 8.0);
        parameters.extend(extra);
        Case { id, title, parameters, stop_time: 10.0, step: 1e-3 }
    };
    vec![
        base("nominal", "Nominal system", vec![]),
        base(
            "noise",
            "Nominal system with position-sensor noise 0.003 (sin 30t + sin 50t + sin 70t) m",
            vec![(Component::Plant, "x_noise_amplitude", Value::Real(0.003))],
        ),
        base(
            "friction",
            "Uncertain system 1: paper rail friction added, not compensated",
            vec![(Component::Plant, "friction_model", Value::Integer(1))],
        ),
        base(
            "length",
            "Uncertain system 2: pendulum length 0.5 m, controller keeps 0.3729 m",
            vec![(Component::Plant, "pendulum_length", Value::Real(0.5))],
        ),
    ]
}

/// Further scenarios: the friction case with the average friction compensated, and the
/// experiment's initial state [0, 0, 15 deg, 0] on the rail with friction.
pub fn extra_cases() -> Vec<Case> {
    let mut compensated = initial_state(0.7, 8.0);
    compensated.push((Component::Plant, "friction_model", Value::Integer(1)));
    compensated.push((Component::Controller, "friction_compensation", Value::Real(11.1216)));
    let mut experiment = initial_state(0.0, 15.0);
    experiment.push((Component::Plant, "friction_model", Value::Integer(1)));
    vec![
        Case {
            id: "friction_compensated",
            title: "Rail friction, average level F~s = 11.1216 N compensated in eq. 28/49",
            parameters: compensated,
            stop_time: 10.0,
            step: 1e-3,
        },
        Case {
            id: "experiment",
            title: "Experiment scenario: initial state [0, 0, 15 deg, 0], paper rail friction",
            parameters: experiment,
            stop_time: 10.0,
            step: 1e-3,
        },
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The hand-written table: ids unique and fit for file names, a whole number of steps, no
    /// parameter set twice in a case (the second would silently win), finite values, and the
    /// paper's initial state in every paper case.
    #[test]
    fn the_case_table_is_consistent() {
        let cases: Vec<Case> = paper_cases().into_iter().chain(extra_cases()).collect();
        for (i, c) in cases.iter().enumerate() {
            assert!(cases[i + 1..].iter().all(|o| o.id != c.id), "case id {} twice", c.id);
            assert!(!c.id.is_empty() && c.id.chars().all(|ch| ch.is_ascii_lowercase() || ch == '_'), "id {:?}", c.id);
            assert!(c.step > 0.0 && c.stop_time > c.step, "{}: stop {} step {}", c.id, c.stop_time, c.step);
            let steps = c.stop_time / c.step;
            assert!(
                (steps - steps.round()).abs() < 1e-9,
                "{}: {} s is not a whole number of {} s steps",
                c.id,
                c.stop_time,
                c.step
            );
            for (k, (comp, name, value)) in c.parameters.iter().enumerate() {
                assert!(
                    c.parameters[k + 1..].iter().all(|(oc, on, _)| (oc, on) != (comp, name)),
                    "{}: {comp:?}.{name} set twice",
                    c.id
                );
                if let Value::Real(x) = value {
                    assert!(x.is_finite(), "{}: {name} = {x}", c.id);
                }
            }
        }
        for c in paper_cases() {
            let get = |n: &str| c.parameters.iter().find(|(comp, name, _)| *comp == Component::Plant && *name == n);
            assert_eq!(get("x0").map(|p| p.2), Some(Value::Real(0.7)), "{}", c.id);
            assert_eq!(get("theta0").map(|p| p.2), Some(Value::Real(8f64.to_radians())), "{}", c.id);
            assert_eq!((c.stop_time, c.step), (10.0, 1e-3), "{}: the paper's horizon and step", c.id);
        }
    }

    /// The connections feed every controller input once, from a plant output, and the force back.
    #[test]
    fn the_connections_close_the_loop_once() {
        for input in ["x", "x_dot", "theta", "theta_dot"] {
            let n = CONNECTIONS.iter().filter(|c| c.2 == Component::Controller && c.3 == input).count();
            assert_eq!(n, 1, "controller input {input} is fed {n} times");
        }
        let force: Vec<_> = CONNECTIONS.iter().filter(|c| c.2 == Component::Plant).collect();
        assert_eq!(force.len(), 1);
        assert_eq!((force[0].0, force[0].1, force[0].3), (Component::Controller, "F", "F"));
    }
}
