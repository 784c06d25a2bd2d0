//! A frame's image as a `data:` URL, with its pixel size (the overlay's coordinate system:
//! c-tags and bboxes are image pixels). The size is read from the file's header; PNG
//! (generated bird's-eye views) and JPEG (nuScenes camera images) are what runs read.

use base64::Engine;
use std::path::Path;

/// Largest image embedded, bytes. A nuScenes camera JPEG is about 0.2 MB; anything far
/// beyond is not a frame image and would only bloat the page.
pub const MAX_IMAGE_BYTES: u64 = 16 * 1024 * 1024;

/// An image ready to embed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Embedded {
    /// Its MIME type.
    pub mime: &'static str,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `data:<mime>;base64,...`.
    pub url: String,
}

const PNG_SIGNATURE: &[u8; 8] = b"\x89PNG\r\n\x1a\n";

/// Width and height of a PNG: the IHDR chunk is always first (PNG spec, 5.6), its data
/// starting at byte 16 with width and height as big-endian u32.
fn png_size(b: &[u8]) -> Option<(u32, u32)> {
    if !b.starts_with(PNG_SIGNATURE) || b.get(12..16)? != b"IHDR" {
        return None;
    }
    let w = u32::from_be_bytes(b.get(16..20)?.try_into().ok()?);
    let h = u32::from_be_bytes(b.get(20..24)?.try_into().ok()?);
    Some((w, h))
}

/// Width and height of a JPEG: from its first start-of-frame segment (SOF0..SOF15 but for
/// DHT 0xC4, JPG 0xC8 and DAC 0xCC; ITU T.81, B.2.2), walking the segments from SOI.
fn jpeg_size(b: &[u8]) -> Option<(u32, u32)> {
    if !b.starts_with(&[0xFF, 0xD8]) {
        return None;
    }
    let mut i = 2usize;
    loop {
        // Markers may be padded with any number of 0xFF bytes.
        while *b.get(i)? == 0xFF && *b.get(i + 1)? == 0xFF {
            i += 1;
        }
        if *b.get(i)? != 0xFF {
            return None;
        }
        let marker = *b.get(i + 1)?;
        let len = usize::from(u16::from_be_bytes([*b.get(i + 2)?, *b.get(i + 3)?]));
        if (0xC0..=0xCF).contains(&marker) && !matches!(marker, 0xC4 | 0xC8 | 0xCC) {
            let h = u16::from_be_bytes([*b.get(i + 5)?, *b.get(i + 6)?]);
            let w = u16::from_be_bytes([*b.get(i + 7)?, *b.get(i + 8)?]);
            return Some((u32::from(w), u32::from(h)));
        }
        if marker == 0xDA || len < 2 {
            // Start of scan before any frame header, or a corrupt length.
            return None;
        }
        i = i.checked_add(2 + len)?;
    }
}

/// The type and size of an image file's bytes, if it is a PNG or JPEG with a readable
/// header.
pub fn sniff(bytes: &[u8]) -> Option<(&'static str, u32, u32)> {
    if let Some((w, h)) = png_size(bytes) {
        return Some(("image/png", w, h));
    }
    jpeg_size(bytes).map(|(w, h)| ("image/jpeg", w, h))
}

/// Reads `path` into an [`Embedded`]; the error says why it cannot be shown.
pub fn embed(path: &Path) -> Result<Embedded, String> {
    let meta = std::fs::metadata(path).map_err(|e| e.to_string())?;
    if meta.len() > MAX_IMAGE_BYTES {
        return Err(format!(
            "{} bytes, more than the {MAX_IMAGE_BYTES} embedded",
            meta.len()
        ));
    }
    let bytes = std::fs::read(path).map_err(|e| e.to_string())?;
    let (mime, width, height) =
        sniff(&bytes).ok_or_else(|| "not a PNG or JPEG file with a readable header".to_string())?;
    if width == 0 || height == 0 {
        return Err(format!(
            "the header gives a size of {width}x{height} pixels"
        ));
    }
    let mut url = format!("data:{mime};base64,");
    base64::engine::general_purpose::STANDARD.encode_string(&bytes, &mut url);
    Ok(Embedded {
        mime,
        width,
        height,
        url,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_png_and_jpeg_sizes_and_refuses_the_rest() {
        let mut png = PNG_SIGNATURE.to_vec();
        png.extend_from_slice(&[0, 0, 0, 13]);
        png.extend_from_slice(b"IHDR");
        png.extend_from_slice(&256u32.to_be_bytes());
        png.extend_from_slice(&128u32.to_be_bytes());
        assert_eq!(sniff(&png), Some(("image/png", 256, 128)));
        // SOI, an APP0 segment of 4 bytes, then SOF0 with height 900 and width 1600.
        let jpeg = [
            0xFF, 0xD8, 0xFF, 0xE0, 0, 4, 0, 0, 0xFF, 0xC0, 0, 17, 8, 0x03, 0x84, 0x06, 0x40,
        ];
        assert_eq!(sniff(&jpeg), Some(("image/jpeg", 1600, 900)));
        assert_eq!(sniff(&jpeg[..12]), None);
        assert_eq!(sniff(b"GIF89a"), None);
        assert_eq!(sniff(&[]), None);
        // A segment length that points past the end stops the walk instead of panicking.
        assert_eq!(sniff(&[0xFF, 0xD8, 0xFF, 0xE0, 0xFF, 0xFF]), None);
    }
}
