//! The rig protocol, versions 1 and 2 (specified in `docs/protocol.md`).
//!
//! Two frame types, little endian, fixed length, each ending in a CRC-32 of everything before it:
//! the *command frame* (controller -> rig) and the *sensor frame* (rig -> controller, one per
//! command). On the wire every frame is COBS-encoded and followed by a single `0x00` delimiter,
//! on UDP (one frame per datagram) as on a serial line (a byte stream): a receiver that loses or
//! garbles a byte drops that one frame and is in step again at the next delimiter.
//!
//! Decoding checks, in this order: COBS framing, minimum length, CRC, version, type, length of
//! the type. So a well-formed frame of another protocol version is reported as a version
//! mismatch (whatever its length), damaged bytes as a CRC error, and a frame with a valid CRC
//! but the wrong size for its type as a length error.
//!
//! Version 2 is the keyed form (a link with a pre-shared key, [`crate::auth`]): the version-1
//! fields, then the controller's and the rig's nonces of the link, then a 16-byte truncated
//! HMAC-SHA-256 tag of all bytes before it, then the CRC of all bytes before it (tag included).
//! The tag is checked last, so damaged bytes still count as a CRC error and only an intact frame
//! that was not made with the key is an authentication failure.

/// Protocol version carried in byte 0 of every frame of an unkeyed link.
pub const VERSION: u8 = 1;
/// Protocol version of keyed frames (a link with a pre-shared key).
pub const VERSION_KEYED: u8 = 2;
/// Type byte of a sensor frame (`'S'`).
pub const TYPE_SENSOR: u8 = b'S';
/// Type byte of a command frame (`'C'`).
pub const TYPE_COMMAND: u8 = b'C';
/// Raw (unencoded) length of a sensor frame, CRC included.
pub const SENSOR_LEN: usize = 36;
/// Raw length of a command frame, CRC included.
pub const COMMAND_LEN: usize = 44;
/// Raw length of a keyed (version 2) sensor frame: the version-1 fields, two nonces, the tag, the CRC.
pub const SENSOR_KEYED_LEN: usize = SENSOR_LEN + 8 + TAG_LEN;
/// Raw length of a keyed (version 2) command frame.
pub const COMMAND_KEYED_LEN: usize = COMMAND_LEN + 8 + TAG_LEN;
/// Largest raw frame a receiver accepts before it declares the frame over-long.
pub const MAX_RAW_LEN: usize = 96;
/// Largest encoded frame (COBS adds one byte per 254 and the delimiter).
pub const MAX_WIRE_LEN: usize = MAX_RAW_LEN + MAX_RAW_LEN / 254 + 2;

use crate::auth::{RigKey, TAG_LEN};

/// Status flags of a sensor frame.
pub mod status {
    /// Limit switch at the negative end of the rail is pressed.
    pub const LIMIT_NEG: u16 = 1 << 0;
    /// Limit switch at the positive end of the rail is pressed.
    pub const LIMIT_POS: u16 = 1 << 1;
    /// The motor drive reports a fault (over-current, over-temperature, supply...).
    pub const DRIVE_FAULT: u16 = 1 << 2;
    /// The drive is enabled (powers the motor).
    pub const DRIVE_ENABLED: u16 = 1 << 3;
    /// The rig's command watchdog disabled the drive since the previous sensor frame because no
    /// command came in time (reported once, in the next sensor frame).
    pub const WATCHDOG: u16 = 1 << 4;
    /// The rig is an emulator in lockstep: it integrates exactly `h` per command and its
    /// timestamps are simulated time.
    pub const LOCKSTEP: u16 = 1 << 5;
    /// Emergency stop pressed.
    pub const ESTOP: u16 = 1 << 6;
    /// The rig is an emulator (not hardware).
    pub const EMULATED: u16 = 1 << 7;
    /// Keyed rigs (version 2 only): the rig could not authenticate the SYNC this frame answers
    /// (no tag, or a tag made with another key). The frame carries no measurement (counts 0).
    pub const AUTH_REJECTED: u16 = 1 << 8;
}

/// Flags of a command frame.
pub mod command {
    /// Enable the drive and apply `current`; without it the rig disables the drive (zero
    /// current) whatever `current` says.
    pub const ENABLE: u16 = 1 << 0;
    /// First contact of a controller session: report the encoders at once, apply nothing. An
    /// emulator starts a fresh experiment (initial state, time `t`) on it.
    pub const SYNC: u16 = 1 << 1;
    /// The controller is leaving (terminate / free): disable the drive; no reply expected.
    pub const BYE: u16 = 1 << 2;
}

/// Rig -> controller.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct SensorFrame {
    /// Status flags ([`status`]).
    pub flags: u16,
    /// The rig's frame counter: +1 per sensor frame sent, from 0 after each rig start.
    pub seq: u32,
    /// `seq` of the command frame this frame answers (0 for none).
    pub echo: u32,
    /// Identifies one run of the rig firmware / emulator: changes when the rig restarts.
    pub session: u32,
    /// Rig clock at the moment the encoders were latched, microseconds since rig start
    /// (simulated time for a lockstep emulator).
    pub timestamp_us: u64,
    /// Cart encoder, counts from the rail centre (positive towards +x).
    pub cart_counts: i32,
    /// Pendulum encoder, counts from the upright (positive with the bob towards +x).
    pub pendulum_counts: i32,
    /// Keyed links only: the `controller_nonce` of the command answered.
    pub controller_nonce: u32,
    /// Keyed links only: the rig's nonce of the link, drawn at each accepted SYNC.
    pub link_nonce: u32,
}

/// Controller -> rig.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct CommandFrame {
    /// Command flags ([`command`]).
    pub flags: u16,
    /// The controller's frame counter: +1 per command frame, from 1 in each session.
    pub seq: u32,
    /// `seq` of the sensor frame the command was computed from (0 before any).
    pub echo: u32,
    /// Latch the encoders and reply this long after applying the command, microseconds
    /// (real-time rigs; a lockstep emulator replies after integrating `h`).
    pub sample_after_us: u32,
    /// Motor current command, A (the rig clamps it to its own limit as well).
    pub current: f64,
    /// Simulated time at which the command starts to act, s (used by a lockstep emulator).
    pub t: f64,
    /// Simulated time over which the command acts, s (used by a lockstep emulator).
    pub h: f64,
    /// Keyed links only: random, non-zero, fixed for one controller session (one initialisation).
    pub controller_nonce: u32,
    /// Keyed links only: the rig's `link_nonce` from the SYNC answer (0 in the SYNC itself).
    pub link_nonce: u32,
}

/// Why bytes received are not a valid frame.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// Not valid COBS (a code byte points past the end, or a zero inside the frame).
    #[error("invalid COBS framing")]
    Framing,
    /// Longer than any frame of this protocol (no delimiter in time).
    #[error("over-long frame ({0} bytes without a delimiter)")]
    Overlong(usize),
    /// CRC mismatch: the bytes were damaged.
    #[error("bad CRC (frame says {received:#010x}, bytes give {computed:#010x})")]
    Crc { received: u32, computed: u32 },
    /// A valid frame of another protocol version.
    #[error("protocol version {0}, this side speaks version {VERSION}")]
    Version(u8),
    /// An intact keyed frame whose tag was not made with this side's key (forged, or another key).
    #[error("authentication tag does not verify (the frame was not made with this link's key)")]
    Tag,
    /// A valid frame of a type this side does not expect.
    #[error("unexpected frame type {0:#04x}")]
    Type(u8),
    /// Too short to be a frame, or the wrong size for its type.
    #[error("wrong length: {got} bytes, expected {expected}")]
    Length { got: usize, expected: usize },
}

// ------------------------------------------------------------------------------------------
// CRC-32 (IEEE 802.3 / zlib: reflected polynomial 0xEDB88320, init and final xor 0xFFFFFFFF)
// ------------------------------------------------------------------------------------------

const fn crc_table() -> [u32; 256] {
    let mut table = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
            k += 1;
        }
        table[i] = c;
        i += 1;
    }
    table
}

static CRC_TABLE: [u32; 256] = crc_table();

/// CRC-32 of `data` (check value of `b"123456789"`: `0xCBF43926`).
pub fn crc32(data: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in data {
        c = CRC_TABLE[((c ^ b as u32) & 0xFF) as usize] ^ (c >> 8);
    }
    c ^ 0xFFFF_FFFF
}

// ------------------------------------------------------------------------------------------
// COBS
// ------------------------------------------------------------------------------------------

/// COBS-encode `raw` and append it plus the `0x00` delimiter to `out`.
pub fn cobs_encode(raw: &[u8], out: &mut Vec<u8>) {
    let mut code_at = out.len();
    out.push(0); // placeholder for the first code byte
    let mut code = 1u8;
    for &b in raw {
        if b == 0 {
            out[code_at] = code;
            code_at = out.len();
            out.push(0);
            code = 1;
        } else {
            out.push(b);
            code += 1;
            if code == 0xFF {
                out[code_at] = code;
                code_at = out.len();
                out.push(0);
                code = 1;
            }
        }
    }
    out[code_at] = code;
    out.push(0);
}

/// Decode one COBS block (without its delimiter).
pub fn cobs_decode(encoded: &[u8]) -> Result<Vec<u8>, FrameError> {
    let mut out = Vec::with_capacity(encoded.len());
    let mut i = 0;
    while i < encoded.len() {
        let code = encoded[i] as usize;
        if code == 0 || i + code > encoded.len() {
            return Err(FrameError::Framing);
        }
        for &b in &encoded[i + 1..i + code] {
            if b == 0 {
                return Err(FrameError::Framing);
            }
            out.push(b);
        }
        i += code;
        if code < 0xFF && i < encoded.len() {
            out.push(0);
        }
    }
    Ok(out)
}

/// Splits a byte stream into frames at the `0x00` delimiters. A lost or garbled byte spoils
/// only the frame it belongs to.
#[derive(Debug, Default)]
pub struct Deframer {
    buf: Vec<u8>,
    /// Bytes dropped since the buffer overflowed (a stream without delimiters).
    overflowed: usize,
}

impl Deframer {
    pub fn new() -> Deframer {
        Deframer::default()
    }

    /// Feed bytes; every complete block (between delimiters) goes to `sink` as the COBS-decoded
    /// raw bytes or the framing error. Empty blocks (two delimiters in a row) are skipped.
    pub fn push(&mut self, bytes: &[u8], mut sink: impl FnMut(Result<Vec<u8>, FrameError>)) {
        for &b in bytes {
            if b == 0 {
                if self.overflowed > 0 {
                    sink(Err(FrameError::Overlong(self.overflowed + self.buf.len())));
                    self.overflowed = 0;
                } else if !self.buf.is_empty() {
                    sink(cobs_decode(&self.buf));
                }
                self.buf.clear();
            } else if self.buf.len() < MAX_WIRE_LEN {
                self.buf.push(b);
            } else {
                self.overflowed += 1;
            }
        }
    }

    /// Forget a partial frame (after a reconnect).
    pub fn clear(&mut self) {
        self.buf.clear();
        self.overflowed = 0;
    }
}

// ------------------------------------------------------------------------------------------
// Frames
// ------------------------------------------------------------------------------------------

fn finish(mut raw: Vec<u8>, out: &mut Vec<u8>) {
    let crc = crc32(&raw);
    raw.extend_from_slice(&crc.to_le_bytes());
    cobs_encode(&raw, out);
}

fn u16_at(b: &[u8], i: usize) -> u16 {
    u16::from_le_bytes([b[i], b[i + 1]])
}
fn u32_at(b: &[u8], i: usize) -> u32 {
    u32::from_le_bytes(b[i..i + 4].try_into().unwrap())
}
fn u64_at(b: &[u8], i: usize) -> u64 {
    u64::from_le_bytes(b[i..i + 8].try_into().unwrap())
}
fn f64_at(b: &[u8], i: usize) -> f64 {
    f64::from_bits(u64_at(b, i))
}

fn frame_len(frame_type: u8, keyed: bool) -> usize {
    match (frame_type == TYPE_SENSOR, keyed) {
        (true, false) => SENSOR_LEN,
        (false, false) => COMMAND_LEN,
        (true, true) => SENSOR_KEYED_LEN,
        (false, true) => COMMAND_KEYED_LEN,
    }
}

/// Check CRC, version, type and length of a raw (COBS-decoded) version-1 frame.
pub fn check_raw(raw: &[u8], expected_type: u8) -> Result<(), FrameError> {
    check_raw_version(raw, expected_type, VERSION)
}

/// Check CRC, version (`version`), type and length of a raw (COBS-decoded) frame.
pub fn check_raw_version(raw: &[u8], expected_type: u8, version: u8) -> Result<(), FrameError> {
    let expected = frame_len(expected_type, version == VERSION_KEYED);
    if raw.len() < 6 {
        return Err(FrameError::Length { got: raw.len(), expected });
    }
    let (body, tail) = raw.split_at(raw.len() - 4);
    let received = u32::from_le_bytes(tail.try_into().unwrap());
    let computed = crc32(body);
    if received != computed {
        return Err(FrameError::Crc { received, computed });
    }
    if raw[0] != version {
        return Err(FrameError::Version(raw[0]));
    }
    if raw[1] != expected_type {
        return Err(FrameError::Type(raw[1]));
    }
    if raw.len() != expected {
        return Err(FrameError::Length { got: raw.len(), expected });
    }
    Ok(())
}

/// Wire bytes of a keyed frame: `body` (version-1 fields with version byte 2, then the nonces),
/// its tag, the CRC.
fn finish_keyed(mut raw: Vec<u8>, key: &RigKey, out: &mut Vec<u8>) {
    let tag = key.tag(&raw);
    raw.extend_from_slice(&tag);
    finish(raw, out);
}

/// Check a raw keyed frame (CRC, version 2, type, length, then the tag).
fn check_keyed(raw: &[u8], expected_type: u8, key: &RigKey) -> Result<(), FrameError> {
    check_raw_version(raw, expected_type, VERSION_KEYED)?;
    let tag_at = raw.len() - 4 - TAG_LEN;
    if !key.verify(&raw[..tag_at], &raw[tag_at..raw.len() - 4]) {
        return Err(FrameError::Tag);
    }
    Ok(())
}

/// A version-1 body made keyed (version 2): the version byte, then both nonces appended (the tag
/// and the CRC follow in [`finish_keyed`]).
fn keyed(mut body: Vec<u8>, controller_nonce: u32, link_nonce: u32) -> Vec<u8> {
    body[0] = VERSION_KEYED;
    body.extend_from_slice(&controller_nonce.to_le_bytes());
    body.extend_from_slice(&link_nonce.to_le_bytes());
    body
}

impl SensorFrame {
    /// Keyed body without tag and CRC (for tests and fault injection).
    pub fn keyed_body(&self) -> Vec<u8> {
        keyed(self.body(), self.controller_nonce, self.link_nonce)
    }

    /// Append the keyed wire form (version 2: nonces, tag, CRC; COBS + delimiter) to `out`.
    pub fn encode_keyed(&self, key: &RigKey, out: &mut Vec<u8>) {
        finish_keyed(self.keyed_body(), key, out);
    }

    /// Decode a raw keyed frame; [`FrameError::Tag`] if it was not made with `key`.
    pub fn decode_keyed(raw: &[u8], key: &RigKey) -> Result<SensorFrame, FrameError> {
        check_keyed(raw, TYPE_SENSOR, key)?;
        let mut f = Self::fields(raw);
        f.controller_nonce = u32_at(raw, 32);
        f.link_nonce = u32_at(raw, 36);
        Ok(f)
    }

    /// Raw bytes without the CRC (for tests and fault injection).
    pub fn body(&self) -> Vec<u8> {
        let mut b = Vec::with_capacity(SENSOR_LEN);
        b.push(VERSION);
        b.push(TYPE_SENSOR);
        b.extend_from_slice(&self.flags.to_le_bytes());
        b.extend_from_slice(&self.seq.to_le_bytes());
        b.extend_from_slice(&self.echo.to_le_bytes());
        b.extend_from_slice(&self.session.to_le_bytes());
        b.extend_from_slice(&self.timestamp_us.to_le_bytes());
        b.extend_from_slice(&self.cart_counts.to_le_bytes());
        b.extend_from_slice(&self.pendulum_counts.to_le_bytes());
        b
    }

    /// Append the wire form (COBS + delimiter) to `out`.
    pub fn encode(&self, out: &mut Vec<u8>) {
        finish(self.body(), out);
    }

    /// Decode a raw (COBS-decoded) frame.
    pub fn decode(raw: &[u8]) -> Result<SensorFrame, FrameError> {
        check_raw(raw, TYPE_SENSOR)?;
        Ok(Self::fields(raw))
    }

    /// The version-1 fields of a checked raw frame.
    fn fields(raw: &[u8]) -> SensorFrame {
        SensorFrame {
            flags: u16_at(raw, 2),
            seq: u32_at(raw, 4),
            echo: u32_at(raw, 8),
            session: u32_at(raw, 12),
            timestamp_us: u64_at(raw, 16),
            cart_counts: u32_at(raw, 24) as i32,
            pendulum_counts: u32_at(raw, 28) as i32,
            controller_nonce: 0,
            link_nonce: 0,
        }
    }
}

impl CommandFrame {
    pub fn body(&self) -> Vec<u8> {
        let mut b = Vec::with_capacity(COMMAND_LEN);
        b.push(VERSION);
        b.push(TYPE_COMMAND);
        b.extend_from_slice(&self.flags.to_le_bytes());
        b.extend_from_slice(&self.seq.to_le_bytes());
        b.extend_from_slice(&self.echo.to_le_bytes());
        b.extend_from_slice(&self.sample_after_us.to_le_bytes());
        b.extend_from_slice(&self.current.to_bits().to_le_bytes());
        b.extend_from_slice(&self.t.to_bits().to_le_bytes());
        b.extend_from_slice(&self.h.to_bits().to_le_bytes());
        b
    }

    pub fn encode(&self, out: &mut Vec<u8>) {
        finish(self.body(), out);
    }

    pub fn decode(raw: &[u8]) -> Result<CommandFrame, FrameError> {
        check_raw(raw, TYPE_COMMAND)?;
        Ok(Self::fields(raw))
    }

    /// The version-1 fields of a raw frame of at least [`COMMAND_LEN`] - 4 bytes.
    fn fields(raw: &[u8]) -> CommandFrame {
        CommandFrame {
            flags: u16_at(raw, 2),
            seq: u32_at(raw, 4),
            echo: u32_at(raw, 8),
            sample_after_us: u32_at(raw, 12),
            current: f64_at(raw, 16),
            t: f64_at(raw, 24),
            h: f64_at(raw, 32),
            controller_nonce: 0,
            link_nonce: 0,
        }
    }

    /// Keyed body without tag and CRC.
    pub fn keyed_body(&self) -> Vec<u8> {
        keyed(self.body(), self.controller_nonce, self.link_nonce)
    }

    /// Append the keyed wire form (version 2) to `out`.
    pub fn encode_keyed(&self, key: &RigKey, out: &mut Vec<u8>) {
        finish_keyed(self.keyed_body(), key, out);
    }

    /// Decode a raw keyed frame; [`FrameError::Tag`] if it was not made with `key`.
    pub fn decode_keyed(raw: &[u8], key: &RigKey) -> Result<CommandFrame, FrameError> {
        check_keyed(raw, TYPE_COMMAND, key)?;
        let mut f = Self::fields(raw);
        f.controller_nonce = u32_at(raw, 40);
        f.link_nonce = u32_at(raw, 44);
        Ok(f)
    }

    /// The fields of an intact (CRC-checked) keyed command whose tag did not verify, without
    /// trusting them: a keyed rig uses only `flags`, `seq` and `controller_nonce` of it, to
    /// answer a SYNC made with another key with a distinguishable refusal.
    pub fn unverified_keyed(raw: &[u8]) -> Option<CommandFrame> {
        if check_raw_version(raw, TYPE_COMMAND, VERSION_KEYED).is_err() {
            return None;
        }
        let mut f = Self::fields(raw);
        f.controller_nonce = u32_at(raw, 40);
        Some(f)
    }
}

/// Wire bytes of a raw body with a valid CRC appended (fault injection: frames of the wrong
/// length or version that are otherwise well formed).
pub fn encode_raw_with_crc(body: &[u8], out: &mut Vec<u8>) {
    finish(body.to_vec(), out);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::auth::RigKey;

    fn sensor(seq: u32) -> SensorFrame {
        SensorFrame {
            flags: status::DRIVE_ENABLED | status::LOCKSTEP,
            seq,
            echo: seq.wrapping_add(7),
            session: 0xDEAD_BEEF,
            timestamp_us: 1_234_567_890_123,
            cart_counts: -70_000 + seq as i32,
            pendulum_counts: 91,
            ..Default::default()
        }
    }

    fn wire(frames: &[SensorFrame]) -> Vec<u8> {
        let mut out = Vec::new();
        for f in frames {
            f.encode(&mut out);
        }
        out
    }

    fn decode_stream(bytes: &[u8]) -> Vec<Result<SensorFrame, FrameError>> {
        let mut d = Deframer::new();
        let mut got = Vec::new();
        d.push(bytes, |r| got.push(r.and_then(|raw| SensorFrame::decode(&raw))));
        got
    }

    #[test]
    fn crc32_check_value() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
    }

    #[test]
    fn cobs_round_trips_all_zero_patterns_and_long_runs() {
        let cases: Vec<Vec<u8>> = vec![
            vec![],
            vec![0],
            vec![0, 0],
            vec![1, 2, 3],
            vec![0, 1, 0, 2, 0],
            (1..=254u8).collect(),
            (0..=255u8).collect(),
            (0..600).map(|i| (i % 7) as u8).collect(),
            vec![0xFF; 300],
        ];
        for raw in cases {
            let mut enc = Vec::new();
            cobs_encode(&raw, &mut enc);
            assert_eq!(*enc.last().unwrap(), 0);
            assert!(!enc[..enc.len() - 1].contains(&0), "no zero inside an encoded frame");
            assert_eq!(cobs_decode(&enc[..enc.len() - 1]).unwrap(), raw);
        }
    }

    #[test]
    fn frames_round_trip_bit_exactly() {
        let s = sensor(42);
        let mut w = Vec::new();
        s.encode(&mut w);
        let raw = cobs_decode(&w[..w.len() - 1]).unwrap();
        assert_eq!(raw.len(), SENSOR_LEN);
        assert_eq!(SensorFrame::decode(&raw).unwrap(), s);

        let c = CommandFrame {
            flags: command::ENABLE,
            seq: 9,
            echo: 8,
            sample_after_us: 950,
            current: -1.2345678901234567,
            t: 0.1 + 0.2,
            h: 1e-3,
            ..Default::default()
        };
        let mut w = Vec::new();
        c.encode(&mut w);
        let raw = cobs_decode(&w[..w.len() - 1]).unwrap();
        assert_eq!(raw.len(), COMMAND_LEN);
        let back = CommandFrame::decode(&raw).unwrap();
        assert_eq!(back.current.to_bits(), c.current.to_bits());
        assert_eq!(back.t.to_bits(), c.t.to_bits());
        assert_eq!(back, c);
    }

    #[test]
    fn errors_are_classified() {
        let body = sensor(1).body();
        // bad CRC: flip a bit of the payload
        let mut w = Vec::new();
        sensor(1).encode(&mut w);
        let mut raw = cobs_decode(&w[..w.len() - 1]).unwrap();
        raw[20] ^= 0x10;
        assert!(matches!(SensorFrame::decode(&raw), Err(FrameError::Crc { .. })));
        // wrong version, valid CRC
        let mut v2 = body.clone();
        v2[0] = 2;
        let mut w = Vec::new();
        encode_raw_with_crc(&v2, &mut w);
        let raw = cobs_decode(&w[..w.len() - 1]).unwrap();
        assert_eq!(SensorFrame::decode(&raw), Err(FrameError::Version(2)));
        // wrong length, valid CRC
        let mut long = body.clone();
        long.push(0xAA);
        let mut w = Vec::new();
        encode_raw_with_crc(&long, &mut w);
        let raw = cobs_decode(&w[..w.len() - 1]).unwrap();
        assert_eq!(SensorFrame::decode(&raw), Err(FrameError::Length { got: SENSOR_LEN + 1, expected: SENSOR_LEN }));
        // too short
        assert!(matches!(SensorFrame::decode(&[1, 2, 3]), Err(FrameError::Length { got: 3, .. })));
        // a command where a sensor frame is expected
        let mut w = Vec::new();
        CommandFrame::default().encode(&mut w);
        let raw = cobs_decode(&w[..w.len() - 1]).unwrap();
        assert_eq!(SensorFrame::decode(&raw), Err(FrameError::Type(TYPE_COMMAND)));
        // invalid COBS
        assert_eq!(cobs_decode(&[5, 1, 2]), Err(FrameError::Framing));
    }

    fn key(byte: u8) -> RigKey {
        RigKey::from_bytes(&[byte; 32], "test").unwrap()
    }

    fn raw_of(wire: &[u8]) -> Vec<u8> {
        cobs_decode(&wire[..wire.len() - 1]).unwrap()
    }

    #[test]
    fn keyed_frames_round_trip_and_carry_the_documented_layout() {
        let k = key(7);
        let s = SensorFrame { controller_nonce: 0x1122_3344, link_nonce: 0x5566_7788, ..sensor(42) };
        let mut w = Vec::new();
        s.encode_keyed(&k, &mut w);
        let raw = raw_of(&w);
        assert_eq!(raw.len(), SENSOR_KEYED_LEN);
        assert_eq!(SENSOR_KEYED_LEN, 60);
        assert_eq!(raw[0], VERSION_KEYED);
        assert_eq!(&raw[..32], &s.body()[..32].iter().enumerate().map(|(i, b)| if i == 0 { 2 } else { *b }).collect::<Vec<u8>>()[..]);
        assert_eq!(u32_at(&raw, 32), 0x1122_3344);
        assert_eq!(u32_at(&raw, 36), 0x5566_7788);
        assert_eq!(&raw[40..56], &k.tag(&raw[..40])[..]);
        assert_eq!(u32_at(&raw, 56), crc32(&raw[..56]));
        assert_eq!(SensorFrame::decode_keyed(&raw, &k).unwrap(), s);

        let c = CommandFrame { flags: command::ENABLE, seq: 3, current: 0.5, controller_nonce: 9, link_nonce: 10, ..Default::default() };
        let mut w = Vec::new();
        c.encode_keyed(&k, &mut w);
        let raw = raw_of(&w);
        assert_eq!(raw.len(), COMMAND_KEYED_LEN);
        assert_eq!(COMMAND_KEYED_LEN, 68);
        assert_eq!((u32_at(&raw, 40), u32_at(&raw, 44)), (9, 10));
        assert_eq!(CommandFrame::decode_keyed(&raw, &k).unwrap(), c);
        assert_eq!(CommandFrame::unverified_keyed(&raw).unwrap().controller_nonce, 9);
    }

    #[test]
    fn keyed_errors_are_classified() {
        let (k, other) = (key(7), key(8));
        let s = SensorFrame { controller_nonce: 1, link_nonce: 2, ..sensor(5) };
        let mut w = Vec::new();
        s.encode_keyed(&k, &mut w);
        let raw = raw_of(&w);
        // another key: intact frame, tag fails
        assert_eq!(SensorFrame::decode_keyed(&raw, &other), Err(FrameError::Tag));
        // a forged field with the CRC recomputed: tag fails
        let mut forged = raw[..raw.len() - 4].to_vec();
        forged[24] ^= 0x40;
        let mut w = Vec::new();
        encode_raw_with_crc(&forged, &mut w);
        assert_eq!(SensorFrame::decode_keyed(&raw_of(&w), &k), Err(FrameError::Tag));
        // a damaged byte: CRC error, not an authentication failure
        let mut damaged = raw.clone();
        damaged[24] ^= 0x40;
        assert!(matches!(SensorFrame::decode_keyed(&damaged, &k), Err(FrameError::Crc { .. })));
        // an unkeyed frame on a keyed link, and the reverse: version errors
        let mut w = Vec::new();
        sensor(5).encode(&mut w);
        assert_eq!(SensorFrame::decode_keyed(&raw_of(&w), &k), Err(FrameError::Version(1)));
        assert_eq!(SensorFrame::decode(&raw), Err(FrameError::Version(2)));
    }

    #[test]
    fn stream_resynchronises_after_a_dropped_byte() {
        let frames: Vec<SensorFrame> = (0..5).map(sensor).collect();
        let bytes = wire(&frames);
        let frame_len = bytes.len() / 5;
        // drop every possible single byte of frame 2 (including its delimiter)
        for drop in 0..frame_len {
            let mut damaged = bytes.clone();
            damaged.remove(2 * frame_len + drop);
            let got = decode_stream(&damaged);
            let good: Vec<SensorFrame> = got.iter().filter_map(|r| r.clone().ok()).collect();
            let errors = got.iter().filter(|r| r.is_err()).count();
            if drop == frame_len - 1 {
                // the delimiter of frame 2 is lost: frames 2 and 3 merge into one bad block
                assert_eq!(good, vec![frames[0], frames[1], frames[4]], "drop {drop}");
            } else {
                assert_eq!(good, vec![frames[0], frames[1], frames[3], frames[4]], "drop {drop}");
            }
            assert_eq!(errors, 1, "drop {drop}: exactly one damaged block, got {got:?}");
        }
    }

    #[test]
    fn stream_resynchronises_after_garbage_and_a_flipped_byte() {
        let frames: Vec<SensorFrame> = (0..3).map(sensor).collect();
        let mut bytes = vec![0x13, 0x37, 0xFF, 0x00]; // line noise before the first frame
        bytes.extend(wire(&frames));
        let len = wire(&frames[..1]).len();
        let i = 4 + len + 5;
        bytes[i] = if bytes[i] == 0x5A { 0x3C } else { 0x5A }; // damage frame 1 (never to a 0x00)
        let got = decode_stream(&bytes);
        let good: Vec<SensorFrame> = got.iter().filter_map(|r| r.clone().ok()).collect();
        assert_eq!(good, vec![frames[0], frames[2]]);
        assert_eq!(got.iter().filter(|r| r.is_err()).count(), 2);
    }

    #[test]
    fn overlong_stream_is_reported_once_then_resyncs() {
        let mut bytes = vec![0x55; 500];
        bytes.push(0);
        bytes.extend(wire(&[sensor(3)]));
        let got = decode_stream(&bytes);
        assert!(matches!(got[0], Err(FrameError::Overlong(500))), "{got:?}");
        assert_eq!(got[1], Ok(sensor(3)));
        assert_eq!(got.len(), 2);
    }

    #[test]
    fn split_delivery_byte_by_byte() {
        let frames: Vec<SensorFrame> = (10..13).map(sensor).collect();
        let bytes = wire(&frames);
        let mut d = Deframer::new();
        let mut got = Vec::new();
        for b in bytes {
            d.push(&[b], |r| got.push(SensorFrame::decode(&r.unwrap()).unwrap()));
        }
        assert_eq!(got, frames);
    }
}
