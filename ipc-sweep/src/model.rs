//! What an FMU declares, read from the `modelDescription.xml` inside the `.fmu` the sweep will
//! run: the variable names, causality, type, start value, bounds and enumeration items. The sweep
//! checks a SPEC against this before any run starts.
//!
//! The reader is a small scanner for the flat FMI 2.0 layout (`<ScalarVariable ...>` followed by
//! one type element, `<SimpleType>` with `<Enumeration><Item .../>`); it does not need a general
//! XML parser.

use std::io::Read;
use std::path::Path;

#[derive(Clone, Debug, PartialEq)]
pub enum Kind {
    Real,
    Integer,
    Boolean,
    String,
    /// Enumeration with its items (name, value).
    Enumeration(Vec<(String, i32)>),
}

impl Kind {
    pub fn word(&self) -> &'static str {
        match self {
            Kind::Real => "Real",
            Kind::Integer => "Integer",
            Kind::Boolean => "Boolean",
            Kind::String => "String",
            Kind::Enumeration(_) => "Enumeration",
        }
    }
}

#[derive(Clone, Debug)]
pub struct Var {
    pub name: String,
    pub causality: String,
    pub kind: Kind,
    pub start: Option<String>,
    pub min: Option<f64>,
    pub max: Option<f64>,
    pub unit: Option<String>,
    pub description: String,
}

impl Var {
    /// Start value as a number (enumeration and integer values included).
    pub fn start_number(&self) -> Option<f64> {
        let s = self.start.as_deref()?;
        match s {
            "true" => Some(1.0),
            "false" => Some(0.0),
            _ => s.parse().ok(),
        }
    }
}

#[derive(Clone, Debug)]
pub struct Model {
    pub name: String,
    pub vars: Vec<Var>,
}

impl Model {
    pub fn var(&self, name: &str) -> Option<&Var> {
        self.vars.iter().find(|v| v.name == name)
    }

    /// Names of the variables with causality "parameter".
    pub fn parameter_names(&self) -> Vec<&str> {
        self.vars.iter().filter(|v| v.causality == "parameter").map(|v| v.name.as_str()).collect()
    }
}

/// Read `modelDescription.xml` from the archive `fmu`.
pub fn read_fmu(fmu: &Path) -> Result<Model, String> {
    let file = std::fs::File::open(fmu).map_err(|e| format!("cannot open {}: {e}", fmu.display()))?;
    let mut archive =
        zip::ZipArchive::new(file).map_err(|e| format!("{} is not an FMU archive: {e}", fmu.display()))?;
    let mut entry = archive
        .by_name("modelDescription.xml")
        .map_err(|e| format!("{} has no modelDescription.xml: {e}", fmu.display()))?;
    let mut xml = String::new();
    entry.read_to_string(&mut xml).map_err(|e| format!("{}: modelDescription.xml: {e}", fmu.display()))?;
    parse(&xml).map_err(|e| format!("{}: modelDescription.xml: {e}", fmu.display()))
}

/// One start or empty tag: its name, attributes, and whether it closes itself.
struct Tag {
    name: String,
    attrs: Vec<(String, String)>,
    closing: bool,
    self_closing: bool,
}

impl Tag {
    fn attr(&self, key: &str) -> Option<&str> {
        self.attrs.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }
}

fn decode(s: &str) -> String {
    if !s.contains('&') {
        return s.to_string();
    }
    let mut out = String::new();
    let mut rest = s;
    while let Some(i) = rest.find('&') {
        out.push_str(&rest[..i]);
        rest = &rest[i..];
        let end = rest.find(';').unwrap_or(rest.len() - 1);
        let entity = &rest[1..end];
        let c = match entity {
            "lt" => Some('<'),
            "gt" => Some('>'),
            "amp" => Some('&'),
            "quot" => Some('"'),
            "apos" => Some('\''),
            e if e.starts_with("#x") => u32::from_str_radix(&e[2..], 16).ok().and_then(char::from_u32),
            e if e.starts_with('#') => e[1..].parse().ok().and_then(char::from_u32),
            _ => None,
        };
        match c {
            Some(c) => {
                out.push(c);
                rest = &rest[end + 1..];
            }
            None => {
                out.push('&');
                rest = &rest[1..];
            }
        }
    }
    out.push_str(rest);
    out
}

/// All tags of the document in order (comments, declarations and text skipped).
fn tags(xml: &str) -> Result<Vec<Tag>, String> {
    let mut out = Vec::new();
    let b = xml.as_bytes();
    let mut i = 0;
    while let Some(off) = xml[i..].find('<') {
        i += off;
        if xml[i..].starts_with("<!--") {
            i += xml[i..].find("-->").ok_or("unterminated comment")? + 3;
            continue;
        }
        if xml[i..].starts_with("<?") || xml[i..].starts_with("<!") {
            i += xml[i..].find('>').ok_or("unterminated declaration")? + 1;
            continue;
        }
        i += 1;
        let closing = b.get(i) == Some(&b'/');
        if closing {
            i += 1;
        }
        let start = i;
        while i < b.len() && !b[i].is_ascii_whitespace() && b[i] != b'>' && b[i] != b'/' {
            i += 1;
        }
        let name = xml[start..i].to_string();
        let mut attrs = Vec::new();
        let mut self_closing = false;
        loop {
            while i < b.len() && b[i].is_ascii_whitespace() {
                i += 1;
            }
            match b.get(i) {
                None => return Err(format!("unterminated tag <{name}")),
                Some(b'>') => {
                    i += 1;
                    break;
                }
                Some(b'/') => {
                    self_closing = true;
                    i += 1;
                }
                Some(_) => {
                    let k0 = i;
                    while i < b.len() && b[i] != b'=' && !b[i].is_ascii_whitespace() {
                        i += 1;
                    }
                    let key = xml[k0..i].to_string();
                    while i < b.len() && (b[i].is_ascii_whitespace() || b[i] == b'=') {
                        i += 1;
                    }
                    let quote = *b.get(i).ok_or_else(|| format!("attribute {key} of <{name}> has no value"))?;
                    if quote != b'"' && quote != b'\'' {
                        return Err(format!("attribute {key} of <{name}> is not quoted"));
                    }
                    i += 1;
                    let v0 = i;
                    while i < b.len() && b[i] != quote {
                        i += 1;
                    }
                    if i >= b.len() {
                        return Err(format!("unterminated attribute {key} of <{name}>"));
                    }
                    attrs.push((key, decode(&xml[v0..i])));
                    i += 1;
                }
            }
        }
        out.push(Tag { name, attrs, closing, self_closing });
    }
    Ok(out)
}

pub fn parse(xml: &str) -> Result<Model, String> {
    let tags = tags(xml)?;
    let mut model_name = String::new();
    let mut enums: Vec<(String, Vec<(String, i32)>)> = Vec::new();
    let mut vars = Vec::new();
    let mut k = 0;
    while k < tags.len() {
        let t = &tags[k];
        if t.closing {
            k += 1;
            continue;
        }
        match t.name.as_str() {
            "fmiModelDescription" => model_name = t.attr("modelName").unwrap_or("").to_string(),
            "SimpleType" => {
                let type_name = t.attr("name").unwrap_or("").to_string();
                let mut items = Vec::new();
                k += 1;
                while k < tags.len() && !(tags[k].closing && tags[k].name == "SimpleType") {
                    let it = &tags[k];
                    if !it.closing && it.name == "Item" {
                        let name = it.attr("name").unwrap_or("").to_string();
                        let value = it
                            .attr("value")
                            .and_then(|v| v.parse().ok())
                            .ok_or_else(|| format!("item {name} of {type_name} has no integer value"))?;
                        items.push((name, value));
                    }
                    k += 1;
                }
                enums.push((type_name, items));
            }
            "ScalarVariable" => {
                let name = t.attr("name").ok_or("a ScalarVariable has no name")?.to_string();
                let causality = t.attr("causality").unwrap_or("local").to_string();
                let description = t.attr("description").unwrap_or("").to_string();
                let ty = tags.get(k + 1).filter(|_| !t.self_closing).ok_or_else(|| format!("{name} has no type"))?;
                let kind = match ty.name.as_str() {
                    "Real" => Kind::Real,
                    "Integer" => Kind::Integer,
                    "Boolean" => Kind::Boolean,
                    "String" => Kind::String,
                    "Enumeration" => {
                        let declared = ty.attr("declaredType").unwrap_or("");
                        let items = enums
                            .iter()
                            .find(|(n, _)| n == declared)
                            .map(|(_, items)| items.clone())
                            .ok_or_else(|| format!("{name}: enumeration type {declared} is not declared"))?;
                        Kind::Enumeration(items)
                    }
                    other => return Err(format!("{name}: unexpected type element <{other}>")),
                };
                let num = |key: &str| -> Result<Option<f64>, String> {
                    ty.attr(key)
                        .map(|v| v.parse::<f64>().map_err(|_| format!("{name}: {key}={v} is not a number")))
                        .transpose()
                };
                let (min, max) = (num("min")?, num("max")?);
                vars.push(Var {
                    name,
                    causality,
                    kind,
                    start: ty.attr("start").map(str::to_string),
                    min,
                    max,
                    unit: ty.attr("unit").map(str::to_string),
                    description,
                });
                k += 1;
            }
            _ => {}
        }
        k += 1;
    }
    if vars.is_empty() {
        return Err("no ScalarVariable found".into());
    }
    Ok(Model { name: model_name, vars })
}

#[cfg(test)]
mod tests {
    use super::*;

    const XML: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="M" guid="{x}">
  <TypeDefinitions>
    <SimpleType name="FM" description="d">
      <Enumeration>
        <Item name="none" value="0" description="a"/>
        <Item name="paper" value="1"/>
      </Enumeration>
    </SimpleType>
  </TypeDefinitions>
  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="F" valueReference="0" description="Force &gt; 0 &apos;x&apos;" causality="input"><Real unit="N" start="0.0"/></ScalarVariable>
    <ScalarVariable name="mass" valueReference="1" causality="parameter" variability="fixed"><Real unit="kg" min="0.0" start="2.1"/></ScalarVariable>
    <ScalarVariable name="fm" valueReference="2" causality="parameter"><Enumeration declaredType="FM" start="0"/></ScalarVariable>
    <ScalarVariable name="on" valueReference="3" causality="parameter"><Boolean start="false"/></ScalarVariable>
  </ModelVariables>
</fmiModelDescription>"#;

    #[test]
    fn reads_variables_types_and_items() {
        let m = parse(XML).unwrap();
        assert_eq!(m.name, "M");
        assert_eq!(m.vars.len(), 4);
        let f = m.var("F").unwrap();
        assert_eq!(f.causality, "input");
        assert_eq!(f.description, "Force > 0 'x'");
        let mass = m.var("mass").unwrap();
        assert_eq!((mass.kind.clone(), mass.min, mass.start_number()), (Kind::Real, Some(0.0), Some(2.1)));
        assert_eq!(mass.unit.as_deref(), Some("kg"));
        assert_eq!(m.var("fm").unwrap().kind, Kind::Enumeration(vec![("none".into(), 0), ("paper".into(), 1)]));
        assert_eq!(m.var("on").unwrap().kind, Kind::Boolean);
        assert_eq!(m.parameter_names(), vec!["mass", "fm", "on"]);
    }
}
