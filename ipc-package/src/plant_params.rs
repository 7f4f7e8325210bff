//! A plant-parameter file (`ipc identify --params FILE`) read into the identification's nominal
//! model: nominal plant parameters in any of the forms `ipc identify` and `ipc bundle` write. A
//! TOML file (`name = value` lines, at the top or in a `[plant]` table), a JSON object
//! (start_values.json, or result.json's `fmu_parameters`), or an SSP parameter set (.ssv, as
//! parameters.ssv and the closed-loop package's sets write it, names bare or as `plant.NAME`).
//! Names are plant-FMU variable names; values numbers, booleans or enumeration items.
//!
//! It lives here, not in `ipc-identify`: the names and enumeration items are the plant FMU's
//! declarations and the SSV files are read with this crate's XML reader, while the
//! identification itself knows nothing of FMI (and this crate already depends on it through
//! `ipc-sim`).

use crate::xml::{self, XmlError};
use ipc_identify::{ModelConfig, UnknownParameter, CATALOGUE};
use ipc_physics::parameters::ParameterError;
use std::path::{Path, PathBuf};

/// One value as a file gives it.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Number(f64),
    Boolean(bool),
    /// An enumeration item by name (SSV), or a string in TOML/JSON.
    Item(String),
}

/// The nominal parameters of a `--params` file, and the FMU variables it sets that the
/// identification does not model (start states, sensor, numerics), which are ignored.
#[derive(Clone, Debug, PartialEq)]
pub struct PlantParams {
    pub config: ModelConfig,
    /// `cart_fixed` as the file gives it, to compare with the data.
    pub cart_fixed: Option<bool>,
    pub ignored: Vec<String>,
}

/// Why a `--params` file cannot be used; every message but [`ParamsError::Read`] starts with the
/// file's path.
#[derive(Debug, thiserror::Error)]
pub enum ParamsError {
    #[error("cannot read {}: {source}", .path.display())]
    Read { path: PathBuf, source: std::io::Error },
    #[error("{}: {problem}", .path.display())]
    Content { path: PathBuf, problem: Problem },
}

impl ParamsError {
    /// What is wrong with the file's content (`None` when it could not be read).
    pub fn problem(&self) -> Option<&Problem> {
        match self {
            ParamsError::Read { .. } => None,
            ParamsError::Content { problem, .. } => Some(problem),
        }
    }
}

/// What is wrong inside a `--params` file.
#[derive(Debug, thiserror::Error)]
pub enum Problem {
    #[error("unknown format '.{0}': give a .toml, .json (start_values.json) or .ssv (parameters.ssv) file")]
    Format(String),
    #[error("{0}")]
    Toml(#[from] toml::de::Error),
    #[error("{0}")]
    Json(#[from] serde_json::Error),
    #[error("table [{0}]: only a [plant] table is read (the plant FMU's parameters), or names at the top")]
    Table(String),
    #[error("expected a JSON object of name: value (as start_values.json)")]
    NotAnObject,
    /// A TOML or JSON value of another type (array, table, null); `found` as the file has it.
    #[error("{name}: {found} is not a number, a boolean or an enumeration item")]
    NotAValue { name: String, found: String },
    #[error("not a well-formed SSV file: {0}")]
    Xml(#[from] XmlError),
    #[error("not an SSV parameter set (no ssv:ParameterSet element)")]
    NotAParameterSet,
    #[error("an ssv:Parameter without a name")]
    SsvNoName,
    #[error("{0}: ssv:Parameter without a value (ssv:Real, ssv:Integer, ssv:Boolean or ssv:Enumeration)")]
    SsvNoTypedValue(String),
    #[error("{name}: ssv:{kind} without a value")]
    SsvNoValue { name: String, kind: String },
    #[error("{name}: '{text}' is not a number")]
    SsvNotANumber { name: String, text: String },
    #[error("{name}: '{text}' is not a boolean")]
    SsvNotABoolean { name: String, text: String },
    #[error("{name} must be a number [{unit}], got {value:?}")]
    NotANumber { name: String, unit: &'static str, value: Value },
    #[error("cart_fixed must be a boolean (true or false), got {0:?}")]
    CartFixed(Value),
    /// `items` as "none (0), paper (1)".
    #[error("friction_model must be one of {items}, got {value:?}")]
    FrictionModel { items: String, value: Value },
    /// Outside the parameter table's range (the error names the parameter and its range).
    #[error(transparent)]
    Range(#[from] ParameterError),
    #[error(transparent)]
    Model(#[from] UnknownParameter),
    #[error("'{name}' is an effect, not a parameter: set its parameters ({})", .parameters.join(", "))]
    Effect { name: String, parameters: Vec<&'static str> },
    /// `name` as the file gives it (perhaps `plant.NAME`).
    #[error("unknown plant parameter '{name}'{} (known: {})", hint(.suggestion), known_names().join(", "))]
    Unknown { name: String, suggestion: Option<Suggestion> },
}

/// What an unknown name is close to.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Suggestion {
    Parameter(&'static str),
    /// An effect of the catalogue, and the parameters to set instead.
    Effect {
        name: &'static str,
        parameters: Vec<&'static str>,
    },
}

fn hint(suggestion: &Option<Suggestion>) -> String {
    match suggestion {
        None => String::new(),
        Some(Suggestion::Parameter(k)) => format!("; did you mean '{k}'?"),
        Some(Suggestion::Effect { name, parameters }) => {
            format!("; did you mean the effect '{name}'? (its parameters: {})", parameters.join(", "))
        }
    }
}

/// Read `path` by its extension (.toml, .json, .ssv/.xml).
pub fn read(path: &Path) -> Result<PlantParams, ParamsError> {
    let text =
        std::fs::read_to_string(path).map_err(|source| ParamsError::Read { path: path.to_path_buf(), source })?;
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    parse(&text, &ext).map_err(|problem| ParamsError::Content { path: path.to_path_buf(), problem })
}

/// Read `text` in the format of the file extension `ext` (lower case, without the dot).
pub fn parse(text: &str, ext: &str) -> Result<PlantParams, Problem> {
    let values = match ext {
        "json" => json_values(text)?,
        "ssv" | "xml" => ssv_values(text)?,
        "toml" => toml_values(text)?,
        _ => return Err(Problem::Format(ext.to_string())),
    };
    apply(&values)
}

fn toml_values(text: &str) -> Result<Vec<(String, Value)>, Problem> {
    let table: toml::Table = text.parse()?;
    let mut out = Vec::new();
    for (k, v) in table {
        match v {
            toml::Value::Table(t) if k == "plant" => {
                for (k, v) in t {
                    out.push((k.clone(), toml_value(&k, v)?));
                }
            }
            toml::Value::Table(_) => return Err(Problem::Table(k)),
            v => out.push((k.clone(), toml_value(&k, v)?)),
        }
    }
    Ok(out)
}

fn toml_value(name: &str, v: toml::Value) -> Result<Value, Problem> {
    Ok(match v {
        toml::Value::Float(x) => Value::Number(x),
        toml::Value::Integer(i) => Value::Number(i as f64),
        toml::Value::Boolean(b) => Value::Boolean(b),
        toml::Value::String(s) => Value::Item(s),
        other => return Err(Problem::NotAValue { name: name.to_string(), found: format!("{other:?}") }),
    })
}

fn json_values(text: &str) -> Result<Vec<(String, Value)>, Problem> {
    let v: serde_json::Value = serde_json::from_str(text)?;
    // result.json holds the start values under "fmu_parameters".
    let object = v.get("fmu_parameters").unwrap_or(&v);
    let object = object.as_object().ok_or(Problem::NotAnObject)?;
    object
        .iter()
        .map(|(k, v)| {
            let value = match v {
                serde_json::Value::Number(n) => Value::Number(n.as_f64().unwrap_or(f64::NAN)),
                serde_json::Value::Bool(b) => Value::Boolean(*b),
                serde_json::Value::String(s) => Value::Item(s.clone()),
                other => return Err(Problem::NotAValue { name: k.clone(), found: other.to_string() }),
            };
            Ok((k.clone(), value))
        })
        .collect()
}

/// The `ssv:Parameter` elements of an SSV document: name and the value of its one typed child
/// (`ssv:Real`, `ssv:Integer`, `ssv:Boolean`, `ssv:Enumeration`), as [`crate::ssv`] writes them.
/// Other elements (units, enumerations) are skipped.
fn ssv_values(text: &str) -> Result<Vec<(String, Value)>, Problem> {
    let root = xml::parse(text)?;
    if root.descendants_named("ParameterSet").is_empty() {
        return Err(Problem::NotAParameterSet);
    }
    let mut out = Vec::new();
    for parameter in root.descendants_named("Parameter") {
        let name = parameter.attr("name").ok_or(Problem::SsvNoName)?.to_string();
        let typed = parameter
            .children
            .iter()
            .find(|c| matches!(c.name.as_str(), "Real" | "Integer" | "Boolean" | "Enumeration"))
            .ok_or_else(|| Problem::SsvNoTypedValue(name.clone()))?;
        let kind = typed.name.as_str();
        let raw = typed.attr("value").ok_or_else(|| Problem::SsvNoValue { name: name.clone(), kind: kind.into() })?;
        let value = match kind {
            "Real" | "Integer" => Value::Number(
                raw.trim().parse().map_err(|_| Problem::SsvNotANumber { name: name.clone(), text: raw.into() })?,
            ),
            "Boolean" => match raw.trim() {
                "true" | "1" => Value::Boolean(true),
                "false" | "0" => Value::Boolean(false),
                _ => return Err(Problem::SsvNotABoolean { name, text: raw.into() }),
            },
            _ => Value::Item(raw.to_string()),
        };
        out.push((name, value));
    }
    Ok(out)
}

/// The names a `--params` file may set that the identification models.
pub fn known_names() -> Vec<&'static str> {
    ipc_identify::model::parameter_names().chain(["cart_fixed", "friction_model"]).collect()
}

/// The closest known name (edit distance) of a parameter or an effect, if it is close enough
/// to be a typo.
pub fn did_you_mean(name: &str) -> Option<Suggestion> {
    let known = known_names();
    let closest = known
        .iter()
        .copied()
        .chain(CATALOGUE.iter().map(|e| e.name))
        .map(|k| (strsim::levenshtein(name, k), k))
        .filter(|(d, k)| *d <= (k.len() / 3).max(2))
        .min_by_key(|(d, _)| *d)
        .map(|(_, k)| k)?;
    Some(match CATALOGUE.iter().find(|e| e.name == closest).filter(|_| !known.contains(&closest)) {
        Some(e) => Suggestion::Effect { name: e.name, parameters: e.params.iter().map(|p| p.name).collect() },
        None => Suggestion::Parameter(closest),
    })
}

fn apply(values: &[(String, Value)]) -> Result<PlantParams, Problem> {
    let mut params = PlantParams { config: ModelConfig::nominal(), cart_fixed: None, ignored: Vec::new() };
    let fmu = &ipc_plant_model::INFO;
    for (full, value) in values {
        let name = full.strip_prefix("plant.").unwrap_or(full);
        match name {
            "cart_fixed" => match value {
                Value::Boolean(b) => params.cart_fixed = Some(*b),
                Value::Number(x) if *x == 0.0 || *x == 1.0 => params.cart_fixed = Some(*x == 1.0),
                other => return Err(Problem::CartFixed(other.clone())),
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
                    return Err(Problem::FrictionModel { items: names.join(", "), value: value.clone() });
                };
                params.config.plant.rail_friction.position_dependent = item.value == 1;
            }
            _ if params.config.get(name).is_some() => {
                let x = match value {
                    Value::Number(x) if x.is_finite() => *x,
                    other => {
                        let unit = ipc_identify::report::unit_of(name);
                        return Err(Problem::NotANumber { name: name.to_string(), unit, value: other.clone() });
                    }
                };
                // The table's range, so that the error names the parameter, not "cannot be simulated".
                if let Some(row) = ipc_physics::parameters::parameter(name) {
                    row.check(x)?;
                }
                params.config.set(name, x)?;
            }
            _ if fmu.variables.iter().any(|v| v.name == name) => params.ignored.push(name.to_string()),
            _ => {
                if let Some(e) = CATALOGUE.iter().find(|e| e.name == name) {
                    let parameters = e.params.iter().map(|p| p.name).collect();
                    return Err(Problem::Effect { name: name.to_string(), parameters });
                }
                return Err(Problem::Unknown { name: full.clone(), suggestion: did_you_mean(name) });
            }
        }
    }
    Ok(params)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(name: &str, text: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("ipc-plant-params-{}", std::process::id()));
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
        let ssv = crate::ssv::fmu_parameter_set(&ipc_plant_model::INFO, "identified", "test".into(), &values).unwrap();
        let ssv = write("parameters.ssv", &ssv);
        let mut expected = ModelConfig::nominal();
        expected.set("cart_mass", 0.25).unwrap();
        expected.set("pendulum_length", 0.26).unwrap();
        expected.plant.rail_friction.position_dependent = true;
        for p in [toml, plant, json, result, ssv.clone()] {
            let got = read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            assert_eq!(got.config, expected, "{}", p.display());
            assert!(got.ignored.is_empty());
        }
        assert_eq!(read(&ssv).unwrap().cart_fixed, Some(true));
        assert_eq!(read(&write("c.toml", "cart_fixed = true\n")).unwrap().cart_fixed, Some(true));
    }

    /// What is wrong, as a variant (the messages are checked where a user reads them).
    fn problem(name: &str, text: &str) -> Problem {
        let path = write(name, text);
        match read(&path).err().unwrap() {
            ParamsError::Content { path: p, problem } => {
                assert_eq!(p, path);
                problem
            }
            other => panic!("{other}"),
        }
    }

    #[test]
    fn wrong_names_and_values_are_typed() {
        let e = problem("e.toml", "pendulum_lenght = 0.3\n");
        assert!(
            matches!(&e, Problem::Unknown { name, suggestion: Some(Suggestion::Parameter("pendulum_length")) } if name == "pendulum_lenght"),
            "{e:?}"
        );
        let e = problem("e.toml", "[plant]\ncart_position_friction = 3\n");
        assert!(
            matches!(&e, Problem::Effect { name, parameters } if name == "cart_position_friction"
                && parameters == &["friction_F0", "friction_a", "friction_b"]),
            "{e:?}"
        );
        match problem("e.toml", "cart_position_frcition = 3\n") {
            Problem::Unknown { suggestion: Some(Suggestion::Effect { name, parameters }), .. } => {
                assert_eq!(name, "cart_position_friction");
                assert!(parameters.contains(&"friction_F0"), "{parameters:?}");
            }
            other => panic!("{other:?}"),
        }
        assert!(matches!(problem("e.toml", "zzz = 1\n"), Problem::Unknown { suggestion: None, .. }));
        let e = problem("e.toml", "cart_mass = true\n");
        assert!(
            matches!(&e, Problem::NotANumber { name, unit: "kg", value: Value::Boolean(true) } if name == "cart_mass")
        );
        let e = problem("e.toml", "cart_mass = -2\n");
        assert!(matches!(&e, Problem::Range(r) if r.parameter == "cart_mass"), "{e:?}");
        let e = problem("e.toml", "[plant]\npivot_damping = -0.5\n");
        assert!(matches!(&e, Problem::Range(r) if r.parameter == "pivot_damping"), "{e:?}");
        let e = problem("e.toml", "friction_model = \"stribeck\"\n");
        assert!(matches!(&e, Problem::FrictionModel { items, .. } if items == "none (0), paper (1)"), "{e:?}");
        assert!(matches!(problem("e.toml", "cart_fixed = 2\n"), Problem::CartFixed(Value::Number(_))));
        assert!(matches!(problem("e.toml", "[controller]\nk = 1\n"), Problem::Table(t) if t == "controller"));
        assert!(matches!(problem("e.toml", "cart_mass = [1]\n"), Problem::NotAValue { .. }));
        assert!(matches!(problem("e.toml", "cart_mass = \n"), Problem::Toml(_)));
        assert!(matches!(problem("e.json", "[1, 2]"), Problem::NotAnObject));
        assert!(matches!(problem("e.json", r#"{"cart_mass": null}"#), Problem::NotAValue { .. }));
        assert!(matches!(problem("e.yaml", "a: 1"), Problem::Format(f) if f == "yaml"));
        assert!(matches!(problem("e.ssv", "<a>"), Problem::Xml(_)));
        assert!(matches!(problem("e.ssv", "<a/>"), Problem::NotAParameterSet));
        let set = |body: &str| format!("<ssv:ParameterSet><ssv:Parameters>{body}</ssv:Parameters></ssv:ParameterSet>");
        let e = problem("e.ssv", &set(r#"<ssv:Parameter name="cart_mass"><ssv:Real value="heavy"/></ssv:Parameter>"#));
        assert!(matches!(&e, Problem::SsvNotANumber { name, text } if name == "cart_mass" && text == "heavy"));
        let e =
            problem("e.ssv", &set(r#"<ssv:Parameter name="cart_fixed"><ssv:Boolean value="yes"/></ssv:Parameter>"#));
        assert!(matches!(&e, Problem::SsvNotABoolean { .. }), "{e:?}");
        let e = problem("e.ssv", &set(r#"<ssv:Parameter name="cart_mass"/>"#));
        assert!(matches!(&e, Problem::SsvNoTypedValue(n) if n == "cart_mass"), "{e:?}");
        let e = problem("e.ssv", &set(r#"<ssv:Parameter name="cart_mass"><ssv:Real/></ssv:Parameter>"#));
        assert!(matches!(&e, Problem::SsvNoValue { kind, .. } if kind == "Real"), "{e:?}");
        let e = read(Path::new("/nonexistent/ipc/P.toml")).err().unwrap();
        assert!(matches!(&e, ParamsError::Read { .. }) && e.problem().is_none());
        // FMU variables the identification does not model are ignored, by name.
        let mut p = read(&write("x.toml", "x0 = 0.1\nintegrator_tolerance = 1e-8\ncart_mass = 1.0\n")).unwrap();
        p.ignored.sort();
        assert_eq!(p.ignored, ["integrator_tolerance", "x0"]);
    }

    #[test]
    fn messages_name_the_file_the_parameter_and_the_fix() {
        let text = |name: &str, body: &str| read(&write(name, body)).err().unwrap().to_string();
        let e = text("m.toml", "pendulum_lenght = 0.3\n");
        assert!(
            e.contains("m.toml: unknown plant parameter 'pendulum_lenght'; did you mean 'pendulum_length'?"),
            "{e}"
        );
        assert!(e.contains("(known: ") && e.contains("cart_fixed, friction_model)"), "{e}");
        let e = text("m.toml", "cart_position_frcition = 3\n");
        assert!(e.contains("did you mean the effect 'cart_position_friction'? (its parameters: friction_F0"), "{e}");
        let e = text("m.toml", "cart_position_friction = 3\n");
        assert!(e.contains("is an effect, not a parameter: set its parameters (friction_F0, friction_a, friction_b)"));
        assert!(text("m.toml", "cart_mass = true\n").contains("cart_mass must be a number [kg], got Boolean(true)"));
        assert!(text("m.toml", "cart_mass = -2\n").contains("m.toml: cart_mass: must be a finite value > 0 kg, got -2"));
        assert!(text("m.toml", "friction_model = \"stribeck\"\n").contains("none (0), paper (1)"));
        assert!(text("m.toml", "[controller]\nk = 1\n").contains("only a [plant] table"));
        let e = text("m.yaml", "a: 1");
        assert!(e.contains("unknown format '.yaml'") && e.contains(".toml") && e.contains(".ssv"), "{e}");
    }
}
