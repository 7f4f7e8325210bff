//! The SPEC as written: one derived struct per table, each refusing keys it does not know
//! (`deny_unknown_fields`). Only the shape is checked here (which keys, of which type); what
//! the values mean (ranges, items, a law's own parameters, distributions) is checked in
//! `spec.rs` against the FMUs' model descriptions.

use serde::de::{self, Deserializer, MapAccess, SeqAccess, Visitor};
use serde::Deserialize;
use std::fmt;

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpecFile {
    #[serde(default)]
    pub sweep: SweepTable,
    #[serde(default)]
    pub scenario: ScenarioTable,
    #[serde(default)]
    pub plant: Parameters,
    #[serde(default)]
    pub controller: Parameters,
    #[serde(default)]
    pub metrics: MetricsTable,
    #[serde(default)]
    pub report: ReportTable,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepTable {
    pub name: Option<String>,
    /// Kept in the manifest's SPEC copy only.
    #[allow(dead_code)]
    pub description: Option<String>,
    /// Law names or `algorithm` values.
    pub controllers: Option<Vec<Scalar>>,
    pub sampling: Option<String>,
    pub samples: Option<i64>,
    pub seed: Option<i64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioTable {
    pub x0: Option<EntryValue>,
    pub x_dot0: Option<EntryValue>,
    pub theta0_deg: Option<EntryValue>,
    pub theta_dot0_deg: Option<EntryValue>,
    pub stop_time: Option<f64>,
    pub step: Option<f64>,
}

impl ScenarioTable {
    /// The start-state entry of a key of [`super::SCENARIO_STATE`].
    pub fn state(&self, key: &str) -> Option<&EntryValue> {
        match key {
            "x0" => self.x0.as_ref(),
            "x_dot0" => self.x_dot0.as_ref(),
            "theta0_deg" => self.theta0_deg.as_ref(),
            "theta_dot0_deg" => self.theta_dot0_deg.as_ref(),
            _ => None,
        }
    }
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MetricsTable {
    #[serde(default, deserialize_with = "metric_names")]
    pub record: Option<Vec<String>>,
    pub x_limit: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReportTable {
    #[serde(default, deserialize_with = "map_axes")]
    pub map: Option<Vec<String>>,
}

/// A list of strings, described as `what` when it is something else.
struct Strings(&'static str);

impl<'de> Visitor<'de> for Strings {
    type Value = Option<Vec<String>>;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str(self.0)
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
        let mut out = Vec::new();
        while let Some(x) = seq.next_element()? {
            out.push(x);
        }
        Ok(Some(out))
    }
}

fn metric_names<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<String>>, D::Error> {
    d.deserialize_seq(Strings("a list of metric names"))
}

fn map_axes<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<String>>, D::Error> {
    d.deserialize_seq(Strings("two parameter names, [\"plant.X\", \"plant.Y\"]"))
}

/// `[plant]` or `[controller]`: parameter name = entry. The names are the FMUs' (checked
/// against the model description, with a did-you-mean, not by serde).
#[derive(Debug, Default)]
pub struct Parameters(pub Vec<(String, EntryValue)>);

impl<'de> Deserialize<'de> for Parameters {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Parameters;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a table")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Parameters, A::Error> {
                let mut out = Vec::new();
                while let Some((k, v)) = map.next_entry()? {
                    out.push((k, v));
                }
                Ok(Parameters(out))
            }
        }
        d.deserialize_map(V)
    }
}

/// What a parameter (or a scenario start state) is set to: one value, a list, or a table
/// (a range, a distribution, `values`, `same_as`).
#[derive(Debug)]
pub enum EntryValue {
    Single(Scalar),
    List(Vec<Scalar>),
    Table(Box<EntryTable>),
}

impl<'de> Deserialize<'de> for EntryValue {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = EntryValue;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a value, a list of values or a table")
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<EntryValue, E> {
                Ok(EntryValue::Single(Scalar::Integer(v)))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<EntryValue, E> {
                ScalarVisitor.visit_u64(v).map(EntryValue::Single)
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<EntryValue, E> {
                Ok(EntryValue::Single(Scalar::Float(v)))
            }
            fn visit_bool<E: de::Error>(self, v: bool) -> Result<EntryValue, E> {
                Ok(EntryValue::Single(Scalar::Boolean(v)))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<EntryValue, E> {
                Ok(EntryValue::Single(Scalar::String(v.to_string())))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<EntryValue, A::Error> {
                let mut out = Vec::new();
                while let Some(x) = seq.next_element()? {
                    out.push(x);
                }
                Ok(EntryValue::List(out))
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<EntryValue, A::Error> {
                EntryTable::deserialize(de::value::MapAccessDeserializer::new(map))
                    .map(|t| EntryValue::Table(Box::new(t)))
            }
        }
        d.deserialize_any(V)
    }
}

/// An entry's table. Which keys go together is the semantic check's (with the reason).
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EntryTable {
    pub values: Option<EntryValue>,
    pub range: Option<Bounds>,
    pub points: Option<i64>,
    pub spacing: Option<String>,
    pub distribution: Option<String>,
    pub mean: Option<f64>,
    pub std: Option<f64>,
    pub median: Option<f64>,
    pub sigma: Option<f64>,
    pub truncate: Option<Bounds>,
    pub same_as: Option<String>,
}

impl EntryTable {
    /// The keys given, in the order of the struct.
    pub fn keys(&self) -> Vec<&'static str> {
        let given = [
            ("values", self.values.is_some()),
            ("range", self.range.is_some()),
            ("points", self.points.is_some()),
            ("spacing", self.spacing.is_some()),
            ("distribution", self.distribution.is_some()),
            ("mean", self.mean.is_some()),
            ("std", self.std.is_some()),
            ("median", self.median.is_some()),
            ("sigma", self.sigma.is_some()),
            ("truncate", self.truncate.is_some()),
            ("same_as", self.same_as.is_some()),
        ];
        given.into_iter().filter(|(_, g)| *g).map(|(k, _)| k).collect()
    }
}

/// `[low, high]` as written; its length is checked with the meaning.
#[derive(Debug)]
pub struct Bounds(pub Vec<f64>);

impl<'de> Deserialize<'de> for Bounds {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Bounds;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("[low, high]")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Bounds, A::Error> {
                let mut out = Vec::new();
                while let Some(x) = seq.next_element()? {
                    out.push(x);
                }
                Ok(Bounds(out))
            }
        }
        d.deserialize_seq(V)
    }
}

/// One value as TOML has it (the variants named as `toml::Value`'s, so messages read the same);
/// what it means depends on the FMU variable it sets.
#[derive(Clone, Debug, PartialEq)]
pub enum Scalar {
    Integer(i64),
    Float(f64),
    Boolean(bool),
    String(String),
    /// An array or a table where one value belongs (inside a list): never valid, kept by its
    /// type so that the check of the parameter's kind says what was expected instead.
    Nested(&'static str),
}

impl Scalar {
    /// The TOML type, as messages name it.
    pub fn type_str(&self) -> &'static str {
        match self {
            Scalar::Integer(_) => "integer",
            Scalar::Float(_) => "float",
            Scalar::Boolean(_) => "boolean",
            Scalar::String(_) => "string",
            Scalar::Nested(what) => what,
        }
    }
}

struct ScalarVisitor;

impl<'de> Visitor<'de> for ScalarVisitor {
    type Value = Scalar;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a single value")
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Scalar, E> {
        Ok(Scalar::Integer(v))
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Scalar, E> {
        i64::try_from(v).map(Scalar::Integer).map_err(|_| E::custom(format!("{v} is too large an integer")))
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Scalar, E> {
        Ok(Scalar::Float(v))
    }
    fn visit_bool<E: de::Error>(self, v: bool) -> Result<Scalar, E> {
        Ok(Scalar::Boolean(v))
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<Scalar, E> {
        Ok(Scalar::String(v.to_string()))
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Scalar, A::Error> {
        while seq.next_element::<de::IgnoredAny>()?.is_some() {}
        Ok(Scalar::Nested("array"))
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Scalar, A::Error> {
        while map.next_entry::<de::IgnoredAny, de::IgnoredAny>()?.is_some() {}
        Ok(Scalar::Nested("table"))
    }
}

impl<'de> Deserialize<'de> for Scalar {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(ScalarVisitor)
    }
}
