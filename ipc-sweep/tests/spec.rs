//! The SPEC language against the model descriptions the bundled FMUs carry (generated from the
//! FMU model crates, so no target/fmu is needed): refusals name the field, grids and random
//! sampling expand as specified, Boolean parameters are axes of two items.

use ipc_sweep::model::{self, Model};
use ipc_sweep::spec::{self, Spec};

/// The model descriptions the bundled FMUs carry, generated from the FMU crates (no
/// target/fmu needed).
fn models() -> (Model, Model) {
    let get = |package: &str| {
        let spec = ipc_package::FMUS.iter().find(|f| f.package == package).unwrap();
        model::parse(&fmi2_export::description::model_description(spec.info)).unwrap()
    };
    let (p, c) = (get("fmu-plant"), get("fmu-controller"));
    assert_eq!((p.name.as_str(), c.name.as_str()), ("IPC_Plant", "IPC_Controller"));
    (p, c)
}

fn parse(text: &str) -> Result<Spec, String> {
    let (p, c) = models();
    Spec::parse(text, &p, &c)
}

/// Parse and expand: the checks `ipc sweep` makes before anything is written.
fn check(text: &str) -> Result<usize, String> {
    let (p, c) = models();
    let s = Spec::parse(text, &p, &c)?;
    Ok(s.expand(&p, &c)?.len())
}

#[test]
fn bad_specs_name_the_field() {
    let cases = [
        ("[plant]\npendulum_lenght = 0.5\n", "plant.pendulum_lenght"),
        ("[plant]\npendulum_length = { range = [0.5, 0.3], points = 3 }\n", "empty range"),
        ("[plant]\ncart_mass = -1.0\n", "plant.cart_mass"),
        ("[plant]\ncart_mass = { range = [-1.0, 2.0], points = 3 }\n", "plant.cart_mass"),
        ("[plant]\nx = 0.1\n", "not a parameter"),
        ("[controller]\nalgorithm = 2\n", "sweep] controllers"),
        ("[sweep]\nsampling = \"random\"\nsamples = 5\nseed = 1\n[plant]\ncart_mass = { distribution = \"gamma\", mean = 1 }\n", "unknown distribution"),
        ("[sweep]\nsampling = \"random\"\nsamples = 500\nseed = 1\n[plant]\ncart_mass = { distribution = \"normal\", mean = 0.5, std = 1.0 }\n", "plant.cart_mass"),
        ("[plant]\nfriction_model = \"sticky\"\n", "plant.friction_model"),
        ("[plant]\nend_stops = { range = [0, 1], points = 2 }\n", "a Boolean takes true, false"),
        ("[plant]\nend_stops = [false, 1]\n", "plant.end_stops[1]: expected true or false"),
        ("[scenario]\nstop_time = 1.0\n", "scenario.stop_time"),
        ("[motor]\nx = 1\n", "motor"),
        ("[plant]\npendulum_length = []\n", "empty list"),
        ("[plant]\nfriction_scale = [0.5, 1.0]\nfriction_F0 = [10.0, 12.0]\n", "plant.friction_F0"),
        ("[sweep]\ncontrollers = [\"PID\"]\n", "sweep.controllers[0]"),
        ("[plant]\npendulum_length = { range = [0.2, 0.5], points = 1 }\n", "plant.pendulum_length.points"),
    ];
    for (text, want) in cases {
        match check(text) {
            Ok(_) => panic!("accepted: {text}"),
            Err(e) => assert!(e.contains(want), "{text}: error {e:?} does not name {want:?}"),
        }
    }
}

#[test]
fn boolean_parameters_are_axes_of_two_items() {
    let (p, c) = models();
    let s = parse("[plant]\nend_stops = [false, true]\ncart_fixed = false\nrail_half_length = 0.8\n").unwrap();
    let runs = s.expand(&p, &c).unwrap();
    assert_eq!(runs.len(), 4);
    assert_eq!(s.varied_fields(), vec!["plant.end_stops"]);
    assert!(s.item_fields().contains("plant.end_stops"));
    fn flags(r: &spec::Run) -> Vec<(&'static str, &str, bool)> {
        r.flags.iter().map(|(c, n, b)| (c.instance_name(), n.as_str(), *b)).collect()
    }
    assert_eq!(flags(&runs[0]), vec![("plant", "end_stops", false), ("plant", "cart_fixed", false)]);
    assert_eq!(flags(&runs[3]), vec![("plant", "end_stops", true), ("plant", "cart_fixed", false)]);
    assert_eq!(runs[3].values, vec![spec::AxisValue::Item("true".into(), 1)]);
    assert!(!runs[3].assignments.iter().any(|(_, n, _)| n == "end_stops"));
    let lines = ipc_sweep::plan::run_lines(&s, &runs);
    let last: serde_json::Value = serde_json::from_str(lines.lines().last().unwrap()).unwrap();
    assert_eq!(last["values"], serde_json::json!(["true"]));
    let set = last["set"].as_array().unwrap();
    assert!(set.contains(&serde_json::json!(["plant", "end_stops", "boolean", true])), "{set:?}");
    assert!(set.contains(&serde_json::json!(["plant", "cart_fixed", "boolean", false])), "{set:?}");
    // a Boolean drawn at random: one of its two values
    let r = parse("[sweep]\nsampling = \"random\"\nsamples = 20\nseed = 5\n[plant]\nend_stops = [false, true]\n")
        .unwrap()
        .expand(&p, &c)
        .unwrap();
    let seen: std::collections::BTreeSet<bool> = r.iter().map(|r| r.flags[0].2).collect();
    assert_eq!(seen.len(), 2);
}

#[test]
fn grid_and_random_expansion() {
    let (p, c) = models();
    let s = parse(
        "[plant]\npendulum_length = { range = [0.3, 0.5], points = 3 }\nfriction_scale = [0.0, 2.0]\n\
         [controller]\npendulum_length = { same_as = \"plant.pendulum_length\" }\n",
    )
    .unwrap();
    assert_eq!(s.point_count(), 6);
    let runs = s.expand(&p, &c).unwrap();
    assert_eq!(runs.len(), 12);
    assert_eq!(runs.iter().map(|r| r.id).collect::<Vec<_>>(), (0..12).collect::<Vec<_>>());
    // point 5: length 0.5, scale 2; the controller knows the length; F0 doubled.
    let r = &runs[11];
    assert_eq!(r.controller, "AFSMC");
    let get = |c: &str, n: &str| {
        r.assignments.iter().find(|(cc, nn, _)| cc.instance_name() == c && nn == n).map(|(_, _, v)| *v)
    };
    use ipc_sim::cases::Value;
    assert_eq!(get("plant", "pendulum_length"), Some(Value::Real(0.5)));
    assert_eq!(get("controller", "pendulum_length"), Some(Value::Real(0.5)));
    assert_eq!(get("plant", "friction_model"), Some(Value::Integer(1)));
    assert_eq!(get("plant", "friction_F0"), Some(Value::Real(2.0 * 11.1216)));
    assert_eq!(get("plant", "theta0"), Some(Value::Real(8f64.to_radians())));
    assert_eq!(s.varied_fields(), vec!["plant.pendulum_length", "plant.friction_scale"]);

    let text = "[sweep]\nsampling = \"random\"\nsamples = 50\nseed = 3\n\
                [plant]\ncart_mass = { distribution = \"lognormal\", median = 2.1, sigma = 0.2 }\n\
                pendulum_length = { range = [0.3, 0.6] }\n";
    let a = parse(text).unwrap().expand(&p, &c).unwrap();
    let b = parse(text).unwrap().expand(&p, &c).unwrap();
    assert_eq!(a.len(), 100);
    assert_eq!(
        a.iter().map(|r| r.values.clone()).collect::<Vec<_>>(),
        b.iter().map(|r| r.values.clone()).collect::<Vec<_>>()
    );
    for r in &a {
        let spec::AxisValue::Num(l) = r.values[1] else { panic!() };
        assert!((0.3..0.6).contains(&l));
    }
}
