//! The link between the host and the onboard motion module: the messages they exchange and
//! how a message travels as bytes over a serial line (feature `link`).
//!
//! # Wire format (protocol version 2)
//!
//! Each message travels as one frame, built from the inside out:
//!
//! ```text
//! body   = postcard(version: u16, message: Message)
//! inner  = body ++ CRC-32(body), the CRC little-endian (CRC-32/ISO-HDLC, as containers use)
//! block  = postcard(inner as a byte string) = varint(len(inner)) ++ inner
//! frame  = COBS(block) ++ 0x00
//! ```
//!
//! postcard writes integers as LEB128 varints (u16 and u32 alike), `f32` as 4 little-endian
//! bytes, `Option` as a 0 / 1 byte before the value, an enum as the varint of its variant
//! index, a fixed-size array as its elements, and a `heapless::Vec` as a varint length and its
//! elements. COBS (Consistent Overhead Byte Stuffing) removes every zero from the block, so
//! 0x00 only ever ends a frame: a receiver that lost bytes waits for the next zero and is in
//! step again. The byte-string layer lets postcard's `CobsAccumulator` hand over the block's
//! raw bytes, so the CRC is checked over exactly the bytes that were sent, before anything is
//! read from them.
//!
//! The decoder ([`Decoder`]) reads bytes from an untrusted link. A frame that is too long,
//! not valid COBS, fails its CRC, carries another protocol version, an unknown message tag,
//! trailing bytes or values out of range is rejected with a typed [`LinkError`], and decoding
//! goes on with the next frame. Empty frames (two zeros in a row) are ignored, so a sender may
//! send a zero first to flush a half-received frame.
//!
//! Unlike the rest of the core, the decoder is not yet covered by the panic audit: postcard's
//! accumulator and COBS decoding keep bounds checks the optimiser cannot remove (they cannot
//! fail, by those functions' own checks, but the audit image does not link with them).
//!
//! - [`message`]: the messages (hello / version, request, response, error, status, configure);
//!
//! Version 2 added `Configure` (and the lock flag of `ModuleStatus`).
//! - [`frame`]: encoding and the resynchronising decoder.

pub mod frame;
pub mod message;

pub use frame::{encode, Decoder, LinkError, MAX_FRAME_LEN};
pub use message::{
    ErrorCode, ErrorReply, LightAhead, LinkRequest, LinkResponse, Message, ModuleConfig,
    ModuleInfo, ModuleStatus, LIGHT_GREEN, LIGHT_RED, LIGHT_STOP_SIGN, LIGHT_YELLOW,
};

/// The protocol version this code speaks; frames of any other version are refused.
pub const PROTOCOL_VERSION: u16 = 2;

#[cfg(test)]
mod tests;
