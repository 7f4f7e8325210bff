//! `--params FILE`: nominal plant parameters in any of the forms `ipc identify` and `ipc bundle`
//! write: a TOML file (`name = value` lines, at the top or in a `[plant]` table), a JSON object
//! (start_values.json, or result.json's `fmu_parameters`), or an SSP parameter set (.ssv, as
//! parameters.ssv and the closed-loop package's sets write it, names bare or as `plant.NAME`).
//! Names are plant-FMU variable names; values numbers, booleans or enumeration items.

use anyhow::{anyhow, bail, Context, Result};
use ipc_identify::{ModelConfig, CATALOGUE};
use std::path::Path;

/// One value as a file gives it.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Number(f64),
    Boolean(bool),
    /// An enumeration item by name (SSV), or a string in TOML/JSON.
    Item(String),
}

/// What the nominal parameters of a `--params` file are, and the FMU variables it sets that the
/// identification does not model (start states, sensor, numerics), which are ignored.
pub struct Params {
    pub config: ModelConfig,
    /// `cart_fixed` as the file gives it, to compare with the data.
    pub cart_fixed: Option<bool>,
    pub ignored: Vec<String>,
}

/// Read `path` by its extension (.toml, .json, .ssv/.xml).
pub fn read_params(path: &Path) -> Result<Params> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    let values = match ext.as_str() {
        "json" => json_values(&text),
        "ssv" | "xml" => ssv_values(&text),
        "toml" => toml_values(&text),
        _ => Err(anyhow!(
            "unknown format '.{ext}': give a .toml, .json (start_values.json) or .ssv (parameters.ssv) file"
        )),
    }
    .with_context(|| path.display().to_string())?;
    apply(&values).with_context(|| path.display().to_string())
}

fn toml_values(text: &str) -> Result<Vec<(String, Value)>> {
    let table: toml::Table = text.parse()?;
    let mut out = Vec::new();
    for (k, v) in table {
        match v {
            toml::Value::Table(t) if k == "plant" => {
                for (k, v) in t {
                    out.push((k.clone(), toml_value(&k, v)?));
                }
            }
            toml::Value::Table(_) => {
                bail!("table [{k}]: only a [plant] table is read (the plant FMU's parameters), or names at the top")
            }
            v => out.push((k.clone(), toml_value(&k, v)?)),
        }
    }
    Ok(out)
}

fn toml_value(name: &str, v: toml::Value) -> Result<Value> {
    Ok(match v {
        toml::Value::Float(x) => Value::Number(x),
        toml::Value::Integer(i) => Value::Number(i as f64),
        toml::Value::Boolean(b) => Value::Boolean(b),
        toml::Value::String(s) => Value::Item(s),
        other => bail!("{name}: {other:?} is not a number, a boolean or an enumeration item"),
    })
}

fn json_values(text: &str) -> Result<Vec<(String, Value)>> {
    let v: serde_json::Value = serde_json::from_str(text)?;
    // result.json holds the start values under "fmu_parameters".
    let object = v.get("fmu_parameters").unwrap_or(&v);
    let Some(object) = object.as_object() else {
        bail!("expected a JSON object of name: value (as start_values.json)")
    };
    object
        .iter()
        .map(|(k, v)| {
            let value = match v {
                serde_json::Value::Number(n) => Value::Number(n.as_f64().unwrap_or(f64::NAN)),
                serde_json::Value::Bool(b) => Value::Boolean(*b),
                serde_json::Value::String(s) => Value::Item(s.clone()),
                other => bail!("{k}: {other} is not a number, a boolean or an enumeration item"),
            };
            Ok((k.clone(), value))
        })
        .collect()
}

/// The `ssv:Parameter` elements of an SSV document: name and the value of its one typed child
/// (`ssv:Real`, `ssv:Integer`, `ssv:Boolean`, `ssv:Enumeration`), read with the workspace's XML
/// reader (`ipc_package::xml`). Other elements (units, enumerations) are skipped.
fn ssv_values(text: &str) -> Result<Vec<(String, Value)>> {
    let root = ipc_package::xml::parse(text).map_err(|e| anyhow!("not a well-formed SSV file: {e}"))?;
    if root.descendants_named("ParameterSet").is_empty() {
        bail!("not an SSV parameter set (no ssv:ParameterSet element)");
    }
    let mut out = Vec::new();
    for parameter in root.descendants_named("Parameter") {
        let name = parameter.attr("name").ok_or_else(|| anyhow!("an ssv:Parameter without a name"))?.to_string();
        let typed = parameter
            .children
            .iter()
            .find(|c| matches!(c.name.as_str(), "Real" | "Integer" | "Boolean" | "Enumeration"))
            .ok_or_else(|| {
                anyhow!("{name}: ssv:Parameter without a value (ssv:Real, ssv:Integer, ssv:Boolean or ssv:Enumeration)")
            })?;
        let kind = typed.name.as_str();
        let raw = typed.attr("value").ok_or_else(|| anyhow!("{name}: ssv:{kind} without a value"))?;
        let value = match kind {
            "Real" | "Integer" => {
                Value::Number(raw.trim().parse().map_err(|_| anyhow!("{name}: '{raw}' is not a number"))?)
            }
            "Boolean" => match raw.trim() {
                "true" | "1" => Value::Boolean(true),
                "false" | "0" => Value::Boolean(false),
                _ => bail!("{name}: '{raw}' is not a boolean"),
            },
            _ => Value::Item(raw.to_string()),
        };
        out.push((name, value));
    }
    Ok(out)
}

/// The names a `--params` file may set that the identification models.
fn known_names() -> Vec<&'static str> {
    ipc_identify::model::parameter_names().chain(["cart_fixed", "friction_model"]).collect()
}

/// The closest known name (edit distance) of a parameter or an effect, if it is close enough
/// to be a typo.
pub fn did_you_mean(name: &str) -> Option<&'static str> {
    known_names()
        .into_iter()
        .chain(CATALOGUE.iter().map(|e| e.name))
        .map(|k| (strsim::levenshtein(name, k), k))
        .filter(|(d, k)| *d <= (k.len() / 3).max(2))
        .min_by_key(|(d, _)| *d)
        .map(|(_, k)| k)
}

fn apply(values: &[(String, Value)]) -> Result<Params> {
    let mut params = Params { config: ModelConfig::nominal(), cart_fixed: None, ignored: Vec::new() };
    let fmu = &ipc_plant_fmu::INFO;
    for (full, value) in values {
        let name = full.strip_prefix("plant.").unwrap_or(full);
        let unit = ipc_identify::report::unit_of(name);
        let number = |what: &str| -> Result<f64> {
            match value {
                Value::Number(x) if x.is_finite() => Ok(*x),
                other => bail!("{name} must be {what}, got {other:?}"),
            }
        };
        match name {
            "cart_fixed" => match value {
                Value::Boolean(b) => params.cart_fixed = Some(*b),
                Value::Number(x) if *x == 0.0 || *x == 1.0 => params.cart_fixed = Some(*x == 1.0),
                other => bail!("cart_fixed must be a boolean (true or false), got {other:?}"),
            },
            "friction_model" => {
                let items = fmu.enumerations.iter().find(|e| e.name == "FrictionModel").map_or(&[][..], |e| e.items);
                let item = match value {
                    Value::Item(s) => items.iter().find(|i| i.name == s.as_str()),
                    Value::Number(x) => items.iter().find(|i| i.value as f64 == *x),
                    Value::Boolean(_) => None,
                };
                let Some(item) = item else {
                    let names: Vec<String> = items.iter().map(|i| format!("{} ({})", i.name, i.value)).collect();
                    bail!("friction_model must be one of {}, got {value:?}", names.join(", "));
                };
                params.config.plant.rail_friction.position_dependent = item.value == 1;
            }
            _ if params.config.get(name).is_some() => {
                let x = number(&format!("a number [{unit}]"))?;
                // The table's range, so that the error names the parameter, not "cannot be simulated".
                if let Some(row) = ipc_physics::parameters::parameter(name) {
                    row.check(x).map_err(|e| anyhow!("{e}"))?;
                }
                params.config.set(name, x).map_err(|e| anyhow!("{e}"))?;
            }
            _ if fmu.variables.iter().any(|v| v.name == name) => params.ignored.push(name.to_string()),
            _ => {
                if let Some(e) = CATALOGUE.iter().find(|e| e.name == name) {
                    let names: Vec<&str> = e.params.iter().map(|p| p.name).collect();
                    bail!("'{name}' is an effect, not a parameter: set its parameters ({})", names.join(", "));
                }
                let hint = match did_you_mean(name) {
                    Some(k) if params.config.get(k).is_none() && !known_names().contains(&k) => {
                        let e = CATALOGUE.iter().find(|e| e.name == k).unwrap();
                        let names: Vec<&str> = e.params.iter().map(|p| p.name).collect();
                        format!("; did you mean the effect '{k}'? (its parameters: {})", names.join(", "))
                    }
                    Some(k) => format!("; did you mean '{k}'?"),
                    None => String::new(),
                };
                bail!("unknown plant parameter '{full}'{hint} (known: {})", known_names().join(", "));
            }
        }
    }
    Ok(params)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(name: &str, text: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("ipc-params-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn every_written_form_reads_to_the_same_model() {
        let toml =
            write("a.toml", "cart_mass = 0.25\npendulum_length = 0.26\ncart_fixed = false\nfriction_model = 1\n");
        let plant = write("b.toml", "[plant]\ncart_mass = 0.25\npendulum_length = 0.26\nfriction_model = \"paper\"\n");
        let json = write(
            "start_values.json",
            r#"{"cart_mass": 0.25, "pendulum_length": 0.26, "friction_model": 1, "cart_fixed": false}"#,
        );
        let result = write(
            "result.json",
            r#"{"cause": "x", "fmu_parameters": {"cart_mass": 0.25, "pendulum_length": 0.26, "friction_model": 1}}"#,
        );
        let values = vec![
            ("cart_mass".to_string(), 0.25),
            ("pendulum_length".into(), 0.26),
            ("friction_model".into(), 1.0),
            ("cart_fixed".into(), 1.0),
        ];
        let ssv =
            ipc_package::ssv::fmu_parameter_set(&ipc_plant_fmu::INFO, "identified", "test".into(), &values).unwrap();
        let ssv = write("parameters.ssv", &ssv);
        let mut expected = ModelConfig::nominal();
        expected.set("cart_mass", 0.25).unwrap();
        expected.set("pendulum_length", 0.26).unwrap();
        expected.plant.rail_friction.position_dependent = true;
        for p in [toml, plant, json, result, ssv.clone()] {
            let got = read_params(&p).unwrap_or_else(|e| panic!("{}: {e:#}", p.display()));
            assert_eq!(got.config, expected, "{}", p.display());
            assert!(got.ignored.is_empty());
        }
        assert_eq!(read_params(&ssv).unwrap().cart_fixed, Some(true));
    }

    #[test]
    fn wrong_names_and_values_are_named() {
        let err = |text: &str| format!("{:#}", read_params(&write("e.toml", text)).err().unwrap());
        let e = err("pendulum_lenght = 0.3\n");
        assert!(e.contains("did you mean 'pendulum_length'"), "{e}");
        let e = err("cart_position_friction = 3\n");
        assert!(e.contains("is an effect") && e.contains("friction_F0, friction_a, friction_b"), "{e}");
        let e = err("cart_position_frcition = 3\n");
        assert!(e.contains("did you mean the effect 'cart_position_friction'") && e.contains("friction_F0"), "{e}");
        let e = err("cart_mass = true\n");
        assert!(e.contains("cart_mass must be a number [kg]"), "{e}");
        let e = err("cart_mass = -2\n");
        assert!(e.contains("cart_mass: must be a finite value > 0 kg, got -2"), "{e}");
        let e = err("[plant]\npivot_damping = -0.5\n");
        assert!(e.contains("pivot_damping") && e.contains("got -0.5"), "{e}");
        let e = err("friction_model = \"stribeck\"\n");
        assert!(e.contains("none (0), paper (1)"), "{e}");
        let e = err("[controller]\nk = 1\n");
        assert!(e.contains("only a [plant] table"), "{e}");
        let e = format!("{:#}", read_params(&write("e.yaml", "a: 1")).err().unwrap());
        assert!(e.contains(".toml") && e.contains(".ssv"), "{e}");
        // FMU variables the identification does not model are ignored, by name.
        let mut p = read_params(&write("x.toml", "x0 = 0.1\nintegrator_tolerance = 1e-8\ncart_mass = 1.0\n")).unwrap();
        p.ignored.sort();
        assert_eq!(p.ignored, ["integrator_tolerance", "x0"]);
    }
}
