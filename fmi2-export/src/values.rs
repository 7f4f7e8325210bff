//! Current values of all variables, indexed by value reference.

use crate::logger::c_string;
use crate::variables::{Kind, ModelInfo, Start};
use std::ffi::CString;

/// A variable's value. Strings are kept NUL-terminated (valid UTF-8, no interior NUL), so that
/// `fmi2GetString` hands out pointers into this storage instead of copying on every call.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Real(f64),
    Integer(i32),
    Boolean(bool),
    String(CString),
}

impl Value {
    /// A String value from Rust text (an interior NUL is shown as U+FFFD).
    pub fn string(s: &str) -> Value {
        Value::String(c_string(s))
    }
}

/// The text of a stored string: always valid UTF-8, as every stored string came from `&str`.
fn text(s: &CString) -> &str {
    s.to_str().unwrap_or_default()
}

/// The value store of one instance: what the master sets and reads. Model code reads its inputs
/// and parameters here and writes its outputs here, by the constants of the `vr` module.
#[derive(Debug, PartialEq)]
pub struct Values {
    slots: Vec<Value>,
}

impl Clone for Values {
    fn clone(&self) -> Values {
        Values { slots: self.slots.clone() }
    }
    /// Reuses the allocation: the export layer copies the values before every step.
    fn clone_from(&mut self, source: &Values) {
        self.slots.clone_from(&source.slots);
    }
}

impl Values {
    /// All variables at their start values (outputs without one at zero).
    pub fn from_start(info: &ModelInfo) -> Values {
        let slots = info
            .variables
            .iter()
            .map(|v| match (v.kind, v.start) {
                (_, Some(Start::Real(x))) => Value::Real(x),
                (_, Some(Start::Integer(x))) => Value::Integer(x),
                (_, Some(Start::Boolean(x))) => Value::Boolean(x),
                (_, Some(Start::String(x))) => Value::string(x),
                (Kind::Real, None) => Value::Real(0.0),
                (Kind::Integer | Kind::Enumeration(_), None) => Value::Integer(0),
                (Kind::Boolean, None) => Value::Boolean(false),
                (Kind::String, None) => Value::string(""),
            })
            .collect();
        Values { slots }
    }

    pub fn slots(&self) -> &[Value] {
        &self.slots
    }

    pub(crate) fn slot_mut(&mut self, vr: u32) -> &mut Value {
        &mut self.slots[vr as usize]
    }

    /// Real value of `vr`. Panics on a type mismatch, which is a bug of the model code (the
    /// C ABI checks the master's calls before they reach here).
    #[inline]
    pub fn real(&self, vr: u32) -> f64 {
        match self.slots[vr as usize] {
            Value::Real(x) => x,
            ref other => panic!("variable {vr} is not Real: {other:?}"),
        }
    }
    #[inline]
    pub fn set_real(&mut self, vr: u32, x: f64) {
        self.slots[vr as usize] = Value::Real(x);
    }
    #[inline]
    pub fn integer(&self, vr: u32) -> i32 {
        match self.slots[vr as usize] {
            Value::Integer(x) => x,
            ref other => panic!("variable {vr} is not Integer: {other:?}"),
        }
    }
    #[inline]
    pub fn set_integer(&mut self, vr: u32, x: i32) {
        self.slots[vr as usize] = Value::Integer(x);
    }
    #[inline]
    pub fn boolean(&self, vr: u32) -> bool {
        match self.slots[vr as usize] {
            Value::Boolean(x) => x,
            ref other => panic!("variable {vr} is not Boolean: {other:?}"),
        }
    }
    #[inline]
    pub fn set_boolean(&mut self, vr: u32, x: bool) {
        self.slots[vr as usize] = Value::Boolean(x);
    }
    pub fn string(&self, vr: u32) -> &str {
        match &self.slots[vr as usize] {
            Value::String(x) => text(x),
            other => panic!("variable {vr} is not String: {other:?}"),
        }
    }
    pub fn set_string(&mut self, vr: u32, x: &str) {
        self.slots[vr as usize] = Value::string(x);
    }

    pub(crate) fn save(&self, w: &mut crate::state::StateWriter) {
        w.u32(self.slots.len() as u32);
        for s in &self.slots {
            match s {
                Value::Real(x) => {
                    w.u8(0);
                    w.f64(*x)
                }
                Value::Integer(x) => {
                    w.u8(1);
                    w.i32(*x)
                }
                Value::Boolean(x) => {
                    w.u8(2);
                    w.u8(*x as u8)
                }
                Value::String(x) => {
                    w.u8(3);
                    w.str(text(x))
                }
            }
        }
    }

    pub(crate) fn load(&mut self, r: &mut crate::state::StateReader) -> Result<(), String> {
        let n = r.u32()? as usize;
        if n != self.slots.len() {
            return Err(format!("serialized state has {n} variables, this FMU has {}", self.slots.len()));
        }
        let mut slots = Vec::with_capacity(n);
        for (i, old) in self.slots.iter().enumerate() {
            let v = match r.u8()? {
                0 => Value::Real(r.f64()?),
                1 => Value::Integer(r.i32()?),
                2 => Value::Boolean(r.u8()? != 0),
                3 => Value::string(&r.string()?),
                t => return Err(format!("serialized state: unknown value tag {t} for variable {i}")),
            };
            if std::mem::discriminant(&v) != std::mem::discriminant(old) {
                return Err(format!("serialized state: variable {i} has the wrong type"));
            }
            slots.push(v);
        }
        self.slots = slots;
        Ok(())
    }
}
