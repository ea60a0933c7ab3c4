//! Framing: encoder and the resynchronising byte-stream decoder.

use core::marker::PhantomData;

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::{MAX_FRAME_LEN, MAX_RAW_LEN, PROTOCOL_VERSION, cobs};

const CRC32C: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISCSI);
const CRC_LEN: usize = 4;
const ENCODED_MAX: usize = cobs::max_encoded_len(MAX_RAW_LEN);

/// Why a frame was not produced or was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameError {
    /// The COBS block structure is broken.
    Cobs,
    /// Shorter than a version byte and a CRC.
    TooShort,
    /// Another protocol version.
    Version {
        /// The frame's version byte.
        found: u8,
    },
    /// CRC mismatch.
    Crc,
    /// CRC fine but the bytes are not a message of the expected type.
    Decode,
    /// More bytes than the longest frame before a delimiter.
    Overflow,
    /// Encoding: the message or the output buffer is too large.
    TooLarge,
}

impl core::fmt::Display for FrameError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            FrameError::Cobs => f.write_str("malformed COBS framing"),
            FrameError::TooShort => f.write_str("frame too short"),
            FrameError::Version { found } => {
                write!(f, "protocol version {found}, expected {PROTOCOL_VERSION}")
            }
            FrameError::Crc => f.write_str("CRC mismatch"),
            FrameError::Decode => f.write_str("undecodable message"),
            FrameError::Overflow => f.write_str("frame longer than the maximum"),
            FrameError::TooLarge => f.write_str("message does not fit a frame"),
        }
    }
}

/// Encodes `message` as one frame (both delimiters included) into `out`; returns its length.
pub fn encode<M: Serialize>(message: &M, out: &mut [u8]) -> Result<usize, FrameError> {
    let mut raw = [0u8; MAX_RAW_LEN];
    raw[0] = PROTOCOL_VERSION;
    let body_len =
        postcard::to_slice(message, &mut raw[1..MAX_RAW_LEN - CRC_LEN]).map_err(|_| FrameError::TooLarge)?.len();
    let crc_at = 1 + body_len;
    let crc = CRC32C.checksum(&raw[..crc_at]);
    raw[crc_at..crc_at + CRC_LEN].copy_from_slice(&crc.to_le_bytes());
    let raw_len = crc_at + CRC_LEN;
    let (first, rest) = out.split_first_mut().ok_or(FrameError::TooLarge)?;
    *first = 0;
    let n = cobs::encode(&raw[..raw_len], rest).ok_or(FrameError::TooLarge)?;
    *rest.get_mut(n).ok_or(FrameError::TooLarge)? = 0;
    Ok(n + 2)
}

/// [`encode`] into a fresh array; returns the array and the frame length.
pub fn encode_to_array<M: Serialize>(message: &M) -> Result<([u8; MAX_FRAME_LEN], usize), FrameError> {
    let mut out = [0u8; MAX_FRAME_LEN];
    let n = encode(message, &mut out)?;
    Ok((out, n))
}

/// Counters kept by a [`FrameDecoder`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DecoderStats {
    /// Frames decoded.
    pub frames_ok: u32,
    /// Frames dropped, for any reason.
    pub frames_bad: u32,
    /// Of those, CRC mismatches.
    pub crc_errors: u32,
    /// Of those, frames of another protocol version.
    pub version_errors: u32,
    /// Of those, over-long frames.
    pub overflows: u32,
}

/// Byte-at-a-time decoder for messages of type `M`. Survives any input: a bad frame is
/// counted and dropped and decoding resumes after the next `0x00`.
pub struct FrameDecoder<M> {
    buf: [u8; ENCODED_MAX],
    len: usize,
    overflowed: bool,
    stats: DecoderStats,
    _message: PhantomData<fn() -> M>,
}

impl<M> core::fmt::Debug for FrameDecoder<M> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("FrameDecoder")
            .field("buffered", &self.len)
            .field("overflowed", &self.overflowed)
            .field("stats", &self.stats)
            .finish()
    }
}

impl<M> Default for FrameDecoder<M> {
    fn default() -> Self {
        Self { buf: [0; ENCODED_MAX], len: 0, overflowed: false, stats: DecoderStats::default(), _message: PhantomData }
    }
}

impl<M: DeserializeOwned> FrameDecoder<M> {
    /// Counters so far.
    pub fn stats(&self) -> DecoderStats {
        self.stats
    }

    /// Forgets a partly received frame (e.g. after reopening the port).
    pub fn reset(&mut self) {
        self.len = 0;
        self.overflowed = false;
    }

    /// Feeds one byte; returns a message or an error when this byte ended a frame.
    pub fn push(&mut self, byte: u8) -> Option<Result<M, FrameError>> {
        if byte != 0 {
            if let Some(slot) = self.buf.get_mut(self.len) {
                *slot = byte;
                self.len += 1;
            } else {
                self.overflowed = true;
            }
            return None;
        }
        let result = if self.overflowed {
            Some(Err(FrameError::Overflow))
        } else if self.len == 0 {
            None
        } else {
            Some(decode_raw(&self.buf[..self.len]))
        };
        self.reset();
        match &result {
            Some(Ok(_)) => self.stats.frames_ok = self.stats.frames_ok.wrapping_add(1),
            Some(Err(e)) => {
                let s = &mut self.stats;
                s.frames_bad = s.frames_bad.wrapping_add(1);
                match e {
                    FrameError::Crc => s.crc_errors = s.crc_errors.wrapping_add(1),
                    FrameError::Version { .. } => {
                        s.version_errors = s.version_errors.wrapping_add(1);
                    }
                    FrameError::Overflow => s.overflows = s.overflows.wrapping_add(1),
                    _ => {}
                }
            }
            None => {}
        }
        result
    }
}

fn decode_raw<M: DeserializeOwned>(encoded: &[u8]) -> Result<M, FrameError> {
    let mut raw = [0u8; MAX_RAW_LEN];
    let n = cobs::decode(encoded, &mut raw).ok_or(FrameError::Cobs)?;
    if n < 1 + CRC_LEN {
        return Err(FrameError::TooShort);
    }
    let (data, crc_bytes) = raw[..n].split_at(n - CRC_LEN);
    let mut crc = [0u8; CRC_LEN];
    crc.copy_from_slice(crc_bytes);
    if CRC32C.checksum(data) != u32::from_le_bytes(crc) {
        return Err(FrameError::Crc);
    }
    if data[0] != PROTOCOL_VERSION {
        return Err(FrameError::Version { found: data[0] });
    }
    match postcard::take_from_bytes::<M>(&data[1..]) {
        Ok((message, [])) => Ok(message),
        _ => Err(FrameError::Decode),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Command, DeviceMessage, Request};

    fn feed<M: DeserializeOwned>(dec: &mut FrameDecoder<M>, bytes: &[u8]) -> Vec<Result<M, FrameError>> {
        bytes.iter().filter_map(|&b| dec.push(b)).collect()
    }

    #[test]
    fn request_round_trip() {
        let req = Request { seq: 7, command: Command::MotorMove { channel: 2, position_m: 0.012, speed_m_s: 0.0186 } };
        let (buf, n) = encode_to_array(&req).expect("fits");
        assert_eq!(buf[0], 0);
        assert_eq!(buf[n - 1], 0);
        let mut dec = FrameDecoder::<Request>::default();
        assert_eq!(feed(&mut dec, &buf[..n]), vec![Ok(req)]);
        assert_eq!(dec.stats().frames_ok, 1);
    }

    #[test]
    fn wrong_type_and_version_and_crc_are_counted() {
        let req = Request { seq: 1, command: Command::Heartbeat };
        let (mut buf, n) = encode_to_array(&req).expect("fits");
        let mut dec = FrameDecoder::<DeviceMessage>::default();
        // A Request's bytes are no valid DeviceMessage of the same length.
        let out = feed(&mut dec, &buf[..n]);
        assert_eq!(out.len(), 1);
        assert!(out[0].is_err());
        // Flip a payload byte: CRC error.
        buf[3] ^= 0x40;
        if buf[3] == 0 {
            buf[3] = 0x40;
        }
        let mut dec = FrameDecoder::<Request>::default();
        assert_eq!(feed(&mut dec, &buf[..n]), vec![Err(FrameError::Crc)]);
        assert_eq!(dec.stats().crc_errors, 1);
    }

    #[test]
    fn other_version_is_rejected() {
        let mut raw = [0u8; 16];
        raw[0] = PROTOCOL_VERSION + 1;
        raw[1] = 1; // Command::Heartbeat variant index after seq varint... any body
        let crc = CRC32C.checksum(&raw[..2]).to_le_bytes();
        raw[2..6].copy_from_slice(&crc);
        let mut enc = [0u8; 32];
        let k = cobs::encode(&raw[..6], &mut enc[1..]).expect("room");
        let mut dec = FrameDecoder::<Request>::default();
        let out = feed(&mut dec, &enc[..k + 2]);
        assert_eq!(out, vec![Err(FrameError::Version { found: PROTOCOL_VERSION + 1 })]);
    }

    #[test]
    fn overflow_then_resync() {
        let mut dec = FrameDecoder::<Request>::default();
        let junk = [0x55u8; MAX_FRAME_LEN * 2];
        assert!(feed(&mut dec, &junk).is_empty());
        let req = Request { seq: 9, command: Command::Arm };
        let (buf, n) = encode_to_array(&req).expect("fits");
        // The frame's leading delimiter ends the overlong junk.
        assert_eq!(feed(&mut dec, &buf[..n]), vec![Err(FrameError::Overflow), Ok(req)]);
        assert_eq!(dec.stats().overflows, 1);
    }
}
