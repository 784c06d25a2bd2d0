//! Images of a request: `data:image/png;base64,...` or `data:image/jpeg;base64,...` URLs.
//! A remote `http(s)://` URL is refused: fetching it would make the server a client of
//! whatever address a request names.

use crate::agent::backend::{mime_of, Image};
use base64::engine::general_purpose::{GeneralPurpose, GeneralPurposeConfig};
use base64::engine::DecodePaddingMode;
use base64::Engine as _;
use std::sync::Arc;

/// Standard base64, with or without the final `=` padding (clients differ).
const BASE64: GeneralPurpose = GeneralPurpose::new(
    &base64::alphabet::STANDARD,
    GeneralPurposeConfig::new().with_decode_padding_mode(DecodePaddingMode::Indifferent),
);

/// The image of a `data:` URL, named `camera`; the error says what is wrong with the URL.
pub fn decode_data_url(url: &str, camera: String) -> Result<Image, String> {
    let lower = url.get(..8).unwrap_or(url).to_ascii_lowercase();
    if lower.starts_with("http://") || lower.starts_with("https://") {
        return Err("only data: URLs are accepted (the server fetches no remote image)".into());
    }
    // URL schemes are case-insensitive (RFC 3986, section 3.1).
    if !lower.starts_with("data:") {
        return Err("expected a data: URL (data:image/png;base64,...)".into());
    }
    let rest = url.get(5..).unwrap_or("");
    let Some((meta, data)) = rest.split_once(',') else {
        return Err("data: URL without a ',' before its data".into());
    };
    let mut fields = meta.split(';');
    let declared = fields.next().unwrap_or("").trim().to_ascii_lowercase();
    if !fields.any(|f| f.trim().eq_ignore_ascii_case("base64")) {
        return Err("data: URL is not base64 (expected ;base64,)".into());
    }
    let declared = match declared.as_str() {
        "image/png" => "image/png",
        "image/jpeg" | "image/jpg" => "image/jpeg",
        other => {
            return Err(format!(
                "image type {other:?}: only image/png and image/jpeg are accepted"
            ))
        }
    };
    let bytes = BASE64
        .decode(data.trim())
        .map_err(|e| format!("the image's base64 is invalid: {e}"))?;
    match mime_of(&bytes) {
        Some(found) if found == declared => Ok(Image {
            camera,
            mime: found.to_string(),
            bytes: Arc::from(bytes),
        }),
        Some(found) => Err(format!("declared {declared}, but the bytes are {found}")),
        None => Err(format!(
            "declared {declared}, but the bytes are neither PNG nor JPEG"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::decode_data_url;

    const PNG: &str = "iVBORw0KGgoA"; // the 8-byte PNG signature and one zero byte

    #[test]
    fn data_urls() {
        let i = decode_data_url(&format!("data:image/png;base64,{PNG}"), "c".into()).unwrap();
        assert_eq!((i.mime.as_str(), i.bytes.len()), ("image/png", 9));
        assert!(decode_data_url(&format!("DATA:image/PNG;Base64,{PNG}"), "c".into()).is_ok());
        for (url, want) in [
            ("https://x/y.png", "only data: URLs"),
            ("HTTP://x/y.png", "only data: URLs"),
            ("file:///etc/passwd", "expected a data: URL"),
            ("data:image/png;base64", "without a ','"),
            ("data:image/png,abc", "not base64"),
            (
                "data:image/gif;base64,R0lG",
                "only image/png and image/jpeg",
            ),
            ("data:image/png;base64,!!", "invalid"),
            ("data:image/jpeg;base64,iVBORw0KGgoA", "bytes are image/png"),
            ("data:image/png;base64,AAAA", "neither PNG nor JPEG"),
        ] {
            let e = decode_data_url(url, "c".into()).unwrap_err();
            assert!(e.contains(want), "{url}: {e}");
        }
    }
}
