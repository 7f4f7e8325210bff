//! What an FMU declares, read from the `modelDescription.xml` inside the `.fmu`: the model name
//! and GUID, and per variable its name, causality, type, start value, bounds, unit and
//! enumeration items. The sweep checks a SPEC against it, the SSP writer the GUID.
//!
//! rust-fmi's schema (`fmi-schema` 0.8) reads the same file, but its FMI 2.0 `ScalarVariable`
//! keeps no `min`, `max` or `unit` and its `Enumeration` no items and no start value, which the
//! sweep needs; so this reads the document through [`crate::xml`].

use crate::xml::{self, Element, XmlError};
use std::io::Read;
use std::path::{Path, PathBuf};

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
    pub guid: String,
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

/// Why a model description could not be read from an FMU archive.
#[derive(Debug, thiserror::Error)]
pub enum FmuError {
    #[error("cannot open {}: {source}", path.display())]
    Open { path: PathBuf, source: std::io::Error },
    #[error("{} is not an FMU archive: {source}", path.display())]
    NotArchive { path: PathBuf, source: zip::result::ZipError },
    #[error("{} has no modelDescription.xml: {source}", path.display())]
    NoDescription { path: PathBuf, source: zip::result::ZipError },
    #[error("{}: modelDescription.xml: {source}", path.display())]
    Unreadable { path: PathBuf, source: std::io::Error },
    #[error("{}: modelDescription.xml: {source}", path.display())]
    Invalid { path: PathBuf, source: DescriptionError },
}

/// What is wrong inside a model description.
#[derive(Debug, thiserror::Error)]
pub enum DescriptionError {
    #[error(transparent)]
    Xml(#[from] XmlError),
    #[error("the root element is <{0}>, not <fmiModelDescription>")]
    NotModelDescription(String),
    #[error("item {item} of {type_name} has no integer value")]
    ItemValue { item: String, type_name: String },
    #[error("a ScalarVariable has no name")]
    Unnamed,
    #[error("{0} has no type")]
    NoType(String),
    #[error("{variable}: enumeration type {declared} is not declared")]
    UndeclaredType { variable: String, declared: String },
    #[error("{variable}: unexpected type element <{element}>")]
    UnexpectedType { variable: String, element: String },
    #[error("{variable}: {key}={value} is not a number")]
    NotANumber { variable: String, key: &'static str, value: String },
    #[error("no ScalarVariable found")]
    NoVariables,
}

/// The text of `modelDescription.xml` in the archive `fmu`.
pub fn description_text(fmu: &Path) -> Result<String, FmuError> {
    let path = || fmu.to_path_buf();
    let file = std::fs::File::open(fmu).map_err(|source| FmuError::Open { path: path(), source })?;
    let mut archive = zip::ZipArchive::new(file).map_err(|source| FmuError::NotArchive { path: path(), source })?;
    let mut entry =
        archive.by_name("modelDescription.xml").map_err(|source| FmuError::NoDescription { path: path(), source })?;
    let mut text = String::new();
    entry.read_to_string(&mut text).map_err(|source| FmuError::Unreadable { path: path(), source })?;
    Ok(text)
}

/// Read the model description of the archive `fmu`.
pub fn read_fmu(fmu: &Path) -> Result<Model, FmuError> {
    parse(&description_text(fmu)?).map_err(|source| FmuError::Invalid { path: fmu.to_path_buf(), source })
}

/// Read a model description from its text.
pub fn parse(text: &str) -> Result<Model, DescriptionError> {
    let root = xml::parse(text)?;
    if root.name != "fmiModelDescription" {
        return Err(DescriptionError::NotModelDescription(root.name));
    }
    let mut enums: Vec<(&str, Vec<(String, i32)>)> = Vec::new();
    for simple in root.child("TypeDefinitions").iter().flat_map(|t| t.children_named("SimpleType")) {
        let type_name = simple.attr("name").unwrap_or("");
        let mut items = Vec::new();
        for item in simple.child("Enumeration").iter().flat_map(|e| e.children_named("Item")) {
            let name = item.attr("name").unwrap_or("").to_string();
            let value = item
                .attr("value")
                .and_then(|v| v.parse().ok())
                .ok_or_else(|| DescriptionError::ItemValue { item: name.clone(), type_name: type_name.to_string() })?;
            items.push((name, value));
        }
        enums.push((type_name, items));
    }
    let mut vars = Vec::new();
    for sv in root.child("ModelVariables").iter().flat_map(|m| m.children_named("ScalarVariable")) {
        vars.push(variable(sv, &enums)?);
    }
    if vars.is_empty() {
        return Err(DescriptionError::NoVariables);
    }
    Ok(Model {
        name: root.attr("modelName").unwrap_or("").to_string(),
        guid: root.attr("guid").unwrap_or("").to_string(),
        vars,
    })
}

fn variable(sv: &Element, enums: &[(&str, Vec<(String, i32)>)]) -> Result<Var, DescriptionError> {
    let name = sv.attr("name").ok_or(DescriptionError::Unnamed)?.to_string();
    // The type element is the first child; Annotations may follow it.
    let ty = sv.children.first().ok_or_else(|| DescriptionError::NoType(name.clone()))?;
    let kind = match ty.name.as_str() {
        "Real" => Kind::Real,
        "Integer" => Kind::Integer,
        "Boolean" => Kind::Boolean,
        "String" => Kind::String,
        "Enumeration" => {
            let declared = ty.attr("declaredType").unwrap_or("");
            let items =
                enums.iter().find(|(n, _)| *n == declared).map(|(_, items)| items.clone()).ok_or_else(|| {
                    DescriptionError::UndeclaredType { variable: name.clone(), declared: declared.to_string() }
                })?;
            Kind::Enumeration(items)
        }
        other => return Err(DescriptionError::UnexpectedType { variable: name, element: other.to_string() }),
    };
    let number = |key: &'static str| -> Result<Option<f64>, DescriptionError> {
        ty.attr(key)
            .map(|v| {
                v.parse::<f64>().map_err(|_| DescriptionError::NotANumber {
                    variable: name.clone(),
                    key,
                    value: v.to_string(),
                })
            })
            .transpose()
    };
    let (min, max) = (number("min")?, number("max")?);
    Ok(Var {
        causality: sv.attr("causality").unwrap_or("local").to_string(),
        description: sv.attr("description").unwrap_or("").to_string(),
        kind,
        start: ty.attr("start").map(str::to_string),
        min,
        max,
        unit: ty.attr("unit").map(str::to_string),
        name,
    })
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
        assert_eq!((m.name.as_str(), m.guid.as_str()), ("M", "{x}"));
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

    #[test]
    fn names_what_is_wrong() {
        let undeclared = XML.replace(r#"declaredType="FM""#, r#"declaredType="G""#);
        let e = parse(&undeclared).unwrap_err();
        assert!(
            matches!(&e, DescriptionError::UndeclaredType { variable, declared } if variable == "fm" && declared == "G")
        );
        let bad_min = XML.replace(r#"min="0.0""#, r#"min="low""#);
        assert_eq!(parse(&bad_min).unwrap_err().to_string(), "mass: min=low is not a number");
        assert!(matches!(parse("<ssd/>"), Err(DescriptionError::NotModelDescription(n)) if n == "ssd"));
    }

    #[test]
    fn the_generated_descriptions_read_back() {
        for fmu in crate::FMUS {
            let m = parse(&fmi_export::description::model_description(fmu.info)).unwrap();
            assert_eq!(m.guid, fmi_export::description::guid(fmu.info));
            assert_eq!(m.vars.len(), fmu.info.variables.len());
        }
    }
}
