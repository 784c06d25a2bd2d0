//! What a chat request asks: the system text, the prompt and the images of its last user
//! message. Earlier turns are not read (a backend answers one question at a time), nor are
//! the sampling parameters (the backend has its own).
//!
//! The prompt is the user message's string content, or its text parts joined by `"\n"`,
//! leaving out each camera label: a text part that is exactly `<NAME>:` (letters, digits,
//! `_` and `-`) directly before an image part names that image instead (unlabelled images
//! are named `image1`, `image2`, ... by position). This is the shape
//! [`crate::agent::backend::openai`] sends, so its requests give back exactly its prompt.

use super::error::ApiError;
use super::image::decode_data_url;
use super::wire::{ChatCompletionRequest, RequestContent, RequestPart};
use crate::agent::backend::Image;

/// A chat request read into the parts of a backend query.
#[derive(Debug)]
pub struct Asked {
    /// The model named by the request.
    pub model: Option<String>,
    /// The system and developer messages, joined by `"\n"`; `None` without any.
    pub system: Option<String>,
    /// The prompt of the last user message.
    pub prompt: String,
    /// Its images, in order.
    pub images: Vec<Image>,
    /// Whether the reply is streamed.
    pub stream: bool,
}

/// Reads `req`; the error names the field at fault.
pub fn read_request(req: ChatCompletionRequest) -> Result<Asked, ApiError> {
    if let Some(n) = req.n {
        if n != 1 {
            return Err(ApiError::bad_request(
                "n",
                format!("n = {n}: this server gives one choice"),
            ));
        }
    }
    let mut system: Vec<String> = Vec::new();
    let mut last_user = None;
    for (i, m) in req.messages.iter().enumerate() {
        match m.role.as_str() {
            // `developer` is the newer name of the system role in OpenAI's API.
            "system" | "developer" => system.push(system_text(i, m.content.as_ref())?),
            "user" => last_user = Some(i),
            _ => {}
        }
    }
    let Some(i) = last_user else {
        return Err(ApiError::bad_request(
            "messages",
            "the request has no user message",
        ));
    };
    let (prompt, images) = match &req.messages[i].content {
        Some(RequestContent::Text(t)) => (t.clone(), Vec::new()),
        Some(RequestContent::Parts(parts)) => user_parts(i, parts)?,
        None => {
            return Err(ApiError::bad_request(
                format!("messages[{i}].content"),
                "the user message has no content",
            ))
        }
    };
    Ok(Asked {
        model: req.model,
        system: (!system.is_empty()).then(|| system.join("\n")),
        prompt,
        images,
        stream: req.stream.unwrap_or(false),
    })
}

/// The text of a system message: its string, or its text parts joined by `"\n"`.
fn system_text(i: usize, content: Option<&RequestContent>) -> Result<String, ApiError> {
    match content {
        Some(RequestContent::Text(t)) => Ok(t.clone()),
        Some(RequestContent::Parts(parts)) => {
            let mut texts = Vec::with_capacity(parts.len());
            for (j, p) in parts.iter().enumerate() {
                if p.kind != "text" {
                    return Err(ApiError::bad_request(
                        format!("messages[{i}].content[{j}].type"),
                        format!("a system message holds text parts only, not {:?}", p.kind),
                    ));
                }
                texts.push(part_text(i, j, p)?);
            }
            Ok(texts.join("\n"))
        }
        None => Err(ApiError::bad_request(
            format!("messages[{i}].content"),
            "the system message has no content",
        )),
    }
}

/// The prompt and images of the user message `i`.
fn user_parts(i: usize, parts: &[RequestPart]) -> Result<(String, Vec<Image>), ApiError> {
    let mut texts: Vec<&str> = Vec::new();
    let mut images = Vec::new();
    let mut label: Option<&str> = None;
    for (j, p) in parts.iter().enumerate() {
        match p.kind.as_str() {
            "text" => {
                let text = p.text.as_deref().ok_or_else(|| missing(i, j, "text"))?;
                let next_is_image = parts.get(j + 1).is_some_and(|n| n.kind == "image_url");
                match camera_label(text) {
                    Some(name) if next_is_image => label = Some(name),
                    _ => texts.push(text),
                }
            }
            "image_url" => {
                let url = p
                    .image_url
                    .as_ref()
                    .ok_or_else(|| missing(i, j, "image_url"))?;
                let camera = match label.take() {
                    Some(name) => name.to_string(),
                    // Unlabelled images are numbered as a person counts them.
                    None => format!("image{}", images.len() + 1),
                };
                let image = decode_data_url(&url.url, camera).map_err(|e| {
                    ApiError::bad_request(format!("messages[{i}].content[{j}].image_url.url"), e)
                })?;
                images.push(image);
            }
            other => {
                return Err(ApiError::bad_request(
                    format!("messages[{i}].content[{j}].type"),
                    format!(
                        "unsupported content part type {other:?} (text and image_url are read)"
                    ),
                ))
            }
        }
    }
    Ok((texts.join("\n"), images))
}

fn part_text(i: usize, j: usize, p: &RequestPart) -> Result<String, ApiError> {
    p.text.clone().ok_or_else(|| missing(i, j, "text"))
}

fn missing(i: usize, j: usize, field: &str) -> ApiError {
    ApiError::bad_request(
        format!("messages[{i}].content[{j}].{field}"),
        format!("a {field:?} part needs a {field:?} field"),
    )
}

/// The camera of a label part `NAME:`.
fn camera_label(text: &str) -> Option<&str> {
    let name = text.strip_suffix(':')?;
    let ok = !name.is_empty()
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
    ok.then_some(name)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(json: &str) -> Result<Asked, ApiError> {
        read_request(serde_json::from_str(json).unwrap())
    }

    const PNG: &str = "data:image/png;base64,iVBORw0KGgoA";

    #[test]
    fn prompt_images_and_labels() {
        let a = read(&format!(
            r#"{{"model":"m","messages":[
              {{"role":"system","content":"s1"}},
              {{"role":"user","content":"old"}},
              {{"role":"assistant","content":null}},
              {{"role":"developer","content":[{{"type":"text","text":"s2"}}]}},
              {{"role":"user","content":[
                {{"type":"text","text":"CAM_FRONT:"}},{{"type":"image_url","image_url":{{"url":"{PNG}"}}}},
                {{"type":"image_url","image_url":{{"url":"{PNG}"}}}},
                {{"type":"text","text":"Answer:"}},
                {{"type":"text","text":"line 2"}}]}}]}}"#
        ))
        .unwrap();
        assert_eq!(a.system.as_deref(), Some("s1\ns2"));
        assert_eq!(
            a.prompt, "Answer:\nline 2",
            "a label not before an image is text"
        );
        let cams: Vec<&str> = a.images.iter().map(|i| i.camera.as_str()).collect();
        assert_eq!(cams, ["CAM_FRONT", "image2"]);
        assert_eq!(a.model.as_deref(), Some("m"));
        assert!(!a.stream);
    }

    #[test]
    fn errors_name_the_field() {
        for (json, param) in [
            (
                r#"{"messages":[{"role":"system","content":"s"}]}"#,
                "messages",
            ),
            (r#"{"messages":[{"role":"user"}]}"#, "messages[0].content"),
            (
                r#"{"messages":[{"role":"user","content":[{"type":"image_url","image_url":{"url":"http://x/a.png"}}]}]}"#,
                "messages[0].content[0].image_url.url",
            ),
            (
                r#"{"messages":[{"role":"user","content":[{"type":"input_audio"}]}]}"#,
                "messages[0].content[0].type",
            ),
            (
                r#"{"messages":[{"role":"user","content":[{"type":"text"}]}]}"#,
                "messages[0].content[0].text",
            ),
            (r#"{"n":2,"messages":[{"role":"user","content":"q"}]}"#, "n"),
        ] {
            let e = read(json).unwrap_err();
            assert_eq!((e.status, e.param.as_deref()), (400, Some(param)), "{json}");
        }
    }
}
