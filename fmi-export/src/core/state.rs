//! Byte encoding of FMU states for `fmi2SerializeFMUstate` (little endian, length-checked).

/// Why a serialized FMU state cannot be restored. At the C boundary it becomes the logged
/// message of an fmi2Error, so each text says what is wrong with the buffer.
#[derive(Debug, thiserror::Error)]
pub enum StateError {
    #[error("serialized state is truncated: needed {needed} more bytes at offset {offset}, {left} left")]
    Truncated { needed: usize, offset: usize, left: usize },
    #[error("serialized state is truncated: a field of {len} bytes at offset {offset}")]
    FieldTooLong { len: u64, offset: usize },
    #[error("serialized state holds invalid UTF-8")]
    InvalidUtf8,
    #[error("fmi2DeSerializeFMUstate: the {len} bytes given are not a serialized state of {model} (no header)")]
    NoHeader { len: usize, model: &'static str },
    #[error("fmi2DeSerializeFMUstate: state format version {found}, this FMU reads version {expected}")]
    Version { found: u32, expected: u32 },
    #[error("fmi2DeSerializeFMUstate: state was saved by an FMU with GUID {theirs}, this is {model} {ours}")]
    OtherFmu { theirs: String, model: &'static str, ours: String },
    #[error("fmi2DeSerializeFMUstate: checksum mismatch: the buffer is truncated or corrupted")]
    Checksum,
    #[error("fmi2DeSerializeFMUstate: trailing bytes after the state")]
    TrailingBytes,
    #[error("serialized state: unexpected trailing bytes in the model state")]
    TrailingModelBytes,
    #[error("serialized state: invalid phase {0}")]
    Phase(u32),
    #[error("serialized state has {saved} variables, this FMU has {declared}")]
    VariableCount { saved: usize, declared: usize },
    #[error("serialized state: unknown value tag {tag} for variable {index}")]
    ValueTag { tag: u8, index: usize },
    #[error("serialized state: variable {0} has the wrong type")]
    ValueType(usize),
    /// The model's own part is invalid ([`crate::instance::Model::load`] says why).
    #[error("{0}")]
    Model(Box<dyn std::error::Error + Send + Sync>),
}

impl StateError {
    /// The model's own reason (a message, or an error of its domain).
    pub fn model(reason: impl Into<Box<dyn std::error::Error + Send + Sync>>) -> StateError {
        StateError::Model(reason.into())
    }
}

/// FNV-1a, 64 bit: the serialized state's checksum, and (twice, seeded) the GUID hash.
pub fn fnv1a(bytes: &[u8], seed: u64) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64 ^ seed;
    for b in bytes {
        h ^= *b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Appends values to a state buffer.
#[derive(Default)]
pub struct StateWriter {
    pub bytes: Vec<u8>,
}

impl StateWriter {
    pub fn u8(&mut self, v: u8) {
        self.bytes.push(v);
    }
    pub fn u32(&mut self, v: u32) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }
    pub fn u64(&mut self, v: u64) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }
    pub fn i32(&mut self, v: i32) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }
    /// Bit-exact: restores the same `f64`, NaN payloads included.
    pub fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
    pub fn bytes(&mut self, v: &[u8]) {
        self.u64(v.len() as u64);
        self.bytes.extend_from_slice(v);
    }
    pub fn str(&mut self, v: &str) {
        self.bytes(v.as_bytes());
    }
}

/// Reads values back, failing with a message on truncation.
pub struct StateReader<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> StateReader<'a> {
    pub fn new(data: &'a [u8]) -> Self {
        StateReader { data, pos: 0 }
    }
    fn take(&mut self, n: usize) -> Result<&'a [u8], StateError> {
        if self.data.len() - self.pos < n {
            return Err(StateError::Truncated { needed: n, offset: self.pos, left: self.data.len() - self.pos });
        }
        let s = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    pub fn u8(&mut self) -> Result<u8, StateError> {
        Ok(self.take(1)?[0])
    }
    pub fn u32(&mut self) -> Result<u32, StateError> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().unwrap()))
    }
    pub fn u64(&mut self) -> Result<u64, StateError> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    pub fn i32(&mut self) -> Result<i32, StateError> {
        Ok(i32::from_le_bytes(self.take(4)?.try_into().unwrap()))
    }
    pub fn f64(&mut self) -> Result<f64, StateError> {
        Ok(f64::from_bits(self.u64()?))
    }
    pub fn bytes(&mut self) -> Result<&'a [u8], StateError> {
        let n = self.u64()?;
        if n > (self.data.len() - self.pos) as u64 {
            return Err(StateError::FieldTooLong { len: n, offset: self.pos });
        }
        self.take(n as usize)
    }
    pub fn string(&mut self) -> Result<String, StateError> {
        String::from_utf8(self.bytes()?.to_vec()).map_err(|_| StateError::InvalidUtf8)
    }
    pub fn remaining(&self) -> usize {
        self.data.len() - self.pos
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truncation_and_bad_text_are_typed_with_the_offsets() {
        let mut w = StateWriter::default();
        w.u32(7);
        w.bytes(&[0xff, 0xfe]);
        let mut r = StateReader::new(&w.bytes);
        assert_eq!(r.u32().unwrap(), 7);
        assert!(matches!(r.string(), Err(StateError::InvalidUtf8)));
        let e = StateReader::new(&w.bytes[..3]).u32().unwrap_err();
        assert!(matches!(e, StateError::Truncated { needed: 4, offset: 0, left: 3 }), "{e:?}");
        assert_eq!(e.to_string(), "serialized state is truncated: needed 4 more bytes at offset 0, 3 left");
        // A length field larger than what follows.
        let mut w = StateWriter::default();
        w.u64(1 << 40);
        let e = StateReader::new(&w.bytes).bytes().unwrap_err();
        assert!(matches!(e, StateError::FieldTooLong { len, offset: 8 } if len == 1 << 40), "{e:?}");
    }
}
