//! The FMI 2.0 and FMI 3.0 model descriptions of each FMU, both rendered from the one
//! declaration per variable, read back as XML and compared variable by variable: the same
//! names, value references, types, units, start values, bounds, causality, variability,
//! initial, derivatives and output dependencies, the same states, initial unknowns and number
//! of event indicators. The only variables FMI 3.0 adds are the independent `time` and one
//! local per event indicator.

use ipc_package::xml::{parse, Element};
use ipc_package::FMUS;
use std::collections::{BTreeMap, BTreeSet};

/// What both versions say about a variable, in version-neutral words.
#[derive(Debug, PartialEq)]
struct Var {
    vr: String,
    kind: String,
    declared_type: Option<String>,
    causality: String,
    variability: String,
    initial: Option<String>,
    unit: Option<String>,
    display_unit: Option<String>,
    start: Option<String>,
    min: Option<String>,
    max: Option<String>,
    description: Option<String>,
    /// Name of the state this variable is the derivative of.
    derivative_of: Option<String>,
    /// For outputs: the names of the variables it depends on (None: no Output entry).
    dependencies: Option<Vec<String>>,
}

struct Description {
    vars: BTreeMap<String, Var>,
    derivatives: BTreeSet<String>,
    initial_unknowns: BTreeSet<String>,
    event_indicators: usize,
    units: Vec<Element>,
    log_categories: Vec<(String, String)>,
    default_experiment: Vec<(String, String)>,
}

fn attr(e: &Element, k: &str) -> Option<String> {
    e.attr(k).map(str::to_string)
}

fn fmi2(xml: &str) -> Description {
    let root = parse(xml).unwrap();
    assert_eq!(root.attr("fmiVersion"), Some("2.0"));
    let scalars: Vec<&Element> = root.child("ModelVariables").unwrap().children_named("ScalarVariable").collect();
    let name_at = |index: &str| -> String {
        let i: usize = index.parse().unwrap();
        scalars[i - 1].attr("name").unwrap().to_string()
    };
    let structure = root.child("ModelStructure").unwrap();
    let unknowns = |list: &str| -> Vec<&Element> {
        structure.child(list).map(|l| l.children_named("Unknown").collect()).unwrap_or_default()
    };
    let mut deps = BTreeMap::new();
    for u in unknowns("Outputs") {
        let names: Vec<String> = u.attr("dependencies").unwrap_or("").split_whitespace().map(|i| name_at(i)).collect();
        deps.insert(name_at(u.attr("index").unwrap()), names);
    }
    let mut vars = BTreeMap::new();
    for s in &scalars {
        let t = &s.children[0];
        let name = s.attr("name").unwrap().to_string();
        let kind = match t.name.as_str() {
            "Real" => "Float64",
            "Integer" => "Int32",
            other => other,
        };
        vars.insert(
            name.clone(),
            Var {
                vr: attr(s, "valueReference").unwrap(),
                kind: kind.to_string(),
                declared_type: attr(t, "declaredType"),
                causality: attr(s, "causality").unwrap_or("local".into()),
                variability: attr(s, "variability").unwrap_or("continuous".into()),
                initial: attr(s, "initial"),
                unit: attr(t, "unit"),
                display_unit: attr(t, "displayUnit"),
                start: attr(t, "start"),
                min: attr(t, "min"),
                max: attr(t, "max"),
                description: attr(s, "description"),
                derivative_of: t.attr("derivative").map(name_at),
                dependencies: deps.remove(&name),
            },
        );
    }
    Description {
        vars,
        derivatives: unknowns("Derivatives").iter().map(|u| name_at(u.attr("index").unwrap())).collect(),
        initial_unknowns: unknowns("InitialUnknowns").iter().map(|u| name_at(u.attr("index").unwrap())).collect(),
        event_indicators: root.attr("numberOfEventIndicators").unwrap_or("0").parse().unwrap(),
        units: root.child("UnitDefinitions").map(|u| u.children.clone()).unwrap_or_default(),
        log_categories: categories(&root),
        default_experiment: root.child("DefaultExperiment").unwrap().attributes.clone(),
    }
}

fn categories(root: &Element) -> Vec<(String, String)> {
    root.child("LogCategories")
        .unwrap()
        .children_named("Category")
        .map(|c| (attr(c, "name").unwrap(), attr(c, "description").unwrap()))
        .collect()
}

/// The FMI 3.0 description, and the variables it has beyond the declarations.
fn fmi3(xml: &str) -> (Description, Vec<(String, Var)>) {
    let root = parse(xml).unwrap();
    assert_eq!(root.attr("fmiVersion"), Some("3.0"));
    let all = &root.child("ModelVariables").unwrap().children;
    let name_of = |vr: &str| -> String {
        let v = all.iter().find(|v| v.attr("valueReference") == Some(vr));
        v.unwrap_or_else(|| panic!("no variable has value reference {vr}")).attr("name").unwrap().to_string()
    };
    let structure = root.child("ModelStructure").unwrap();
    let listed = |element: &str| -> Vec<String> {
        structure.children_named(element).map(|u| name_of(u.attr("valueReference").unwrap())).collect()
    };
    let mut deps = BTreeMap::new();
    for u in structure.children_named("Output") {
        let names: Vec<String> = u.attr("dependencies").unwrap_or("").split_whitespace().map(|v| name_of(v)).collect();
        deps.insert(name_of(u.attr("valueReference").unwrap()), names);
    }
    let indicators = listed("EventIndicator");
    let mut vars = BTreeMap::new();
    let mut added = Vec::new();
    for v in all {
        let name = attr(v, "name").unwrap();
        let var = Var {
            vr: attr(v, "valueReference").unwrap(),
            kind: v.name.clone(),
            declared_type: attr(v, "declaredType"),
            causality: attr(v, "causality").unwrap_or("local".into()),
            variability: attr(v, "variability").unwrap_or("continuous".into()),
            initial: attr(v, "initial"),
            unit: attr(v, "unit"),
            display_unit: attr(v, "displayUnit"),
            start: attr(v, "start").or_else(|| v.child("Start").and_then(|s| attr(s, "value"))),
            min: attr(v, "min"),
            max: attr(v, "max"),
            description: attr(v, "description"),
            derivative_of: v.attr("derivative").map(name_of),
            dependencies: deps.remove(&name),
        };
        if var.causality == "independent" || indicators.contains(&name) {
            added.push((name, var));
        } else {
            vars.insert(name, var);
        }
    }
    let description = Description {
        vars,
        derivatives: listed("ContinuousStateDerivative").into_iter().collect(),
        initial_unknowns: listed("InitialUnknown").into_iter().collect(),
        event_indicators: indicators.len(),
        units: root.child("UnitDefinitions").map(|u| u.children.clone()).unwrap_or_default(),
        log_categories: categories(&root),
        default_experiment: root.child("DefaultExperiment").unwrap().attributes.clone(),
    };
    (description, added)
}

#[test]
fn fmi2_and_fmi3_descriptions_agree_one_to_one() {
    for spec in FMUS {
        let id = spec.info.model_identifier;
        let two = fmi2(&fmi_export::description::model_description(spec.info));
        let (three, added) = fmi3(&fmi_export::fmi3::description::model_description(spec.info));
        assert_eq!(
            two.vars.keys().collect::<Vec<_>>(),
            three.vars.keys().collect::<Vec<_>>(),
            "{id}: the same variables"
        );
        for (name, v2) in &two.vars {
            assert_eq!(v2, &three.vars[name], "{id}: variable {name}");
        }
        assert_eq!(two.derivatives, three.derivatives, "{id}: state derivatives");
        assert_eq!(two.initial_unknowns, three.initial_unknowns, "{id}: initial unknowns");
        assert_eq!(two.event_indicators, three.event_indicators, "{id}: number of event indicators");
        assert_eq!(two.units, three.units, "{id}: unit definitions");
        assert_eq!(two.default_experiment, three.default_experiment, "{id}: default experiment");
        let names = |d: &Description| d.log_categories.iter().map(|c| c.0.clone()).collect::<Vec<_>>();
        assert_eq!(names(&two), names(&three), "{id}: log categories");
        // FMI 3.0 adds exactly one independent variable, time, and the event indicators, on
        // value references none of the FMI 2.0 variables has.
        let independent: Vec<&String> =
            added.iter().filter(|(_, v)| v.causality == "independent").map(|(n, _)| n).collect();
        assert_eq!(independent, ["time"], "{id}: exactly one independent variable");
        assert_eq!(added.len(), 1 + two.event_indicators, "{id}: {added:?}");
        let taken: BTreeSet<&String> = two.vars.values().map(|v| &v.vr).collect();
        for (name, v) in &added {
            assert!(!taken.contains(&v.vr), "{id}: {name} has value reference {}, which FMI 2.0 uses", v.vr);
            assert_eq!((v.kind.as_str(), v.variability.as_str()), ("Float64", "continuous"), "{id}: {name}");
        }
    }
}

#[test]
fn fmi3_names_enumeration_items_and_log_categories_as_fmi2_does() {
    for spec in FMUS {
        let x2 = parse(&fmi_export::description::model_description(spec.info)).unwrap();
        let x3 = parse(&fmi_export::fmi3::description::model_description(spec.info)).unwrap();
        let items = |types: Vec<&Element>| -> Vec<(String, Vec<Vec<(String, String)>>)> {
            types
                .iter()
                .map(|t| {
                    let items = t.descendants_named("Item").iter().map(|i| i.attributes.clone()).collect();
                    (attr(t, "name").unwrap(), items)
                })
                .collect()
        };
        assert_eq!(
            items(x2.descendants_named("SimpleType")),
            items(x3.descendants_named("EnumerationType")),
            "{}: enumeration types and items",
            spec.info.model_identifier
        );
        // The category descriptions differ only in the version of the status names.
        for ((n2, d2), (n3, d3)) in categories(&x2).iter().zip(categories(&x3)) {
            assert_eq!((n2, d2.replace("fmi2", "fmi3")), (&n3, d3), "{}", spec.info.model_identifier);
        }
    }
}
