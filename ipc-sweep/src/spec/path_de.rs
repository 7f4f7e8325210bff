//! A serde `Deserializer` over a parsed `toml::Value` that knows where it is: every error it
//! returns carries the SPEC field it is about (`sweep.seed`, `plant.end_stops[1]`), and an
//! unknown key (serde's `deny_unknown_fields`) comes back as the key and the keys its table
//! takes, not as prose, so that [`super::SpecError`] can name the field and the closest key.
//! (This is what `serde_path_to_error` does; it is not in the tree, and its errors would still be
//! toml's text.) It reads values only; the derived structs in `spec.rs` say what a SPEC is.

use serde::de::{self, DeserializeSeed, Visitor};
use std::fmt;

/// A deserialisation error and the field it is about ("" for the whole SPEC).
#[derive(Debug)]
pub struct DeError {
    pub field: String,
    pub kind: DeErrorKind,
}

#[derive(Debug)]
pub enum DeErrorKind {
    /// A key the table does not take (the field is the key's).
    UnknownKey {
        key: String,
        expected: &'static [&'static str],
    },
    /// `expected` as the derived type describes itself (serde's wording, see [`expected_words`]).
    WrongType {
        expected: String,
        found: &'static str,
    },
    Other(String),
}

impl fmt::Display for DeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {:?}", self.field, self.kind)
    }
}

impl std::error::Error for DeError {}

impl de::Error for DeError {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        DeError { field: String::new(), kind: DeErrorKind::Other(msg.to_string()) }
    }

    fn invalid_type(unexpected: de::Unexpected, expected: &dyn de::Expected) -> Self {
        let found = match unexpected {
            de::Unexpected::Bool(_) => "boolean",
            de::Unexpected::Signed(_) | de::Unexpected::Unsigned(_) => "integer",
            de::Unexpected::Float(_) => "float",
            de::Unexpected::Str(_) | de::Unexpected::Char(_) => "string",
            de::Unexpected::Seq => "array",
            de::Unexpected::Map => "table",
            de::Unexpected::Other("datetime") => "datetime",
            _ => "another value",
        };
        DeError { field: String::new(), kind: DeErrorKind::WrongType { expected: expected.to_string(), found } }
    }

    fn unknown_field(field: &str, expected: &'static [&'static str]) -> Self {
        DeError { field: String::new(), kind: DeErrorKind::UnknownKey { key: field.to_string(), expected } }
    }
}

/// serde's description of a standard type in the SPEC's words ("u64" is "an integer").
pub fn expected_words(serde_expected: &str) -> String {
    match serde_expected {
        "i64" | "u64" | "i32" | "u32" | "usize" => "an integer".into(),
        "f64" => "a number".into(),
        "a boolean" => "true or false".into(),
        "a sequence" => "a list".into(),
        e if e.starts_with("struct ") || e == "a map" => "a table".into(),
        e => e.to_string(),
    }
}

/// Set the field of an error that has none yet (the innermost place that knows it wins).
fn at(field: &str, mut e: DeError) -> DeError {
    if e.field.is_empty() {
        e.field = field.to_string();
    }
    e
}

/// Deserialise `T` from `value`, the SPEC field `field` ("" for the whole document).
pub fn from_value<'de, T: de::Deserialize<'de>>(value: &'de toml::Value, field: &str) -> Result<T, DeError> {
    T::deserialize(At { value, field: field.to_string() }).map_err(|e| at(field, e))
}

/// A value and its field.
struct At<'de> {
    value: &'de toml::Value,
    field: String,
}

fn child(parent: &str, key: &str) -> String {
    if parent.is_empty() {
        key.to_string()
    } else {
        format!("{parent}.{key}")
    }
}

impl<'de> de::Deserializer<'de> for At<'de> {
    type Error = DeError;

    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        let field = self.field.clone();
        let result = match self.value {
            toml::Value::String(s) => visitor.visit_borrowed_str(s),
            toml::Value::Integer(i) => visitor.visit_i64(*i),
            toml::Value::Float(x) => visitor.visit_f64(*x),
            toml::Value::Boolean(b) => visitor.visit_bool(*b),
            // No SPEC field takes a date.
            toml::Value::Datetime(_) => Err(de::Error::invalid_type(de::Unexpected::Other("datetime"), &visitor)),
            toml::Value::Array(items) => {
                visitor.visit_seq(Items { items: items.iter().enumerate(), field: self.field })
            }
            toml::Value::Table(t) => visitor.visit_map(Keys { entries: t.iter(), value: None, field: self.field }),
        };
        result.map_err(|e| at(&field, e))
    }

    fn deserialize_option<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        // A key that is there has a value: TOML has no null.
        visitor.visit_some(self)
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(self, _name: &'static str, visitor: V) -> Result<V::Value, DeError> {
        visitor.visit_newtype_struct(self)
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf unit unit_struct
        seq tuple tuple_struct map struct enum identifier ignored_any
    }
}

/// The items of an array, each its field `field[i]`.
struct Items<'de> {
    items: std::iter::Enumerate<std::slice::Iter<'de, toml::Value>>,
    field: String,
}

impl<'de> de::SeqAccess<'de> for Items<'de> {
    type Error = DeError;

    fn next_element_seed<T: DeserializeSeed<'de>>(&mut self, seed: T) -> Result<Option<T::Value>, DeError> {
        let Some((i, value)) = self.items.next() else { return Ok(None) };
        let field = format!("{}[{i}]", self.field);
        seed.deserialize(At { value, field: field.clone() }).map(Some).map_err(|e| at(&field, e))
    }
}

/// The keys of a table, each value its field `field.key`.
struct Keys<'de> {
    entries: toml::map::Iter<'de, String, toml::Value>,
    value: Option<(&'de toml::Value, String)>,
    field: String,
}

impl<'de> de::MapAccess<'de> for Keys<'de> {
    type Error = DeError;

    fn next_key_seed<K: DeserializeSeed<'de>>(&mut self, seed: K) -> Result<Option<K::Value>, DeError> {
        let Some((key, value)) = self.entries.next() else { return Ok(None) };
        let field = child(&self.field, key);
        self.value = Some((value, field.clone()));
        let key = de::value::BorrowedStrDeserializer::<DeError>::new(key);
        seed.deserialize(key).map(Some).map_err(|e| at(&field, e))
    }

    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, DeError> {
        let (value, field) = self.value.take().expect("serde asks for a value after its key");
        seed.deserialize(At { value, field: field.clone() }).map_err(|e| at(&field, e))
    }
}
