//! RT-2 / DriveLM-Agent style trajectory tokens: each waypoint coordinate becomes one of
//! 256 (by default) uniform bins per axis; a trajectory is `SOT x0 y0 x1 y1 ... EOT`.

mod axis;
mod layout;

pub use axis::{AxisBins, AxisError, Binned, MAX_BINS};
pub use layout::{TokenKind, TokenLayout};

use crate::geom::Vec2;
use crate::trajectory::{Axis, Trajectory};

/// Default number of bins per axis (RT-2).
pub const DEFAULT_BINS: u16 = 256;

/// Why a token sequence is not a trajectory, or a tokenizer table is invalid.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum TokenError {
    /// The sequence is empty.
    Empty,
    /// The first token is not SOT.
    MissingSot {
        /// The id found instead.
        found: u32,
    },
    /// No EOT follows the bin tokens.
    MissingEot,
    /// The number of bin tokens between SOT and EOT is not `2 x N`.
    WrongLength {
        /// Bin tokens required (2 per waypoint).
        expected: usize,
        /// Bin tokens found.
        found: usize,
    },
    /// A bin of the other axis where this axis was due (x and y alternate, x first).
    WrongAxis {
        /// Position in the sequence.
        index: usize,
        /// The id found.
        id: u32,
        /// The axis that was due.
        expected: Axis,
    },
    /// A second SOT inside the sequence.
    UnexpectedSot {
        /// Position in the sequence.
        index: usize,
    },
    /// An id outside the trajectory vocabulary.
    OutOfVocabulary {
        /// Position in the sequence.
        index: usize,
        /// The id found.
        id: u32,
    },
    /// Tokens after EOT.
    TrailingTokens {
        /// Position of the first one.
        index: usize,
    },
    /// The output buffer cannot hold the sequence.
    BufferTooSmall {
        /// Length needed.
        needed: usize,
    },
    /// The tokenizer's ids would not fit in `u32`.
    OffsetOverflow,
    /// An axis table is invalid.
    Axis(AxisError),
}

impl core::error::Error for TokenError {}

impl core::fmt::Display for TokenError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        use TokenError::*;
        match *self {
            Empty => f.write_str("empty token sequence"),
            MissingSot { found } => write!(f, "token 0: expected SOT, found id {found}"),
            MissingEot => f.write_str("no EOT after the bin tokens"),
            WrongLength { expected, found } => {
                write!(
                    f,
                    "expected {expected} bin tokens between SOT and EOT, found {found}"
                )
            }
            WrongAxis {
                index,
                id,
                expected,
            } => {
                write!(f, "token {index}: id {id} is not a {expected:?} bin")
            }
            UnexpectedSot { index } => write!(f, "token {index}: SOT inside the sequence"),
            OutOfVocabulary { index, id } => {
                write!(f, "token {index}: id {id} is not a trajectory token")
            }
            TrailingTokens { index } => write!(f, "token {index}: tokens after EOT"),
            BufferTooSmall { needed } => write!(f, "output buffer needs {needed} tokens"),
            OffsetOverflow => f.write_str("token offset plus vocabulary exceeds u32"),
            Axis(e) => write!(f, "{e}"),
        }
    }
}

impl From<AxisError> for TokenError {
    fn from(e: AxisError) -> Self {
        TokenError::Axis(e)
    }
}

/// Which values an encoding had to clamp into the tokenizer's range.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ClampReport {
    /// Number of clamped coordinates.
    pub count: u16,
    /// The first clamped coordinate: waypoint index and axis.
    pub first: Option<(u8, Axis)>,
}

impl ClampReport {
    /// No value was clamped.
    pub fn is_clean(&self) -> bool {
        self.count == 0
    }

    fn note(&mut self, index: usize, axis: Axis) {
        if self.first.is_none() {
            self.first = Some((u8::try_from(index).unwrap_or(u8::MAX), axis));
        }
        self.count = self.count.saturating_add(1);
    }
}

/// A tokenized trajectory: the bin of each coordinate plus what was clamped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct EncodedTrajectory<const N: usize> {
    /// `[x_bin, y_bin]` per waypoint.
    pub bins: [[u16; 2]; N],
    /// Values outside the range.
    pub clamped: ClampReport,
    layout: TokenLayout,
}

impl<const N: usize> EncodedTrajectory<N> {
    /// Length of the token sequence: SOT, 2 per waypoint, EOT.
    pub const TOKEN_COUNT: usize = 2 * N + 2;

    /// The token ids, SOT first and EOT last.
    pub fn tokens(&self) -> impl Iterator<Item = u32> + '_ {
        let l = self.layout;
        core::iter::once(l.sot())
            .chain(
                self.bins
                    .iter()
                    .flat_map(move |[x, y]| [l.x_token(*x), l.y_token(*y)]),
            )
            .chain(core::iter::once(l.eot()))
    }

    /// Writes the token ids into `out` and returns how many were written.
    pub fn write_tokens(&self, out: &mut [u32]) -> Result<usize, TokenError> {
        if out.len() < Self::TOKEN_COUNT {
            return Err(TokenError::BufferTooSmall {
                needed: Self::TOKEN_COUNT,
            });
        }
        for (slot, id) in out.iter_mut().zip(self.tokens()) {
            *slot = id;
        }
        Ok(Self::TOKEN_COUNT)
    }
}

/// Bins per axis over ranges taken from training statistics, and where the tokens sit in
/// the model's vocabulary. Pure data: serialisable, and stored in model containers.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(try_from = "TokenizerRaw"))]
pub struct TrajectoryTokenizer {
    x: AxisBins,
    y: AxisBins,
    offset: u32,
}

#[cfg(feature = "serde")]
#[derive(serde::Deserialize)]
struct TokenizerRaw {
    x: AxisBins,
    y: AxisBins,
    offset: u32,
}

#[cfg(feature = "serde")]
impl TryFrom<TokenizerRaw> for TrajectoryTokenizer {
    type Error = TokenError;
    fn try_from(r: TokenizerRaw) -> Result<Self, TokenError> {
        TrajectoryTokenizer::new(r.x, r.y, r.offset)
    }
}

impl Default for TrajectoryTokenizer {
    fn default() -> Self {
        TrajectoryTokenizer::DEFAULT
    }
}

impl TrajectoryTokenizer {
    /// 256 bins per axis, x over [-16, 16] m and y over [-4, 64] m (3 s up to ~75 km/h), ids
    /// from 0. Real models fit ranges to their training data with [`AxisBins::fit`].
    pub const DEFAULT: TrajectoryTokenizer = TrajectoryTokenizer {
        x: AxisBins::DEFAULT_X,
        y: AxisBins::DEFAULT_Y,
        offset: 0,
    };

    /// A tokenizer whose ids start at `offset`.
    pub fn new(x: AxisBins, y: AxisBins, offset: u32) -> Result<Self, TokenError> {
        let layout = TokenLayout {
            offset,
            x_bins: x.bins(),
            y_bins: y.bins(),
        };
        offset
            .checked_add(layout.len())
            .ok_or(TokenError::OffsetOverflow)?;
        Ok(TrajectoryTokenizer { x, y, offset })
    }

    /// The lateral axis table.
    pub fn x_axis(&self) -> &AxisBins {
        &self.x
    }

    /// The longitudinal axis table.
    pub fn y_axis(&self) -> &AxisBins {
        &self.y
    }

    /// Where the ids sit.
    pub fn layout(&self) -> TokenLayout {
        TokenLayout {
            offset: self.offset,
            x_bins: self.x.bins(),
            y_bins: self.y.bins(),
        }
    }

    /// Bins of every coordinate; values outside the ranges are clamped and reported.
    pub fn encode<const N: usize>(&self, t: &Trajectory<N>) -> EncodedTrajectory<N> {
        let mut bins = [[0u16; 2]; N];
        let mut clamped = ClampReport::default();
        for (i, (slot, p)) in bins.iter_mut().zip(t.points()).enumerate() {
            let bx = self.x.encode(p.x);
            let by = self.y.encode(p.y);
            if bx.clamped {
                clamped.note(i, Axis::X);
            }
            if by.clamped {
                clamped.note(i, Axis::Y);
            }
            *slot = [bx.bin, by.bin];
        }
        EncodedTrajectory {
            bins,
            clamped,
            layout: self.layout(),
        }
    }

    /// The trajectory of bin centres for `bins` (`[x_bin, y_bin]` per waypoint).
    pub fn decode_bins<const N: usize>(&self, bins: &[[u16; 2]; N]) -> Trajectory<N> {
        let mut points = [Vec2::ZERO; N];
        for (p, [bx, by]) in points.iter_mut().zip(bins) {
            *p = Vec2::new(self.x.centre(*bx), self.y.centre(*by));
        }
        // Bin centres lie inside validated ranges, which lie inside the coordinate bound.
        Trajectory::from_valid_points(points)
    }

    /// Validates a token sequence (SOT, exactly `2 x N` alternating x/y bin tokens, EOT,
    /// nothing after) and returns the trajectory of bin centres.
    pub fn decode<const N: usize>(&self, tokens: &[u32]) -> Result<Trajectory<N>, TokenError> {
        let layout = self.layout();
        let first = *tokens.first().ok_or(TokenError::Empty)?;
        if first != layout.sot() {
            return Err(TokenError::MissingSot { found: first });
        }
        let mut bins = [[0u16; 2]; N];
        let mut count = 0usize;
        let mut eot_at = None;
        for (index, &id) in tokens.iter().enumerate().skip(1) {
            let due = if count.is_multiple_of(2) {
                Axis::X
            } else {
                Axis::Y
            };
            let bin = match (layout.classify(id), due) {
                (TokenKind::Eot, _) => {
                    eot_at = Some(index);
                    break;
                }
                (TokenKind::X(b), Axis::X) | (TokenKind::Y(b), Axis::Y) => b,
                (TokenKind::X(_), Axis::Y) | (TokenKind::Y(_), Axis::X) => {
                    return Err(TokenError::WrongAxis {
                        index,
                        id,
                        expected: due,
                    })
                }
                (TokenKind::Sot, _) => return Err(TokenError::UnexpectedSot { index }),
                (TokenKind::Foreign, _) => return Err(TokenError::OutOfVocabulary { index, id }),
            };
            if let Some(slot) = bins.get_mut(count / 2).and_then(|w| w.get_mut(count % 2)) {
                *slot = bin;
            }
            count += 1;
        }
        let eot_at = eot_at.ok_or(TokenError::MissingEot)?;
        if count != 2 * N {
            return Err(TokenError::WrongLength {
                expected: 2 * N,
                found: count,
            });
        }
        if eot_at + 1 != tokens.len() {
            return Err(TokenError::TrailingTokens { index: eot_at + 1 });
        }
        Ok(self.decode_bins(&bins))
    }
}

impl AxisBins {
    /// Default lateral range: [-16, 16] m in 256 bins (0.125 m).
    pub const DEFAULT_X: AxisBins = AxisBins::from_parts_unchecked(-16.0, 16.0, DEFAULT_BINS);
    /// Default longitudinal range: [-4, 64] m in 256 bins (0.265625 m).
    pub const DEFAULT_Y: AxisBins = AxisBins::from_parts_unchecked(-4.0, 64.0, DEFAULT_BINS);
}

#[cfg(test)]
mod tests;
