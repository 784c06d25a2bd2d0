//! Where the trajectory tokens live in a (possibly larger) vocabulary.

/// Token ids of the trajectory vocabulary, starting at `offset`:
/// `offset` = start of trajectory (SOT), `offset + 1` = end of trajectory (EOT), then the
/// `x_bins` lateral bins, then the `y_bins` longitudinal bins. Keeping the axes apart lets a
/// decoder know which axis a token belongs to without counting positions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct TokenLayout {
    /// Id of the first trajectory token (SOT) in the full vocabulary.
    pub offset: u32,
    /// Number of lateral bins.
    pub x_bins: u16,
    /// Number of longitudinal bins.
    pub y_bins: u16,
}

/// What a token id means in a [`TokenLayout`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum TokenKind {
    /// Start of trajectory.
    Sot,
    /// End of trajectory.
    Eot,
    /// A lateral bin.
    X(u16),
    /// A longitudinal bin.
    Y(u16),
    /// Not a trajectory token.
    Foreign,
}

impl TokenLayout {
    /// Number of ids the layout occupies.
    pub const fn len(&self) -> u32 {
        2 + self.x_bins as u32 + self.y_bins as u32
    }

    /// Always false: a layout holds at least SOT and EOT.
    pub const fn is_empty(&self) -> bool {
        false
    }

    /// The start-of-trajectory id.
    pub const fn sot(&self) -> u32 {
        self.offset
    }

    /// The end-of-trajectory id.
    pub const fn eot(&self) -> u32 {
        self.offset.saturating_add(1)
    }

    /// Id of lateral bin `bin`.
    pub const fn x_token(&self, bin: u16) -> u32 {
        self.offset.saturating_add(2 + bin as u32)
    }

    /// Id of longitudinal bin `bin`.
    pub const fn y_token(&self, bin: u16) -> u32 {
        self.offset
            .saturating_add(2 + self.x_bins as u32 + bin as u32)
    }

    /// The meaning of an id.
    pub fn classify(&self, id: u32) -> TokenKind {
        let Some(rel) = id.checked_sub(self.offset) else {
            return TokenKind::Foreign;
        };
        let xb = u32::from(self.x_bins);
        let yb = u32::from(self.y_bins);
        match rel {
            0 => TokenKind::Sot,
            1 => TokenKind::Eot,
            r if r < 2 + xb => TokenKind::X((r - 2) as u16),
            r if r < 2 + xb + yb => TokenKind::Y((r - 2 - xb) as u16),
            _ => TokenKind::Foreign,
        }
    }
}
