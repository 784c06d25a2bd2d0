//! Bounds-checked little-endian reads from byte slices: the only way the core reads
//! untrusted bytes, so that no read can go out of bounds or panic.

/// `N` bytes at `at`, or `None` when they run past the end.
pub(crate) fn array<const N: usize>(data: &[u8], at: usize) -> Option<[u8; N]> {
    data.get(at..at.checked_add(N)?)?.try_into().ok()
}

/// A little-endian `u16` at `at`.
pub(crate) fn u16_le(data: &[u8], at: usize) -> Option<u16> {
    array(data, at).map(u16::from_le_bytes)
}

/// A little-endian `u32` at `at`.
pub(crate) fn u32_le(data: &[u8], at: usize) -> Option<u32> {
    array(data, at).map(u32::from_le_bytes)
}

/// A little-endian `f32` at `at`.
pub(crate) fn f32_le(data: &[u8], at: usize) -> Option<f32> {
    array(data, at).map(f32::from_le_bytes)
}
