//! The pre-shared key of a keyed rig link (protocol version 2, docs/protocol.md section 11) and
//! the frame tags made with it: HMAC-SHA-256 (RustCrypto `hmac` + `sha2`) over every byte of the
//! frame before the tag, truncated to its first [`TAG_LEN`] bytes.
//!
//! The key never leaves this type in readable form: `Debug` prints no byte of it, and no error
//! here quotes the file's content (only its path and what is wrong with it).

use hmac::{KeyInit, Mac};
use std::path::Path;

type HmacSha256 = hmac::Hmac<sha2::Sha256>;

/// Bytes of the truncated tag carried by a keyed frame.
pub const TAG_LEN: usize = 16;
/// Shortest key accepted, bytes (128 bits).
pub const KEY_MIN_LEN: usize = 16;
/// Longest key accepted, bytes (the SHA-256 block: a longer HMAC key is hashed first and so
/// adds nothing).
pub const KEY_MAX_LEN: usize = 64;

/// Why a key file cannot be used. The messages name the file and the problem, never the key.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum KeyError {
    #[error("cannot read the key file {path}: {reason}")]
    Unreadable { path: String, reason: String },
    #[error(
        "the key file {path} is not hex text: byte {offset} is neither a hex digit nor white space \
         (write the key as {KEY_MIN_LEN} to {KEY_MAX_LEN} bytes in hex, e.g. `openssl rand -hex 32 > FILE`)"
    )]
    NotHex { path: String, offset: usize },
    #[error("the key file {path} holds an odd number of hex digits ({digits}): two digits make one byte")]
    OddDigits { path: String, digits: usize },
    #[error(
        "the key in {path} is {bytes} bytes long; at least {KEY_MIN_LEN} bytes ({} hex digits) are needed \
         (e.g. `openssl rand -hex 32 > FILE`)",
        2 * KEY_MIN_LEN
    )]
    TooShort { path: String, bytes: usize },
    #[error("the key in {path} is {bytes} bytes long; at most {KEY_MAX_LEN} bytes are used by HMAC-SHA-256")]
    TooLong { path: String, bytes: usize },
}

/// A pre-shared key, ready to tag frames (the HMAC's keyed state is computed once).
#[derive(Clone)]
pub struct RigKey {
    mac: HmacSha256,
}

impl std::fmt::Debug for RigKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("RigKey(<secret>)")
    }
}

impl RigKey {
    /// A key from its bytes ([`KEY_MIN_LEN`] to [`KEY_MAX_LEN`]); `what` names its origin in errors.
    pub fn from_bytes(bytes: &[u8], what: &str) -> Result<RigKey, KeyError> {
        if bytes.len() < KEY_MIN_LEN {
            return Err(KeyError::TooShort { path: what.to_string(), bytes: bytes.len() });
        }
        if bytes.len() > KEY_MAX_LEN {
            return Err(KeyError::TooLong { path: what.to_string(), bytes: bytes.len() });
        }
        let mac = HmacSha256::new_from_slice(bytes).expect("HMAC takes keys of any length");
        Ok(RigKey { mac })
    }

    /// A key from the text of a key file: hex digits (either case), white space anywhere
    /// (line breaks included) ignored.
    pub fn from_hex(text: &[u8], what: &str) -> Result<RigKey, KeyError> {
        let mut nibbles = Vec::with_capacity(text.len());
        for (offset, &b) in text.iter().enumerate() {
            match (b as char).to_digit(16) {
                Some(d) if b.is_ascii() => nibbles.push(d as u8),
                _ if b.is_ascii_whitespace() => {}
                _ => return Err(KeyError::NotHex { path: what.to_string(), offset }),
            }
        }
        if nibbles.len() % 2 != 0 {
            return Err(KeyError::OddDigits { path: what.to_string(), digits: nibbles.len() });
        }
        let bytes: Vec<u8> = nibbles.chunks(2).map(|p| p[0] << 4 | p[1]).collect();
        let key = RigKey::from_bytes(&bytes, what);
        // The decoded bytes are dropped here; overwrite them first (best effort).
        let mut bytes = bytes;
        bytes.iter_mut().for_each(|b| *b = 0);
        nibbles.iter_mut().for_each(|b| *b = 0);
        key
    }

    /// Read a key file (see [`RigKey::from_hex`]).
    pub fn from_file(path: &Path) -> Result<RigKey, KeyError> {
        let shown = path.display().to_string();
        let mut text =
            std::fs::read(path).map_err(|e| KeyError::Unreadable { path: shown.clone(), reason: e.to_string() })?;
        let key = RigKey::from_hex(&text, &shown);
        text.iter_mut().for_each(|b| *b = 0);
        key
    }

    /// The tag of `data`.
    pub fn tag(&self, data: &[u8]) -> [u8; TAG_LEN] {
        let mut mac = self.mac.clone();
        mac.update(data);
        let full = mac.finalize().into_bytes();
        let mut tag = [0u8; TAG_LEN];
        tag.copy_from_slice(&full[..TAG_LEN]);
        tag
    }

    /// Whether `tag` is the tag of `data` (compared in constant time).
    pub fn verify(&self, data: &[u8], tag: &[u8]) -> bool {
        let mut mac = self.mac.clone();
        mac.update(data);
        tag.len() == TAG_LEN && mac.verify_truncated_left(tag).is_ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEX: &str = "00112233445566778899aabbccddeeff";

    #[test]
    fn key_file_text_is_hex_with_white_space() {
        let a = RigKey::from_hex(HEX.as_bytes(), "k").unwrap();
        let b = RigKey::from_hex(b"0011 2233 4455 6677\n8899 AABB CCDD EEFF\n", "k").unwrap();
        assert_eq!(a.tag(b"frame"), b.tag(b"frame"));
        let other = RigKey::from_hex(b"ff112233445566778899aabbccddeeff", "k").unwrap();
        assert_ne!(a.tag(b"frame"), other.tag(b"frame"));
    }

    #[test]
    fn tags_are_hmac_sha256_truncated() {
        // RFC 4231, test case 2 (key "Jefe"): accepted here through from_bytes only with the
        // length checks bypassed, so build the MAC directly for the reference value.
        let key = RigKey { mac: HmacSha256::new_from_slice(b"Jefe").unwrap() };
        let tag = key.tag(b"what do ya want for nothing?");
        assert_eq!(tag, [0x5b, 0xdc, 0xc1, 0x46, 0xbf, 0x60, 0x75, 0x4e, 0x6a, 0x04, 0x24, 0x26, 0x08, 0x95, 0x75, 0xc7]);
        assert!(key.verify(b"what do ya want for nothing?", &tag));
        let mut bad = tag;
        bad[15] ^= 1;
        assert!(!key.verify(b"what do ya want for nothing?", &bad));
        assert!(!key.verify(b"what do ya want for nothing!", &tag));
        assert!(!key.verify(b"what do ya want for nothing?", &tag[..8]));
    }

    #[test]
    fn bad_key_files_are_refused_without_quoting_them() {
        let e = RigKey::from_hex(b"0011223344556677", "short.key").unwrap_err();
        assert_eq!(e, KeyError::TooShort { path: "short.key".into(), bytes: 8 });
        let e = RigKey::from_hex(format!("{HEX}zz").as_bytes(), "bad.key").unwrap_err();
        assert_eq!(e, KeyError::NotHex { path: "bad.key".into(), offset: 32 });
        assert!(!e.to_string().contains(HEX) && !e.to_string().contains("zz"), "{e}");
        let e = RigKey::from_hex(format!("{HEX}0").as_bytes(), "odd.key").unwrap_err();
        assert!(matches!(e, KeyError::OddDigits { digits: 33, .. }));
        let e = RigKey::from_hex("ab".repeat(65).as_bytes(), "long.key").unwrap_err();
        assert!(matches!(e, KeyError::TooLong { bytes: 65, .. }));
        let e = RigKey::from_file(Path::new("/nonexistent/rig.key")).unwrap_err();
        assert!(matches!(&e, KeyError::Unreadable { path, .. } if path == "/nonexistent/rig.key"), "{e}");
        let k = RigKey::from_hex(HEX.as_bytes(), "k").unwrap();
        assert_eq!(format!("{k:?}"), "RigKey(<secret>)");
    }
}
