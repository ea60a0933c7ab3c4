//! Wire protocol between the reconf controller firmware and the host.
//!
//! # Frame format
//!
//! ```text
//! 0x00 | COBS( version:u8 | postcard(message) | crc32c(version | message):u32 LE ) | 0x00
//! ```
//!
//! * `0x00` delimits frames; COBS guarantees no `0x00` inside a frame. The leading delimiter
//!   lets the first frame after line noise survive.
//! * `version` is [`PROTOCOL_VERSION`]; a frame of another version is dropped and counted.
//! * The CRC is CRC-32C (Castagnoli) over version and message bytes.
//! * [`FrameDecoder`] takes any byte stream, one byte at a time: bad frames are counted and
//!   dropped, it resynchronises at the next delimiter and never panics.
//!
//! # Units
//!
//! | quantity | unit |
//! |---|---|
//! | tendon displacement | m (`_m`) |
//! | speed | m/s (`_m_s`) |
//! | angle | rad (`_rad`) |
//! | time | as named: `_ms`, `_s`, `_us` |
//! | energy | J (`_j`) |
//! | temperature | degrees Celsius (`_c`) |
//!
//! Numbers are `f32`: the firmware's precision.
#![cfg_attr(not(test), no_std)]

pub mod cobs;
mod frame;
mod message;

pub use frame::{DecoderStats, FrameDecoder, FrameError, encode, encode_to_array};
pub use message::*;

/// Version byte at the start of every frame. Bump it on any incompatible message change.
pub const PROTOCOL_VERSION: u8 = 4;

/// Largest serialised message (version byte, postcard body and CRC), in bytes.
pub const MAX_RAW_LEN: usize = 320;

/// Largest frame on the wire, both delimiters included.
pub const MAX_FRAME_LEN: usize = cobs::max_encoded_len(MAX_RAW_LEN) + 2;
