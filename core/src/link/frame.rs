//! Frames: a message as bytes on the wire and back (the layout is in the module docs of
//! [`crate::link`]). postcard serialises, its COBS flavour frames, its `CobsAccumulator`
//! collects frames from a byte stream.

use super::message::Message;
use super::PROTOCOL_VERSION;
use crate::container::CRC32;
use crate::motion::RequestError;
use postcard::accumulator::{CobsAccumulator, FeedResult};

/// Longest frame, delimiter included. The largest message, a request with
/// [`crate::motion::MAX_AGENTS`] agents and every option present, takes 569 bytes (a test
/// checks it); the rest is headroom for fields a later version may add.
pub const MAX_FRAME_LEN: usize = 640;

/// Longest body + CRC (the block's byte string).
const MAX_INNER_LEN: usize = MAX_FRAME_LEN - 8;

/// Bytes of the CRC after the body.
const CRC_LEN: usize = 4;

/// Why bytes were not a message.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum LinkError {
    /// A frame longer than [`MAX_FRAME_LEN`] (it is skipped up to the next delimiter).
    Oversized,
    /// Not valid COBS, or its byte string is cut short or overlong: a frame that lost or
    /// gained bytes on the way.
    BadFrame,
    /// Shorter than a body and its CRC.
    Truncated,
    /// The CRC does not match the body.
    Crc {
        /// The CRC the frame carries.
        found: u32,
        /// The CRC of the body as received.
        computed: u32,
    },
    /// A protocol version this code does not speak.
    UnknownVersion(u16),
    /// An unknown message or enum tag (or more agents than a request holds).
    UnknownTag,
    /// The body does not decode as a message (bad varint, bool or option byte, short), or
    /// bytes follow the message.
    Malformed,
    /// A request with a value out of range (which field, which agent).
    OutOfRange(RequestError),
    /// A response with a non-finite waypoint or an unknown behaviour bin.
    BadResponse,
    /// The output buffer is too small for the frame.
    BufferTooSmall,
}

impl core::error::Error for LinkError {}

impl core::fmt::Display for LinkError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            LinkError::Oversized => write!(f, "frame longer than {MAX_FRAME_LEN} bytes"),
            LinkError::BadFrame => write!(f, "frame is not valid COBS or its length is wrong"),
            LinkError::Truncated => write!(f, "frame shorter than a message and its CRC"),
            LinkError::Crc { found, computed } => {
                write!(
                    f,
                    "CRC {found:#010x} does not match the body's {computed:#010x}"
                )
            }
            LinkError::UnknownVersion(v) => write!(
                f,
                "protocol version {v}, this side speaks {PROTOCOL_VERSION}"
            ),
            LinkError::UnknownTag => write!(f, "unknown message or enum tag"),
            LinkError::Malformed => write!(f, "the body does not decode as one message"),
            LinkError::OutOfRange(e) => write!(f, "request out of range: {e}"),
            LinkError::BadResponse => write!(f, "response with a non-finite waypoint or bad bin"),
            LinkError::BufferTooSmall => write!(f, "output buffer too small for the frame"),
        }
    }
}

/// Writes `message` as one frame into `out` (at least [`MAX_FRAME_LEN`] bytes suffice) and
/// returns the frame, delimiter included.
pub fn encode<'o>(message: &Message, out: &'o mut [u8]) -> Result<&'o [u8], LinkError> {
    let mut inner = [0u8; MAX_INNER_LEN];
    let body_len = postcard::to_slice(&(PROTOCOL_VERSION, message), &mut inner)
        .map_err(|_| LinkError::BufferTooSmall)?
        .len();
    let crc = CRC32.checksum(inner.get(..body_len).unwrap_or(&[]));
    let inner_len = body_len + CRC_LEN;
    inner
        .get_mut(body_len..inner_len)
        .ok_or(LinkError::BufferTooSmall)?
        .copy_from_slice(&crc.to_le_bytes());
    let block: &[u8] = inner.get(..inner_len).unwrap_or(&[]);
    let frame = postcard::to_slice_cobs(block, out).map_err(|_| LinkError::BufferTooSmall)?;
    if frame.len() > MAX_FRAME_LEN {
        return Err(LinkError::Oversized);
    }
    Ok(frame)
}

/// Reads the block's byte string: checks the CRC, the version, the message, and its ranges.
fn decode_inner(inner: &[u8]) -> Result<Message, LinkError> {
    let body_len = inner
        .len()
        .checked_sub(CRC_LEN)
        .ok_or(LinkError::Truncated)?;
    let (body, crc) = inner.split_at(body_len);
    let found = match crc {
        [a, b, c, d] => u32::from_le_bytes([*a, *b, *c, *d]),
        _ => return Err(LinkError::Truncated),
    };
    let computed = CRC32.checksum(body);
    if found != computed {
        return Err(LinkError::Crc { found, computed });
    }
    let (version, rest): (u16, &[u8]) =
        postcard::take_from_bytes(body).map_err(|_| LinkError::Malformed)?;
    if version != PROTOCOL_VERSION {
        return Err(LinkError::UnknownVersion(version));
    }
    let (message, rest): (Message, &[u8]) =
        postcard::take_from_bytes(rest).map_err(|e| match e {
            // serde's derives report an unknown variant index (and heapless a list over
            // its capacity) as a custom error.
            postcard::Error::DeserializeBadEnum | postcard::Error::SerdeDeCustom => {
                LinkError::UnknownTag
            }
            _ => LinkError::Malformed,
        })?;
    if !rest.is_empty() {
        return Err(LinkError::Malformed);
    }
    check_ranges(&message)?;
    Ok(message)
}

/// Requests and responses must hold values the other side can use.
fn check_ranges(message: &Message) -> Result<(), LinkError> {
    match message {
        Message::Request(r) => r
            .motion_request()
            .map(|_| ())
            .map_err(LinkError::OutOfRange),
        Message::Response(r) if !r.is_valid() => Err(LinkError::BadResponse),
        _ => Ok(()),
    }
}

/// Collects frames from a byte stream that may lose, corrupt or add bytes. Feed it what the
/// link delivered, in any pieces; each call hands back at most one message or error and the
/// bytes it has not looked at yet.
pub struct Decoder {
    frames: CobsAccumulator<MAX_FRAME_LEN>,
    /// Bytes of the current frame have arrived (so a zero ends a frame, not an idle gap).
    pending: bool,
    /// The current frame overflowed: drop bytes up to its delimiter.
    skipping: bool,
}

impl Default for Decoder {
    fn default() -> Self {
        Decoder::new()
    }
}

impl Decoder {
    /// A decoder waiting for the first frame.
    pub const fn new() -> Decoder {
        Decoder {
            frames: CobsAccumulator::new(),
            pending: false,
            skipping: false,
        }
    }

    /// Takes bytes until a frame ends (or `bytes` does): returns that frame's message or
    /// error, if one ended, and the bytes after it. Call again with the rest until it is
    /// empty.
    pub fn feed<'a>(&mut self, bytes: &'a [u8]) -> (Option<Result<Message, LinkError>>, &'a [u8]) {
        let mut bytes = bytes;
        if self.skipping {
            match bytes.iter().position(|b| *b == 0) {
                Some(at) => {
                    self.skipping = false;
                    bytes = bytes.get(at + 1..).unwrap_or(&[]);
                }
                None => return (None, &[]),
            }
        }
        if !self.pending {
            // Zeros between frames are idle line, not empty frames.
            let start = bytes.iter().position(|b| *b != 0).unwrap_or(bytes.len());
            bytes = bytes.get(start..).unwrap_or(&[]);
        }
        if bytes.is_empty() {
            return (None, bytes);
        }
        let ends = bytes.contains(&0);
        let result = match self.frames.feed_ref::<&[u8]>(bytes) {
            FeedResult::Consumed => {
                self.pending = true;
                return (None, &[]);
            }
            FeedResult::OverFull(rest) => {
                // Without a delimiter in these bytes the frame goes on: skip to its end.
                self.skipping = !ends;
                (Err(LinkError::Oversized), rest)
            }
            FeedResult::DeserError(rest) => (Err(LinkError::BadFrame), rest),
            FeedResult::Success { data, remaining } => {
                let inner: &[u8] = data;
                let message = if inner.len() > MAX_INNER_LEN {
                    Err(LinkError::Oversized)
                } else {
                    decode_inner(inner)
                };
                (message, remaining)
            }
        };
        self.pending = false;
        (Some(result.0), result.1)
    }
}
