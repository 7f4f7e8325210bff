//! `modelDescription.xml` generated from the toy's declarations: well-formed XML, every
//! variable once with its value reference, outputs and their dependencies in ModelStructure,
//! and a GUID that follows every change of the declarations.

mod common;

use common::*;
use fmi_export::description::{guid, model_description};
use fmi_export::variables::*;
use std::collections::BTreeSet;

// ------------------------------------------------------------------------------------------
// A minimal, strict XML reader: elements, attributes, comments and the XML declaration; no
// character data (modelDescription.xml has none), no DTD, no CDATA.
// ------------------------------------------------------------------------------------------

#[derive(Debug)]
struct El {
    name: String,
    attrs: Vec<(String, String)>,
    children: Vec<El>,
}

impl El {
    fn attr(&self, k: &str) -> Option<&str> {
        self.attrs.iter().find(|(n, _)| n == k).map(|(_, v)| v.as_str())
    }
    fn child(&self, name: &str) -> Option<&El> {
        self.children.iter().find(|c| c.name == name)
    }
    fn children_named<'a>(&'a self, name: &'a str) -> impl Iterator<Item = &'a El> + 'a {
        self.children.iter().filter(move |c| c.name == name)
    }
}

struct Reader<'a> {
    s: &'a str,
    pos: usize,
}

impl<'a> Reader<'a> {
    fn err<T>(&self, what: &str) -> Result<T, Box<dyn std::error::Error>> {
        let ctx: String = self.s[self.pos..].chars().take(40).collect();
        Err(format!("{what} at byte {}: {ctx:?}", self.pos).into())
    }
    fn rest(&self) -> &'a str {
        &self.s[self.pos..]
    }
    fn skip_ws(&mut self) {
        while let Some(c) = self.rest().chars().next() {
            if c.is_ascii_whitespace() {
                self.pos += 1;
            } else {
                break;
            }
        }
    }
    fn eat(&mut self, t: &str) -> bool {
        if self.rest().starts_with(t) {
            self.pos += t.len();
            true
        } else {
            false
        }
    }
    fn name(&mut self) -> Result<String, Box<dyn std::error::Error>> {
        let start = self.pos;
        for (i, c) in self.rest().char_indices() {
            let ok = if i == 0 {
                c.is_ascii_alphabetic() || c == '_' || c == ':'
            } else {
                c.is_ascii_alphanumeric() || "_:.-".contains(c)
            };
            if !ok {
                break;
            }
            self.pos = start + i + c.len_utf8();
        }
        if self.pos == start {
            return self.err("expected a name");
        }
        Ok(self.s[start..self.pos].to_string())
    }
    /// Skip whitespace and comments.
    fn misc(&mut self) -> Result<(), Box<dyn std::error::Error>> {
        loop {
            self.skip_ws();
            if self.eat("<!--") {
                let end = self.rest().find("-->").ok_or("unterminated comment")?;
                if self.rest()[..end].contains("--") {
                    return self.err("'--' inside a comment");
                }
                self.pos += end + 3;
            } else {
                return Ok(());
            }
        }
    }
    fn attr_value(&mut self) -> Result<String, Box<dyn std::error::Error>> {
        let q = match self.rest().chars().next() {
            Some(q @ ('"' | '\'')) => q,
            _ => return self.err("attribute value not quoted"),
        };
        self.pos += 1;
        let end = self.rest().find(q).ok_or("unterminated attribute value")?;
        let raw = &self.rest()[..end];
        self.pos += end + 1;
        let mut out = String::new();
        let mut rest = raw;
        while let Some(i) = rest.find(['&', '<']) {
            out.push_str(&rest[..i]);
            if rest[i..].starts_with('<') {
                return Err(format!("'<' in attribute value {raw:?}").into());
            }
            let semi = rest[i..].find(';').ok_or_else(|| format!("bare '&' in {raw:?}"))?;
            let ent = &rest[i + 1..i + semi];
            let c = match ent {
                "amp" => '&',
                "lt" => '<',
                "gt" => '>',
                "quot" => '"',
                "apos" => '\'',
                _ if ent.starts_with("#x") => u32::from_str_radix(&ent[2..], 16)
                    .ok()
                    .and_then(char::from_u32)
                    .ok_or_else(|| format!("bad character reference &{ent};"))?,
                _ if ent.starts_with('#') => ent[1..]
                    .parse::<u32>()
                    .ok()
                    .and_then(char::from_u32)
                    .ok_or_else(|| format!("bad character reference &{ent};"))?,
                _ => return Err(format!("unknown entity &{ent}; in {raw:?}").into()),
            };
            out.push(c);
            rest = &rest[i + semi + 1..];
        }
        out.push_str(rest);
        Ok(out)
    }
    fn element(&mut self) -> Result<El, Box<dyn std::error::Error>> {
        if !self.eat("<") {
            return self.err("expected '<'");
        }
        let name = self.name()?;
        let mut attrs: Vec<(String, String)> = Vec::new();
        loop {
            let had_ws = self.rest().starts_with(|c: char| c.is_ascii_whitespace());
            self.skip_ws();
            if self.eat("/>") {
                return Ok(El { name, attrs, children: vec![] });
            }
            if self.eat(">") {
                break;
            }
            if !had_ws {
                return self.err("expected whitespace before an attribute");
            }
            let k = self.name()?;
            self.skip_ws();
            if !self.eat("=") {
                return self.err("expected '='");
            }
            self.skip_ws();
            let v = self.attr_value()?;
            if attrs.iter().any(|(n, _)| *n == k) {
                return self.err(&format!("duplicate attribute {k}"));
            }
            attrs.push((k, v));
        }
        let mut children = Vec::new();
        loop {
            self.misc()?;
            if self.eat("</") {
                let close = self.name()?;
                self.skip_ws();
                if close != name || !self.eat(">") {
                    return self.err(&format!("</{close}> does not close <{name}>"));
                }
                return Ok(El { name, attrs, children });
            }
            if self.rest().starts_with('<') {
                children.push(self.element()?);
            } else {
                return self.err(&format!("character data or end of input inside <{name}>"));
            }
        }
    }
}

fn parse(xml: &str) -> Result<El, Box<dyn std::error::Error>> {
    let mut r = Reader { s: xml, pos: 0 };
    if !r.eat("<?xml ") {
        return r.err("no XML declaration at the very start");
    }
    let end = r.rest().find("?>").ok_or("unterminated XML declaration")?;
    if !r.rest()[..end].contains(r#"encoding="UTF-8""#) {
        return r.err("declaration without encoding UTF-8");
    }
    r.pos += end + 2;
    r.misc()?;
    let root = r.element()?;
    r.misc()?;
    if r.pos != xml.len() {
        return r.err("content after the root element");
    }
    Ok(root)
}

#[test]
fn the_reader_rejects_broken_xml() {
    let ok = r#"<?xml version="1.0" encoding="UTF-8"?><a x="1 &amp; &#10;"><!-- c --><b/></a>"#;
    assert_eq!(parse(ok).unwrap().attr("x"), Some("1 & \n"));
    for bad in [
        r#"<?xml version="1.0" encoding="UTF-8"?><a><b></a>"#,
        r#"<?xml version="1.0" encoding="UTF-8"?><a x="1" x="2"/>"#,
        r#"<?xml version="1.0" encoding="UTF-8"?><a x="a & b"/>"#,
        r#"<?xml version="1.0" encoding="UTF-8"?><a x="a < b"/>"#,
        r#"<?xml version="1.0" encoding="UTF-8"?><a x=1/>"#,
        r#"<?xml version="1.0" encoding="UTF-8"?><a/><b/>"#,
        r#"<?xml version="1.0" encoding="UTF-8"?><a>text</a>"#,
        r#"<a/>"#,
    ] {
        assert!(parse(bad).is_err(), "accepted {bad}");
    }
}

// ------------------------------------------------------------------------------------------

fn causality_name(c: Causality) -> &'static str {
    match c {
        Causality::Parameter => "parameter",
        Causality::CalculatedParameter => "calculatedParameter",
        Causality::Input => "input",
        Causality::Output => "output",
        Causality::Local => "local",
    }
}

fn variability_name(v: Variability) -> &'static str {
    match v {
        Variability::Constant => "constant",
        Variability::Fixed => "fixed",
        Variability::Tunable => "tunable",
        Variability::Discrete => "discrete",
        Variability::Continuous => "continuous",
    }
}

fn is_guid(g: &str) -> bool {
    let b = g.as_bytes();
    b.len() == 38
        && b[0] == b'{'
        && b[37] == b'}'
        && g[1..37].char_indices().all(
            |(i, c)| {
                if [8, 13, 18, 23].contains(&i) {
                    c == '-'
                } else {
                    c.is_ascii_hexdigit()
                }
            },
        )
}

#[test]
fn the_description_is_well_formed_and_complete() {
    let xml = model_description(&INFO);
    let root = parse(&xml).unwrap_or_else(|e| panic!("not well-formed: {e}\n{xml}"));
    assert_eq!(root.name, "fmiModelDescription");
    assert_eq!(root.attr("fmiVersion"), Some("2.0"));
    assert_eq!(root.attr("modelName"), Some("Toy"));
    let g = root.attr("guid").expect("guid attribute");
    assert!(is_guid(g), "GUID format: {g}");
    assert_eq!(g, guid(&INFO), "the XML carries the GUID the binary checks");
    assert_eq!(root.child("CoSimulation").and_then(|c| c.attr("modelIdentifier")), Some("Toy"));
    assert!(root.child("ModelExchange").is_none());

    // Log categories.
    let cats: Vec<&str> = root
        .child("LogCategories")
        .expect("LogCategories")
        .children_named("Category")
        .map(|c| c.attr("name").unwrap())
        .collect();
    for c in LOG_CATEGORIES {
        assert_eq!(cats.iter().filter(|n| **n == c.name).count(), 1, "category {}", c.name);
    }

    // Types and units the variables refer to.
    let types = root.child("TypeDefinitions").expect("TypeDefinitions");
    let units: BTreeSet<&str> = root
        .child("UnitDefinitions")
        .map(|u| u.children_named("Unit").map(|u| u.attr("name").unwrap()).collect())
        .unwrap_or_default();

    // Every variable once, in declaration order (the index), with its value reference.
    let mv = root.child("ModelVariables").expect("ModelVariables");
    let svs: Vec<&El> = mv.children_named("ScalarVariable").collect();
    assert_eq!(svs.len(), mv.children.len(), "only ScalarVariable in ModelVariables");
    assert_eq!(svs.len(), VARIABLES.len());
    let mut names = BTreeSet::new();
    let mut vrs = BTreeSet::new();
    for (sv, v) in svs.iter().zip(VARIABLES) {
        let name = sv.attr("name").unwrap();
        assert!(names.insert((name, sv.children[0].name.clone())), "{name} twice");
        let vr: u32 = sv.attr("valueReference").unwrap().parse().unwrap();
        // Value references are unique per base type; here they are unique altogether.
        assert!(vrs.insert(vr), "value reference {vr} twice");
        assert_eq!(name, v.name);
        assert_eq!(vr, v.vr, "{name}");
        assert_eq!(sv.attr("causality"), Some(causality_name(v.causality)), "{name}");
        assert_eq!(sv.attr("variability"), Some(variability_name(v.variability)), "{name}");
        assert_eq!(sv.attr("description"), Some(v.description), "{name}: escaping");
        assert_eq!(sv.children.len(), 1, "{name}: one type element");
        let t = &sv.children[0];
        let tag = match v.kind {
            Kind::Real => "Real",
            Kind::Integer => "Integer",
            Kind::Boolean => "Boolean",
            Kind::String => "String",
            Kind::Enumeration(_) => "Enumeration",
        };
        assert_eq!(t.name, tag, "{name}");
        if let Kind::Enumeration(et) = v.kind {
            assert_eq!(t.attr("declaredType"), Some(et), "{name}");
            let st = types
                .children_named("SimpleType")
                .find(|s| s.attr("name") == Some(et))
                .unwrap_or_else(|| panic!("{name}: type {et} not defined"));
            let items: Vec<i32> = st
                .child("Enumeration")
                .unwrap()
                .children_named("Item")
                .map(|i| i.attr("value").unwrap().parse().unwrap())
                .collect();
            assert_eq!(items, vec![METHOD_EULER, METHOD_EXACT, METHOD_HEUN]);
            let start: i32 = t.attr("start").unwrap().parse().unwrap();
            assert!(items.contains(&start), "{name}: start {start} is not an item");
        }
        if let Some(u) = v.unit {
            assert_eq!(t.attr("unit"), Some(u), "{name}");
            assert!(units.contains(u), "{name}: unit {u} not in UnitDefinitions");
        }
        let start = t.attr("start");
        match v.start {
            None => assert_eq!(start, None, "{name}"),
            Some(Start::Real(x)) => assert_eq!(start.unwrap().parse::<f64>().unwrap(), x, "{name}"),
            Some(Start::Integer(x)) => assert_eq!(start.unwrap().parse::<i32>().unwrap(), x, "{name}"),
            Some(Start::Boolean(x)) => assert_eq!(start, Some(if x { "true" } else { "false" }), "{name}"),
            Some(Start::String(x)) => assert_eq!(start, Some(x), "{name}"),
        }
        for (attr, val) in [("min", v.min), ("max", v.max)] {
            match val {
                None => assert_eq!(t.attr(attr), None, "{name}"),
                Some(x) => assert_eq!(t.attr(attr).unwrap().parse::<f64>().unwrap(), x, "{name}.{attr}"),
            }
        }
    }

    // ModelStructure: every output once, ascending, with its dependencies (1-based indices).
    let ms = root.child("ModelStructure").expect("ModelStructure");
    let index = |n: &str| VARIABLES.iter().position(|v| v.name == n).unwrap() + 1;
    let expected: Vec<(usize, String)> = VARIABLES
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Output)
        .map(|(i, v)| {
            let deps: Vec<String> = v.depends_on.iter().map(|d| index(d).to_string()).collect();
            (i + 1, deps.join(" "))
        })
        .collect();
    assert_eq!(expected.len(), 4);
    let outputs: Vec<(usize, String)> = ms
        .child("Outputs")
        .expect("Outputs")
        .children_named("Unknown")
        .map(|u| {
            (
                u.attr("index").unwrap().parse().unwrap(),
                // An absent attribute would mean "depends on everything".
                u.attr("dependencies").expect("dependencies attribute").to_string(),
            )
        })
        .collect();
    assert_eq!(outputs, expected);
    assert!(outputs.contains(&(index("yu"), index("u").to_string())), "yu has direct feedthrough from u");
    assert!(outputs.contains(&(index("y"), String::new())), "y has none");

    // InitialUnknowns: the outputs (initial = calculated), ascending.
    let iu: Vec<usize> = ms
        .child("InitialUnknowns")
        .expect("InitialUnknowns")
        .children_named("Unknown")
        .map(|u| u.attr("index").unwrap().parse().unwrap())
        .collect();
    assert_eq!(iu, expected.iter().map(|(i, _)| *i).collect::<Vec<_>>());
}

#[test]
fn the_guid_is_deterministic() {
    let a = copy_info(&INFO);
    assert_eq!(guid(&a), guid(&INFO));
    assert_eq!(model_description(&a), model_description(&INFO));
}

#[test]
fn the_guid_changes_with_every_declaration_change() {
    type Change = Box<dyn FnOnce(&mut Variable)>;
    let variable_changes: Vec<(&str, u32, Change)> = vec![
        ("tau start", vr::tau, Box::new(|v| v.start = Some(Start::Real(2.0)))),
        (
            "tau start by one ulp",
            vr::tau,
            Box::new(|v| v.start = Some(Start::Real(f64::from_bits(1.0f64.to_bits() + 1)))),
        ),
        ("tau min", vr::tau, Box::new(|v| v.min = Some(0.1))),
        ("tau max", vr::tau, Box::new(|v| v.max = Some(100.0))),
        ("tau unit", vr::tau, Box::new(|v| v.unit = None)),
        ("tau description", vr::tau, Box::new(|v| v.description = "Time constant")),
        ("tau variability", vr::tau, Box::new(|v| v.variability = Variability::Tunable)),
        ("gain variability", vr::gain, Box::new(|v| v.variability = Variability::Fixed)),
        ("u causality", vr::u, Box::new(|v| v.causality = Causality::Parameter)),
        ("y depends on u", vr::y, Box::new(|v| v.depends_on = &["u"])),
        ("yu depends on nothing", vr::yu, Box::new(|v| v.depends_on = &[])),
        ("y initial", vr::y, Box::new(|v| v.initial = Some(Initial::Calculated))),
        ("y0 renamed", vr::y0, Box::new(|v| v.name = "y_0")),
        ("n_fixed start", vr::n_fixed, Box::new(|v| v.start = Some(Start::Integer(4)))),
        ("n_fixed max", vr::n_fixed, Box::new(|v| v.max = Some(6.0))),
        ("enabled start", vr::enabled, Box::new(|v| v.start = Some(Start::Boolean(false)))),
        ("label start", vr::label, Box::new(|v| v.start = Some(Start::String("toy2")))),
        ("steps_taken kind", vr::steps_taken, Box::new(|v| v.kind = Kind::Real)),
        ("u display unit", vr::u, Box::new(|v| v.display_unit = Some("s"))),
    ];
    let base = guid(&INFO);
    let mut seen = vec![("base".to_string(), base.clone())];
    for (what, vr, change) in variable_changes {
        let info = info_with_variable(vr, change);
        seen.push((what.to_string(), guid(&info)));
    }
    // Changes outside the variables.
    static OTHER_METHOD: EnumType = EnumType {
        name: "Method",
        description: "How the lag is integrated over a communication step",
        items: &[
            EnumItem { name: "euler", value: METHOD_EULER, description: "Explicit Euler with `substeps` substeps" },
            EnumItem { name: "exact", value: METHOD_EXACT, description: "Exact solution for constant u" },
            EnumItem { name: "heun", value: 3, description: "Heun's method, one step" },
        ],
    };
    let mut i = copy_info(&INFO);
    i.enumerations = std::slice::from_ref(&OTHER_METHOD);
    seen.push(("enumeration item value".into(), guid(&i)));
    let mut i = copy_info(&INFO);
    i.model_identifier = "Toy2";
    seen.push(("model identifier".into(), guid(&i)));
    let mut i = copy_info(&INFO);
    i.units = &[];
    seen.push(("units".into(), guid(&i)));
    let mut i = copy_info(&INFO);
    i.default_experiment.step_size = 0.02;
    seen.push(("default step size".into(), guid(&i)));
    // INFO_V2 is the "tau start" variant built separately: equal declarations, equal GUIDs.
    assert_eq!(guid(&INFO_V2), seen.iter().find(|(w, _)| w == "tau start").unwrap().1);

    let mut problems = Vec::new();
    for (k, (a, ga)) in seen.iter().enumerate() {
        assert!(is_guid(ga), "{a}: {ga}");
        for (b, gb) in &seen[..k] {
            if ga == gb {
                problems.push(format!("{a} and {b} have the same GUID {ga}"));
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}
