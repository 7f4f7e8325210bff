//! The SPEC language against the model descriptions the bundled FMUs carry (generated from the
//! FMU model crates, so no target/fmu is needed): refusals name the field, grids and random
//! sampling expand as specified, Boolean parameters are axes of two items.

use ipc_sweep::model::{self, Model};
use ipc_sweep::spec::{self, Spec, SpecError};

/// The model descriptions the bundled FMUs carry, generated from the FMU crates (no
/// target/fmu needed).
fn models() -> (Model, Model) {
    let get = |package: &str| {
        let spec = ipc_package::FMUS.iter().find(|f| f.package == package).unwrap();
        model::parse(&fmi_export::description::model_description(spec.info)).unwrap()
    };
    let (p, c) = (get("ipc-plant-fmi2"), get("ipc-controller-fmi2"));
    assert_eq!((p.name.as_str(), c.name.as_str()), ("IPC_Plant", "IPC_Controller"));
    (p, c)
}

fn parse(text: &str) -> Result<Spec, SpecError> {
    let (p, c) = models();
    Spec::parse(text, &p, &c)
}

/// Parse and expand: the checks `ipc sweep` makes before anything is written.
fn check(text: &str) -> Result<usize, SpecError> {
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
            Err(e) => {
                let message = e.to_string();
                assert!(message.contains(want), "{text}: error {message:?} does not name {want:?}");
                // The field a refusal names is the one the message starts with.
                if let Some(field) = e.field() {
                    assert!(message.starts_with(&format!("{field}: ")), "{message:?} vs field {field}");
                }
            }
        }
    }
}

#[test]
fn typos_are_typed_with_their_closest_name() {
    match check("[plant]\npendulum_lenght = 0.5\n") {
        Err(SpecError::UnknownParameter { field, model, suggestion, .. }) => {
            assert_eq!((field.as_str(), model.as_str()), ("plant.pendulum_lenght", "IPC_Plant"));
            assert_eq!(suggestion.as_deref(), Some("pendulum_length"));
        }
        other => panic!("{:?}", other.err()),
    }
    match check("[sweep]\nsampels = 5\n") {
        Err(e @ SpecError::UnknownKey { .. }) => {
            assert_eq!(e.field(), Some("sweep.sampels"));
            assert!(e.to_string().contains("(did you mean samples?)"), "{e}");
        }
        other => panic!("{:?}", other.err()),
    }
    assert!(matches!(check("[sweep\n"), Err(SpecError::Toml(_))));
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
    assert_eq!(runs[3].values, vec![Some(spec::AxisValue::Item("true".into(), 1))]);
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
        let Some(spec::AxisValue::Num(l)) = r.values[1] else { panic!() };
        assert!((0.3..0.6).contains(&l));
    }
}

/// The README's SPEC: smc_Q = [4, 8, 16] is SMC's own gain, so it multiplies the SMC runs only;
/// the AFSMC runs at the other two values would repeat the first (832 of 2496 runs; 416 of 1248
/// without the end_stops axis).
#[test]
fn a_law_s_own_parameter_multiplies_only_that_law_s_runs() {
    let (p, c) = models();
    let readme = "[sweep]\ncontrollers = [\"SMC\", \"AFSMC\"]\nsampling = \"grid\"\n[scenario]\ntheta0_deg = 8.0\n\
                  [plant]\npendulum_length = { range = [0.15, 0.9], points = 16 }\n\
                  friction_scale = { range = [0.0, 3.0], points = 13 }\nend_stops = [false, true]\n\
                  [controller]\nsmc_Q = [4.0, 8.0, 16.0]\n[metrics]\nx_limit = 1.0\n";
    let s = parse(readme).unwrap();
    let runs = s.expand(&p, &c).unwrap();
    let points = 16 * 13 * 2;
    assert_eq!(s.point_count(), points * 3);
    assert_eq!((s.runs_of("SMC"), s.runs_of("AFSMC")), (points * 3, points));
    assert_eq!(runs.len(), 2496 - 832);
    assert_eq!(s.run_count(), runs.len());
    assert!(s.summary().contains("(SMC 1248, AFSMC 416) = 1664 runs"), "{}", s.summary());
    assert_eq!(runs.iter().map(|r| r.id).collect::<Vec<_>>(), (0..runs.len()).collect::<Vec<_>>(), "ids without gaps");
    let q = s.varied_fields().iter().position(|f| f == "controller.smc_Q").unwrap();
    let (smc, afsmc): (Vec<_>, Vec<_>) = runs.iter().partition(|r| r.controller == "SMC");
    assert_eq!((smc.len(), afsmc.len()), (1248, 416));
    // no two runs of a law alike: the plant and the parameters the law uses differ
    for group in [&smc, &afsmc] {
        let mut seen = std::collections::BTreeSet::new();
        for r in group.iter() {
            assert!(seen.insert(format!("{:?} {:?}", r.assignments, r.flags)), "run {} repeats another", r.id);
        }
    }
    // an AFSMC run neither sets nor records smc_Q; an SMC run does both
    for r in &afsmc {
        assert_eq!(r.values[q], None);
        assert!(!r.assignments.iter().any(|(_, n, _)| n == "smc_Q"), "run {} sets smc_Q", r.id);
    }
    let qs: std::collections::BTreeSet<String> = smc.iter().map(|r| format!("{:?}", r.values[q])).collect();
    assert_eq!(qs.len(), 3);
    let lines = ipc_sweep::plan::run_lines(&s, &runs);
    let afsmc_line: serde_json::Value =
        serde_json::from_str(lines.lines().find(|l| l.contains("\"AFSMC\"")).unwrap()).unwrap();
    assert_eq!(afsmc_line["values"][q], serde_json::Value::Null);

    // parameters of both laws: each multiplies its own runs only (2 x 3 grid points of gains)
    let both = parse(
        "[plant]\npendulum_length = [0.3, 0.5]\n[controller]\nsmc_lambda = [5.0, 6.0]\n\
                      afsmc_width = [0.5, 1.0, 2.0]\ngamma = [10.0, 20.0]\n",
    )
    .unwrap();
    assert_eq!((both.runs_of("SMC"), both.runs_of("AFSMC")), (2 * 2 * 2, 2 * 3 * 2));
    assert_eq!(both.expand(&p, &c).unwrap().len(), 8 + 12);

    // random sampling keeps every sample (each is a draw), with the other law's value blank
    let r = parse("[sweep]\nsampling = \"random\"\nsamples = 10\nseed = 2\n[controller]\nsmc_Q = [4.0, 8.0]\n")
        .unwrap()
        .expand(&p, &c)
        .unwrap();
    assert_eq!(r.len(), 20);
    assert!(r.iter().all(|r| (r.controller == "AFSMC") == r.values[0].is_none()));
}

#[test]
fn the_law_of_a_parameter_comes_from_the_algorithm_names() {
    use ipc_sweep::spec::law_of_parameter;
    assert_eq!(law_of_parameter("smc_Q"), Some("SMC"));
    assert_eq!(law_of_parameter("afsmc_lambda"), Some("AFSMC"));
    assert_eq!(law_of_parameter("gamma"), None);
    assert_eq!(law_of_parameter("pendulum_length"), None);
    assert_eq!(law_of_parameter("smc"), None);
    // every controller parameter named for a law belongs to a law the FMU offers
    let (_, c) = models();
    let owned: Vec<&str> = c.parameter_names().into_iter().filter(|n| law_of_parameter(n).is_some()).collect();
    assert!(owned.contains(&"smc_Q") && owned.contains(&"afsmc_width"), "{owned:?}");
    // a law's own parameter in a sweep that does not run the law is refused
    let e = parse("[sweep]\ncontrollers = [\"AFSMC\"]\n[controller]\nsmc_Q = [4.0, 8.0]\n").err().unwrap();
    assert_eq!(e.field(), Some("controller.smc_Q"));
    assert!(e.to_string().contains("only SMC uses it"), "{e}");
}

/// The shape of a SPEC (which keys, of which type) is serde's check: an unknown key in any
/// table comes back typed, with the keys that table takes and the closest one; a value of the
/// wrong type names its field down to the list index.
#[test]
fn unknown_keys_and_wrong_types_are_named_in_every_table() {
    let unknown = [
        ("[plnat]\ncart_mass = 2.0\n", "plnat", Some("plant"), "report"),
        ("[sweep]\ncontrolers = [\"SMC\"]\n", "sweep.controlers", Some("controllers"), "seed"),
        ("[scenario]\nthta0_deg = 3\n", "scenario.thta0_deg", Some("theta0_deg"), "step"),
        (
            "[plant]\ncart_mass = { rnage = [1.0, 2.0], points = 3 }\n",
            "plant.cart_mass.rnage",
            Some("range"),
            "same_as",
        ),
        ("[metrics]\nx_limt = 1\n", "metrics.x_limt", Some("x_limit"), "record"),
        ("[report]\nzzzzzz = 1\n", "report.zzzzzz", None, "map"),
    ];
    for (text, field, closest, takes) in unknown {
        match parse(text).err() {
            Some(SpecError::UnknownKey { field: f, suggestion, expected }) => {
                assert_eq!((f.as_str(), suggestion.as_deref()), (field, closest), "{text}");
                assert!(expected.iter().any(|k| k == takes), "{text}: {expected:?}");
            }
            other => panic!("{text}: {other:?}"),
        }
    }
    let wrong = [
        ("[sweep]\nseed = \"x\"\nsampling = \"random\"\nsamples = 2\n", "sweep.seed", "an integer", "string"),
        ("[sweep]\ncontrollers = \"SMC\"\n", "sweep.controllers", "a list", "string"),
        ("sweep = 1\n", "[sweep]", "a table", "integer"),
        ("[scenario]\nstep = true\n", "scenario.step", "a number", "boolean"),
        ("[plant]\ncart_mass = [1.0, \"a\"]\n", "plant.cart_mass[1]", "a number", "string"),
        ("[plant]\ncart_mass = [1.0, [2.0]]\n", "plant.cart_mass[1]", "a number", "array"),
        (
            "[plant]\ncart_mass = { range = [1.0, \"b\"], points = 3 }\n",
            "plant.cart_mass.range[1]",
            "a number",
            "string",
        ),
        ("[plant]\ncart_mass = { range = 1.0, points = 3 }\n", "plant.cart_mass.range", "[low, high]", "float"),
        ("[metrics]\nrecord = [3]\n", "metrics.record[0]", "a string", "integer"),
        ("[plant]\ncart_mass = 1979-05-27\n", "plant.cart_mass", "a value, a list of values or a table", "datetime"),
    ];
    for (text, field, expected, found) in wrong {
        match parse(text).err() {
            Some(SpecError::WrongType { field: f, expected: e, found: got }) => {
                assert_eq!((f.as_str(), e.as_str(), got), (field, expected, found), "{text}");
            }
            other => panic!("{text}: {other:?}"),
        }
    }
}
