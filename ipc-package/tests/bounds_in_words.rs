//! Issue 15 (3b): no declared `min`/`max` of modelDescription.xml contradicts the bound the
//! description states in words. FMI 2.0 bounds are inclusive, so a value that "must be > 0"
//! cannot be declared with `min="0.0"`; such a bound is left undeclared and checked at
//! initialisation. The XML is the one each FMU ships (rendered from the declarations); one
//! check for every FMU of `ipc_package::FMUS`.

use fmi_export::description::model_description;

/// `(name, description, min, max)` of every ScalarVariable, read from the XML text.
fn scalar_variables(xml: &str) -> Vec<(String, String, Option<f64>, Option<f64>)> {
    let attr = |tag: &str, key: &str| -> Option<String> {
        let start = tag.find(&format!(" {key}=\""))? + key.len() + 3;
        let len = tag[start..].find('"')?;
        Some(
            tag[start..start + len]
                .replace("&gt;", ">")
                .replace("&lt;", "<")
                .replace("&quot;", "\"")
                .replace("&apos;", "'")
                .replace("&amp;", "&"),
        )
    };
    let number = |s: Option<String>| s.map(|s| s.parse::<f64>().unwrap_or_else(|e| panic!("bound {s:?}: {e}")));
    xml.split("<ScalarVariable").skip(1).map(|chunk| {
        let body = &chunk[..chunk.find("</ScalarVariable>").expect("unterminated ScalarVariable")];
        let head = &body[..body.find('>').unwrap()];
        let inner = &body[body.find('>').unwrap()..];
        let name = attr(head, "name").expect("a ScalarVariable without name");
        let description = attr(head, "description").unwrap_or_default();
        (name, description, number(attr(inner, "min")), number(attr(inner, "max")))
    }).collect()
}

/// A number in the words: a decimal, `pi` or `pi/2`.
fn word_number(s: &str) -> Option<f64> {
    match s {
        "pi" => Some(std::f64::consts::PI),
        "pi/2" => Some(std::f64::consts::FRAC_PI_2),
        _ => s.parse().ok(),
    }
}

/// The strict bounds the description states: "> a", "< b" and "in (a, b)" (open ends).
fn strict_bounds_in_words(d: &str) -> (Vec<f64>, Vec<f64>) {
    let (mut lower, mut upper) = (Vec::new(), Vec::new());
    let token = |rest: &str| -> Option<f64> {
        let t: String = rest.trim_start().chars().take_while(|c| !c.is_whitespace() && *c != ')' && *c != ',' && *c != ';').collect();
        word_number(&t)
    };
    for (i, c) in d.char_indices() {
        let rest = &d[i + 1..];
        // "> 0" is strict; ">= 0" is not.
        if (c == '>' || c == '<') && rest.starts_with(' ') {
            if let Some(x) = token(rest) {
                if c == '>' { lower.push(x) } else { upper.push(x) }
            }
        }
    }
    for (i, _) in d.match_indices("in (") {
        let inside = &d[i + 4..];
        if let Some(end) = inside.find(')') {
            let parts: Vec<&str> = inside[..end].split(',').map(str::trim).collect();
            if let [a, b] = parts[..] {
                if let Some(a) = word_number(a) { lower.push(a) }
                if let Some(b) = word_number(b.trim_end_matches(']')) { upper.push(b) }
            }
        }
    }
    (lower, upper)
}

/// Every contradiction between a declared bound and the words of the description.
pub fn contradictions(xml: &str) -> Vec<String> {
    let mut found = Vec::new();
    for (name, d, min, max) in scalar_variables(xml) {
        let (lower, upper) = strict_bounds_in_words(&d);
        for a in lower {
            if min.is_some_and(|m| m <= a) {
                found.push(format!("{name}: min=\"{}\" but the description says > {a}: \"{d}\"", min.unwrap()));
            }
        }
        for b in upper {
            if max.is_some_and(|m| m >= b) {
                found.push(format!("{name}: max=\"{}\" but the description says < {b}: \"{d}\"", max.unwrap()));
            }
        }
    }
    found
}

#[test]
fn the_checker_finds_a_contradiction() {
    // The form the declarations had before issue 15: caught, with its name.
    let bad = r#"<ScalarVariable name="m" valueReference="1" description="mass (must be &gt; 0)"><Real min="0.0" start="1.0"/></ScalarVariable>
<ScalarVariable name="a" valueReference="2" description="must lie in (0, pi/2) rad"><Real min="0.1" max="1.5707963267948966"/></ScalarVariable>
<ScalarVariable name="ok" valueReference="3" description="must be &gt;= 0; or &gt; 0 when on"><Real start="1.0"/></ScalarVariable>"#;
    let found = contradictions(bad);
    assert_eq!(found.len(), 2, "{found:#?}");
    assert!(found[0].starts_with("m: min=\"0\"") && found[1].starts_with("a: max="), "{found:#?}");
    assert!(contradictions(&bad.replace(r#"min="0.0" "#, "")).len() == 1);
}

#[test]
fn every_fmus_bounds_agree_with_their_words() {
    for fmu in ipc_package::FMUS {
        let name = fmu.info.model_name;
        let xml = model_description(fmu.info);
        let found = contradictions(&xml);
        assert!(found.is_empty(), "{name}:\n{}", found.join("\n"));
        // The check has something to check: the open bounds are stated in words.
        let stated = scalar_variables(&xml).iter().filter(|v| v.1.contains("must be > 0")).count();
        assert!(stated >= 5, "{name}: only {stated} descriptions state > 0");
    }
}
