//! The chat-completions request and reply as this crate sends and reads them: the subset of
//! the OpenAI wire format that the judge and the agent use (text and image data URLs, the
//! sampling parameters, the reply's text and token usage).

use serde::{Deserialize, Serialize};

/// One `POST {base}/chat/completions` request body.
///
/// Field order is the serialisation order, so equal requests give equal bytes (the agent's
/// response cache is keyed by those bytes).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ChatRequest {
    /// The model asked.
    pub model: String,
    /// The conversation, oldest first.
    pub messages: Vec<Message>,
    /// Sampling temperature.
    pub temperature: f64,
    /// Nucleus sampling mass; left out of the body when `None` (the server's default).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub top_p: Option<f64>,
    /// Reply length limit, in tokens.
    pub max_tokens: u32,
}

impl ChatRequest {
    /// The exact body bytes sent for this request.
    pub fn to_body(&self) -> Result<String, serde_json::Error> {
        serde_json::to_string(self)
    }

    /// Every text of the request with its role, in order: string contents and text parts
    /// (image parts are left out), as a cache entry shows them.
    pub fn texts(&self) -> Vec<RoleText> {
        let mut out = Vec::new();
        for m in &self.messages {
            match &m.content {
                Content::Text(t) => out.push(RoleText {
                    role: m.role,
                    text: t.clone(),
                }),
                Content::Parts(parts) => {
                    for p in parts {
                        if let Part::Text { text } = p {
                            out.push(RoleText {
                                role: m.role,
                                text: text.clone(),
                            });
                        }
                    }
                }
            }
        }
        out
    }
}

/// Who says a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// Instructions for the model.
    System,
    /// The asker.
    User,
    /// The model.
    Assistant,
}

/// One message of the conversation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Message {
    /// The speaker.
    pub role: Role,
    /// What is said.
    pub content: Content,
}

impl Message {
    /// A message whose content is one plain string.
    pub fn text(role: Role, text: impl Into<String>) -> Message {
        Message {
            role,
            content: Content::Text(text.into()),
        }
    }
}

/// A message's content: a plain string, or a list of parts (needed as soon as images come
/// along).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Content {
    /// `"content": "..."`.
    Text(String),
    /// `"content": [{"type": ...}, ...]`.
    Parts(Vec<Part>),
}

/// One part of a multi-part content.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Part {
    /// `{"type": "text", "text": "..."}`.
    Text {
        /// The text.
        text: String,
    },
    /// `{"type": "image_url", "image_url": {"url": "data:image/png;base64,..."}}`.
    ImageUrl {
        /// Where the image is: a `data:` URL carrying the bytes.
        image_url: ImageUrl,
    },
}

/// The `image_url` object of an image part.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ImageUrl {
    /// The URL (`data:<mime>;base64,<bytes>` for the images this crate sends).
    pub url: String,
}

/// A text of a request with its speaker, as a cache entry keeps it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RoleText {
    /// The speaker.
    pub role: Role,
    /// The text.
    pub text: String,
}

/// What the server answered.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ChatReply {
    /// `choices[0].message.content`, as received (reasoning blocks included).
    pub content: String,
    /// `usage.prompt_tokens`, when the server reports it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prompt_tokens: Option<u64>,
    /// `usage.completion_tokens`, when the server reports it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub completion_tokens: Option<u64>,
}

impl ChatReply {
    /// Reads a reply body; the error names the missing field.
    pub fn from_json(v: &serde_json::Value) -> Result<ChatReply, &'static str> {
        let content = v
            .pointer("/choices/0/message/content")
            .and_then(serde_json::Value::as_str)
            .ok_or("reply has no choices[0].message.content")?;
        Ok(ChatReply {
            content: content.to_string(),
            prompt_tokens: v
                .pointer("/usage/prompt_tokens")
                .and_then(serde_json::Value::as_u64),
            completion_tokens: v
                .pointer("/usage/completion_tokens")
                .and_then(serde_json::Value::as_u64),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn serialises_in_the_wire_format() {
        let r = ChatRequest {
            model: "m".into(),
            messages: vec![
                Message::text(Role::System, "sys"),
                Message {
                    role: Role::User,
                    content: Content::Parts(vec![
                        Part::ImageUrl {
                            image_url: ImageUrl {
                                url: "data:image/png;base64,AA==".into(),
                            },
                        },
                        Part::Text { text: "q".into() },
                    ]),
                },
            ],
            temperature: 0.0,
            top_p: None,
            max_tokens: 7,
        };
        assert_eq!(
            r.to_body().unwrap(),
            r#"{"model":"m","messages":[{"role":"system","content":"sys"},{"role":"user","content":[{"type":"image_url","image_url":{"url":"data:image/png;base64,AA=="}},{"type":"text","text":"q"}]}],"temperature":0.0,"max_tokens":7}"#
        );
        let texts: Vec<String> = r.texts().into_iter().map(|t| t.text).collect();
        assert_eq!(texts, ["sys", "q"]);
        let with_top_p = ChatRequest {
            top_p: Some(0.5),
            ..r
        };
        assert!(with_top_p.to_body().unwrap().contains(r#""top_p":0.5"#));
    }

    #[test]
    fn reads_content_and_usage() {
        let v = json!({"choices": [{"message": {"content": "hi"}}],
                       "usage": {"prompt_tokens": 3, "completion_tokens": 1}});
        assert_eq!(
            ChatReply::from_json(&v),
            Ok(ChatReply {
                content: "hi".into(),
                prompt_tokens: Some(3),
                completion_tokens: Some(1),
            })
        );
        let bare = json!({"choices": [{"message": {"content": ""}}]});
        assert_eq!(ChatReply::from_json(&bare).unwrap().prompt_tokens, None);
        assert!(ChatReply::from_json(&json!({"choices": []})).is_err());
    }
}
