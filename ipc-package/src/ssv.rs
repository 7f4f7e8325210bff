//! SSV parameter sets (SSP 1.0 SystemStructureParameterValues): one writer for the closed-loop
//! package's sets (hierarchical names) and for the extended model that `ipc identify` writes
//! (bare plant-FMU names). Each set declares the enumeration types and units it uses.

use crate::ssp::{write_enumeration, write_unit, NS_SSC, NS_SSV};
use crate::PackageError;
use fmi_export::description::escape;
use fmi_export::variables::{EnumType, Kind, ModelInfo, Unit};
use std::fmt::Write as _;

/// A parameter's value, typed as the FMU declares the variable.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value<'a> {
    Real { value: f64, unit: Option<&'a str> },
    Integer(i32),
    Boolean(bool),
    /// An enumeration item, with the enumeration type it belongs to. Written as its integer
    /// value (see [`write_parameter`]).
    Enumeration { item: &'a str, value: i32, type_name: &'a str },
}

/// One `<ssv:Parameter>`.
#[derive(Clone, Debug, PartialEq)]
pub struct Parameter<'a> {
    pub name: String,
    pub value: Value<'a>,
}

/// A parameter set with the enumerations and units its parameters use.
pub struct Set<'a> {
    pub name: String,
    pub description: Option<String>,
    pub generation_tool: String,
    parameters: Vec<Parameter<'a>>,
    enumerations: Vec<&'a EnumType>,
    units: Vec<&'a Unit>,
}

/// A Real value as an xs:double that reads back to the same bits.
pub fn real_text(v: f64) -> Option<String> {
    v.is_finite().then(|| format!("{v:?}"))
}

impl<'a> Set<'a> {
    pub fn new(name: &str, generation_tool: String) -> Set<'a> {
        Set { name: name.into(), description: None, generation_tool, parameters: vec![], enumerations: vec![], units: vec![] }
    }

    /// Add `p`; the enumeration type or unit it uses is taken from `info` (the FMU declaring it).
    pub fn push(&mut self, p: Parameter<'a>, info: &'a ModelInfo) {
        match p.value {
            Value::Enumeration { type_name, .. } => {
                if let Some(e) = info.enumerations.iter().find(|e| e.name == type_name) {
                    if !self.enumerations.iter().any(|x| x.name == e.name) {
                        self.enumerations.push(e);
                    }
                }
            }
            Value::Real { unit: Some(u), .. } => {
                if let Some(unit) = info.units.iter().find(|x| x.name == u) {
                    if !self.units.iter().any(|x| x.name == unit.name) {
                        self.units.push(unit);
                    }
                }
            }
            _ => {}
        }
        self.parameters.push(p);
    }

    /// The .ssv document. Real values must be finite (the constructors check it).
    pub fn render(&self) -> String {
        let mut w = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
        let description =
            self.description.as_ref().map(|d| format!(r#" description="{}""#, escape(d))).unwrap_or_default();
        let _ = writeln!(
            w,
            r#"<ssv:ParameterSet xmlns:ssv="{NS_SSV}" xmlns:ssc="{NS_SSC}" version="1.0" name="{}"{description} generationTool="{}">"#,
            escape(&self.name),
            escape(&self.generation_tool),
        );
        w.push_str("  <ssv:Parameters>\n");
        for p in &self.parameters {
            write_parameter(&mut w, p, "    ");
        }
        w.push_str("  </ssv:Parameters>\n");
        if !self.enumerations.is_empty() {
            w.push_str("  <ssv:Enumerations>\n");
            for e in &self.enumerations {
                write_enumeration(&mut w, e, "    ");
            }
            w.push_str("  </ssv:Enumerations>\n");
        }
        if !self.units.is_empty() {
            w.push_str("  <ssv:Units>\n");
            for u in &self.units {
                write_unit(&mut w, u, "    ");
            }
            w.push_str("  </ssv:Units>\n");
        }
        w.push_str("</ssv:ParameterSet>\n");
        w
    }
}

/// `<ssv:Parameter name=...>` at `indent` (also for the parameter values inline in an SSD).
///
/// An enumeration value is written as `ssv:Integer` with the item's value, the item named in the
/// parameter's description (`enumeration Algorithm, item SMC`). SSP 1.0's `ssv:Enumeration` holds
/// the item name, which fmpy 0.3.32 (`fmpy.ssp.simulation.set_value`) passes through `int()` and
/// fails on; an Integer it sets with fmi2SetInteger, which is how FMI 2.0 sets an enumeration.
pub fn write_parameter(w: &mut String, p: &Parameter, indent: &str) {
    let body = match p.value {
        Value::Real { value, unit } => {
            let unit = unit.map(|u| format!(r#" unit="{}""#, escape(u))).unwrap_or_default();
            format!(r#"<ssv:Real value="{}"{unit}/>"#, real_text(value).unwrap_or_else(|| "NaN".into()))
        }
        Value::Integer(i) => format!(r#"<ssv:Integer value="{i}"/>"#),
        Value::Boolean(b) => format!(r#"<ssv:Boolean value="{b}"/>"#),
        Value::Enumeration { value, .. } => format!(r#"<ssv:Integer value="{value}"/>"#),
    };
    let description = match p.value {
        Value::Enumeration { item, type_name, .. } => {
            format!(r#" description="enumeration {}, item {}""#, escape(type_name), escape(item))
        }
        _ => String::new(),
    };
    let _ = writeln!(w, r#"{indent}<ssv:Parameter name="{}"{description}>{body}</ssv:Parameter>"#, escape(&p.name));
}

/// A parameter set of one FMU with bare variable names, each value typed by the FMU's
/// declaration: a Real, an Integer, a Boolean (0 or 1) or an enumeration item (by its value).
/// Refuses a name the FMU does not declare, a non-finite Real and a value that is no item.
pub fn fmu_parameter_set(
    info: &'static ModelInfo,
    name: &str,
    generation_tool: String,
    values: &[(String, f64)],
) -> Result<String, PackageError> {
    let mut set = Set::new(name, generation_tool);
    let bad = |m: String| PackageError::Ssp(format!("parameter set {name}: {m}"));
    for (var_name, v) in values {
        let var = info
            .variables
            .iter()
            .find(|x| x.name == var_name)
            .ok_or_else(|| bad(format!("{} has no variable '{var_name}'", info.model_identifier)))?;
        let value = match var.kind {
            Kind::Real => {
                real_text(*v).ok_or_else(|| bad(format!("{var_name} = {v} is not a finite number")))?;
                Value::Real { value: *v, unit: var.unit }
            }
            Kind::Integer => Value::Integer(*v as i32),
            Kind::Boolean => Value::Boolean(*v != 0.0),
            Kind::Enumeration(t) => {
                let e = info.enumerations.iter().find(|e| e.name == t).ok_or_else(|| bad(format!("no enumeration {t}")))?;
                let item = e
                    .items
                    .iter()
                    .find(|it| it.value as f64 == *v)
                    .ok_or_else(|| bad(format!("{var_name} = {v} is not an item of {t}")))?;
                Value::Enumeration { item: item.name, value: item.value, type_name: t }
            }
            Kind::String => return Err(bad(format!("{var_name} is a String"))),
        };
        set.push(Parameter { name: var_name.clone(), value }, info);
    }
    Ok(set.render())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_identified_plant_set_is_typed_by_the_declarations() {
        let values = vec![
            ("pendulum_length".to_string(), 0.153),
            ("cart_fixed".to_string(), 1.0),
            ("friction_model".to_string(), 1.0),
        ];
        let text = fmu_parameter_set(&ipc_plant_model::INFO, "identified", "test".into(), &values).unwrap();
        assert!(text.contains(r#"<ssv:Parameter name="pendulum_length"><ssv:Real value="0.153" unit="m"/>"#), "{text}");
        assert!(text.contains(r#"<ssv:Parameter name="cart_fixed"><ssv:Boolean value="true"/>"#), "{text}");
        assert!(
            text.contains(r#"<ssv:Parameter name="friction_model" description="enumeration FrictionModel, item paper"><ssv:Integer value="1"/>"#),
            "{text}"
        );
        assert!(text.contains(r#"<ssc:Enumeration name="FrictionModel""#) && text.contains(r#"<ssc:Unit name="m">"#), "{text}");
        let e = fmu_parameter_set(&ipc_plant_model::INFO, "x", "t".into(), &[("pendulum_lenght".into(), 1.0)]).unwrap_err();
        assert!(e.to_string().contains("pendulum_lenght"), "{e}");
        let e = fmu_parameter_set(&ipc_plant_model::INFO, "x", "t".into(), &[("friction_model".into(), 7.0)]).unwrap_err();
        assert!(e.to_string().contains("not an item"), "{e}");
    }
}
