//! The LLM judge of the challenge's "ChatGPT score": the official prompts, a cache, an
//! OpenAI-compatible client with bounded concurrency, and robust reading of the score
//! (after the reasoning blocks of reasoning models are removed, as the official script
//! does; the cache keeps the reply as received).

mod cache;
mod client;
mod parse;
mod prompt;

pub use crate::llm::RequestError;
pub use cache::{cache_key, CacheEntry, JudgeCache};
pub use client::{ChatClient, JudgeConfig};
pub use parse::{parse_score, python_float};
pub use prompt::{user_message, INSTRUCTION, SYSTEM};

use crate::llm::{map_bounded, strip_think};
use rustc_hash::FxHashMap as HashMap;

/// Where judge scores come from.
pub struct Judge {
    /// The model name (part of every cache key).
    pub model: String,
    /// The cache, if any.
    pub cache: Option<JudgeCache>,
    /// The live client; `None` means scores come from the cache only.
    pub client: Option<ChatClient>,
}

/// One judged answer.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// The score and the raw reply.
    Score(f64, String),
    /// Not judged: why.
    Failed(String),
}

impl Verdict {
    /// The score, if any.
    pub fn score(&self) -> Option<f64> {
        match self {
            Verdict::Score(s, _) => Some(*s),
            Verdict::Failed(_) => None,
        }
    }
}

impl Judge {
    fn judge_one(&self, user: &str) -> Verdict {
        if let Some(cache) = &self.cache {
            match cache.get(&self.model, SYSTEM, user) {
                Ok(Some(reply)) => {
                    return match parse_score(&strip_think(&reply)) {
                        Ok(s) => Verdict::Score(s, reply),
                        Err(e) => Verdict::Failed(format!("cached reply: {e}")),
                    }
                }
                Ok(None) => {}
                Err(e) => return Verdict::Failed(e),
            }
        }
        let Some(client) = &self.client else {
            return Verdict::Failed(match &self.cache {
                Some(c) => format!(
                    "not in the judge cache {} and no judge (--judge none)",
                    c.dir().display()
                ),
                None => "no judge (--judge none) and no judge cache".to_string(),
            });
        };
        match client.ask(SYSTEM, user) {
            Ok(reply) => match parse_score(&strip_think(&reply)) {
                Ok(s) => {
                    if let Some(cache) = &self.cache {
                        if let Err(e) = cache.put(&self.model, SYSTEM, user, &reply) {
                            return Verdict::Failed(format!(
                                "judged {s}, but caching failed: {e:#}"
                            ));
                        }
                    }
                    Verdict::Score(s, reply)
                }
                Err(e) => Verdict::Failed(e),
            },
            Err(e) => Verdict::Failed(e.to_string()),
        }
    }

    /// Judges `(answer, ground truth)` pairs; identical requests are sent once, at most
    /// `concurrency` at a time. The result is in input order.
    pub fn judge_all(&self, pairs: &[(&str, &str)]) -> Vec<Verdict> {
        // Equal pairs make equal messages: messages are built once per distinct pair, and
        // then deduplicated themselves (distinct pairs may still spell the same message).
        let mut pair_slot: HashMap<(&str, &str), usize> = HashMap::default();
        let mut users: Vec<String> = Vec::new();
        let pair_user: Vec<usize> = pairs
            .iter()
            .map(|&(a, g)| {
                *pair_slot.entry((a, g)).or_insert_with(|| {
                    users.push(user_message(a, g));
                    users.len() - 1
                })
            })
            .collect();
        let mut unique: Vec<&str> = Vec::new();
        let mut slot: HashMap<&str, usize> = HashMap::default();
        let user_slot: Vec<usize> = users
            .iter()
            .map(|u| {
                *slot.entry(u.as_str()).or_insert_with(|| {
                    unique.push(u.as_str());
                    unique.len() - 1
                })
            })
            .collect();
        // One worker reads the cache alone without starting a thread.
        let workers = self
            .client
            .as_ref()
            .map_or(1, |c| c.config().concurrency.max(1));
        let results = map_bounded(&unique, workers, |user| self.judge_one(user));
        pair_user
            .iter()
            .map(|&u| results[user_slot[u]].clone())
            .collect()
    }
}
