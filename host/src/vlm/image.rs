//! The model's view of a key frame: the generator's bird's-eye PNG as a `(3, H, W)` tensor.

use candle_core::{Device, Tensor};

/// Why an image cannot be the model's input.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ImageError {
    /// Not a PNG the decoder can read.
    #[error("not a readable PNG image: {0}")]
    Decode(String),
    /// A colour type or bit depth other than 8-bit RGB or RGBA.
    #[error("{0}: the model reads 8-bit RGB or RGBA")]
    Format(String),
    /// Another size than the model's.
    #[error("{width} x {height} px: the model reads {size} x {size} px bird's-eye images")]
    Size {
        /// Width of the image.
        width: u32,
        /// Height of the image.
        height: u32,
        /// The model's side.
        size: usize,
    },
}

/// Decodes PNG bytes into the model's input: channels first, values in `[-0.5, 0.5]`
/// (alpha dropped). Sizes other than `size` x `size` are an error, never resized: the
/// image's geometry (metres per pixel, the ego's pixel) is what the model learns.
pub fn bev_tensor(png_bytes: &[u8], size: usize) -> Result<Tensor, ImageError> {
    let chw = bev_values(png_bytes, size)?;
    Tensor::from_vec(chw, (3, size, size), &Device::Cpu)
        .map_err(|e| ImageError::Decode(e.to_string()))
}

/// The values of [`bev_tensor`], channel by channel, row by row.
pub fn bev_values(png_bytes: &[u8], size: usize) -> Result<Vec<f32>, ImageError> {
    let decoder = png::Decoder::new(std::io::Cursor::new(png_bytes));
    let mut reader = decoder
        .read_info()
        .map_err(|e| ImageError::Decode(e.to_string()))?;
    let info = reader.info();
    let (width, height) = (info.width, info.height);
    if width as usize != size || height as usize != size {
        return Err(ImageError::Size {
            width,
            height,
            size,
        });
    }
    let channels = match (info.color_type, info.bit_depth) {
        (png::ColorType::Rgb, png::BitDepth::Eight) => 3,
        (png::ColorType::Rgba, png::BitDepth::Eight) => 4,
        (c, d) => return Err(ImageError::Format(format!("{c:?} at {d:?} bits"))),
    };
    let mut buf = vec![
        0u8;
        reader
            .output_buffer_size()
            .ok_or_else(|| ImageError::Decode("image too large".into()))?
    ];
    let frame = reader
        .next_frame(&mut buf)
        .map_err(|e| ImageError::Decode(e.to_string()))?;
    let pixels = &buf[..frame.buffer_size()];
    let plane = size * size;
    let mut chw = vec![0f32; 3 * plane];
    for (i, px) in pixels.chunks_exact(channels).take(plane).enumerate() {
        for c in 0..3 {
            chw[c * plane + i] = f32::from(px[c]) / 255.0 - 0.5;
        }
    }
    Ok(chw)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn png(width: u32, height: u32, color: png::ColorType, pixel: &[u8]) -> Vec<u8> {
        let mut out = Vec::new();
        let mut e = png::Encoder::new(&mut out, width, height);
        e.set_color(color);
        e.set_depth(png::BitDepth::Eight);
        let mut w = e.write_header().unwrap();
        let data: Vec<u8> = (0..width * height).flat_map(|_| pixel.to_vec()).collect();
        w.write_image_data(&data).unwrap();
        drop(w);
        out
    }

    #[test]
    fn reads_rgb_and_rgba_channels_first() {
        for (color, px) in [
            (png::ColorType::Rgb, vec![255u8, 0, 51]),
            (png::ColorType::Rgba, vec![255u8, 0, 51, 7]),
        ] {
            let t = bev_tensor(&png(4, 4, color, &px), 4).unwrap();
            assert_eq!(t.dims(), [3, 4, 4]);
            let v: Vec<f32> = t.flatten_all().unwrap().to_vec1().unwrap();
            assert_eq!((v[0], v[16], v[47]), (0.5, -0.5, 51.0 / 255.0 - 0.5));
        }
    }

    #[test]
    fn wrong_size_format_or_bytes_are_typed_errors() {
        let e = bev_tensor(&png(4, 3, png::ColorType::Rgb, &[0, 0, 0]), 4).unwrap_err();
        assert!(
            matches!(
                e,
                ImageError::Size {
                    width: 4,
                    height: 3,
                    size: 4
                }
            ),
            "{e}"
        );
        let e = bev_tensor(&png(4, 4, png::ColorType::Grayscale, &[9]), 4).unwrap_err();
        assert!(matches!(e, ImageError::Format(_)), "{e}");
        let e = bev_tensor(b"\xFF\xD8\xFF not a png", 4).unwrap_err();
        assert!(matches!(e, ImageError::Decode(_)), "{e}");
        let mut cut = png(4, 4, png::ColorType::Rgb, &[1, 2, 3]);
        cut.truncate(cut.len() / 2);
        assert!(bev_tensor(&cut, 4).is_err());
    }
}
