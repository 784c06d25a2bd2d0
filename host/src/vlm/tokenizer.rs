//! The local model's tokenizer: a byte-level BPE vocabulary trained with Hugging Face
//! `tokenizers` on a train split's questions, answers and teacher-forcing prompts, saved as
//! a standard `tokenizer.json` (Python's `tokenizers` loads it; the conformance script
//! checks that both encode alike).
//!
//! - Pre-tokenization: every decimal digit on its own (so a c-tag's coordinates are read
//!   and generated digit by digit, and BPE cannot learn `86.0` as one token), then GPT-2's
//!   byte-level split (any text round-trips, no unknown token).
//! - Special tokens, each one id: [`Special`]. `Context:` and `Question:` are the prompt
//!   markup of [`crate::agent::prompt`].

use crate::agent::export::teacher_prompts;
use crate::agent::frame::AgentFrame;
use crate::agent::prompt::ContextMode;
use anyhow::{anyhow, bail, Context, Result};
use std::io::Write as _;
use std::path::Path;
use tokenizers::decoders::byte_level::ByteLevel;
use tokenizers::models::bpe::{BpeTrainerBuilder, BPE};
use tokenizers::pre_tokenizers::digits::Digits;
use tokenizers::pre_tokenizers::sequence::Sequence;
use tokenizers::{
    AddedToken, DecoderWrapper, NormalizerWrapper, PostProcessorWrapper, PreTokenizerWrapper,
    Tokenizer, TokenizerImpl,
};

/// The special tokens, in id order (ids 0..5 of every vocabulary this module trains).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Special {
    /// Padding of batched sequences.
    Pad,
    /// Where the image's visual tokens go in the model's input.
    Image,
    /// The end of an answer (generation stops here).
    End,
    /// The prefix of a prompt's context.
    Context,
    /// The prefix of the question after a context.
    Question,
}

impl Special {
    /// Every special token, in id order.
    pub const ALL: [Special; 5] = [
        Special::Pad,
        Special::Image,
        Special::End,
        Special::Context,
        Special::Question,
    ];

    /// The token's text.
    pub fn text(self) -> &'static str {
        match self {
            Special::Pad => "<|pad|>",
            Special::Image => "<|image|>",
            Special::End => "<|end|>",
            // The prompt module's prefixes without their trailing space, which stays text.
            Special::Context => "Context:",
            Special::Question => "Question:",
        }
    }
}

/// How a vocabulary is trained.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TokenizerConfig {
    /// Vocabulary size, special tokens and the 256 byte symbols included.
    pub vocab_size: usize,
    /// A merge must be seen this many times in the corpus.
    pub min_frequency: u64,
}

/// The generated language is templated: a couple of thousand tokens cover its words
/// whole, and a small vocabulary keeps the model's embedding and output head small.
pub const DEFAULT_VOCAB: usize = 2048;

impl Default for TokenizerConfig {
    fn default() -> Self {
        TokenizerConfig {
            vocab_size: DEFAULT_VOCAB,
            min_frequency: 2,
        }
    }
}

/// Fewest tokens a vocabulary may have: the 256 byte symbols and the special tokens.
const MIN_VOCAB: usize = 256 + Special::ALL.len();

/// A trained tokenizer and the ids of its special tokens.
#[derive(Debug, Clone)]
pub struct DriveTokenizer {
    inner: Tokenizer,
    specials: [u32; Special::ALL.len()],
}

type Untrained = TokenizerImpl<
    BPE,
    NormalizerWrapper,
    PreTokenizerWrapper,
    PostProcessorWrapper,
    DecoderWrapper,
>;

/// The texts a vocabulary is trained on: per frame, every QA's answer and its prompt
/// without context and with its graph parents' ground truth (the prompts the model sees).
/// Also returns what the frames' prompts lack
/// ([`FramePrompts::issues`](crate::agent::export::FramePrompts::issues)).
pub fn corpus(frames: &[AgentFrame]) -> (Vec<String>, Vec<String>) {
    let mut texts = Vec::new();
    let mut issues = Vec::new();
    for f in frames {
        texts.extend(f.qas.iter().map(|q| q.truth.to_string()));
        for mode in [ContextMode::None, ContextMode::Graph] {
            let prompts = teacher_prompts(f, mode, false);
            // The two modes lack the same: one message per frame.
            if mode == ContextMode::None {
                issues.extend(prompts.issues);
            }
            texts.extend(prompts.prompts.into_iter().map(|(_, p)| p));
        }
    }
    (texts, issues)
}

impl DriveTokenizer {
    /// Trains a vocabulary on `texts` (deterministic: the same texts give the same file).
    pub fn train(texts: &[String], config: TokenizerConfig) -> Result<DriveTokenizer> {
        if config.vocab_size < MIN_VOCAB {
            bail!(
                "vocabulary size {} is below {MIN_VOCAB} (256 bytes and {} special tokens)",
                config.vocab_size,
                Special::ALL.len()
            );
        }
        let mut trainer = BpeTrainerBuilder::new()
            .vocab_size(config.vocab_size)
            .min_frequency(config.min_frequency)
            .show_progress(false)
            .special_tokens(
                Special::ALL
                    .iter()
                    .map(|s| AddedToken::from(s.text(), true))
                    .collect(),
            )
            .initial_alphabet(
                tokenizers::pre_tokenizers::byte_level::ByteLevel::alphabet()
                    .into_iter()
                    .collect(),
            )
            .build();
        let mut t: Untrained = TokenizerImpl::new(BPE::default());
        t.with_pre_tokenizer(Some(PreTokenizerWrapper::Sequence(Sequence::new(vec![
            PreTokenizerWrapper::Digits(Digits::new(true)),
            // No space added before the text, offsets trimmed, GPT-2's split pattern.
            PreTokenizerWrapper::ByteLevel(ByteLevel::new(false, true, true)),
        ]))));
        t.with_decoder(Some(DecoderWrapper::ByteLevel(ByteLevel::default())));
        t.train(&mut trainer, texts.iter())
            .map_err(|e| anyhow!("training the vocabulary: {e}"))?;
        DriveTokenizer::from_inner(Tokenizer::from(t)).context("the trained vocabulary")
    }

    fn from_inner(inner: Tokenizer) -> Result<DriveTokenizer> {
        let mut specials = [0u32; Special::ALL.len()];
        for (id, s) in specials.iter_mut().zip(Special::ALL) {
            *id = inner
                .token_to_id(s.text())
                .ok_or_else(|| anyhow!("special token {} is missing", s.text()))?;
        }
        Ok(DriveTokenizer { inner, specials })
    }

    /// Reads a `tokenizer.json` written by [`DriveTokenizer::save`].
    pub fn load(path: &Path) -> Result<DriveTokenizer> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("{}: cannot read", path.display()))?;
        DriveTokenizer::from_json(&text).with_context(|| path.display().to_string())
    }

    /// The standard `tokenizer.json` text.
    pub fn to_json(&self) -> Result<String> {
        self.inner
            .to_string(true)
            .map_err(|e| anyhow!("serializing the tokenizer: {e}"))
    }

    /// A tokenizer from `tokenizer.json` text.
    pub fn from_json(text: &str) -> Result<DriveTokenizer> {
        // The syntax first: `tokenizers` 0.23 reading the text itself panics (an `expect`)
        // on a syntax error inside the `decoder` section (found by the `tokenizer_file`
        // fuzz target); from a parsed value it cannot meet one.
        let value: serde_json::Value =
            serde_json::from_str(text).map_err(|e| anyhow!("not a tokenizer: {e}"))?;
        // A few sections still `expect` on content they refuse (a precompiled
        // normalizer's character map): such a panic refuses the file, it does not end the
        // process.
        let inner = std::panic::catch_unwind(|| serde_json::from_value::<Tokenizer>(value))
            .map_err(|_| anyhow!("not a tokenizer: the tokenizers crate panicked reading it"))?
            .map_err(|e| anyhow!("not a tokenizer: {e}"))?;
        DriveTokenizer::from_inner(inner)
    }

    /// Writes the standard `tokenizer.json` (atomically).
    pub fn save(&self, path: &Path) -> Result<()> {
        let text = self.to_json()?;
        crate::atomic::write_atomic(path, |w| Ok(w.write_all(text.as_bytes())?))
    }

    /// The token ids of `text` (special tokens' texts become their ids).
    pub fn encode(&self, text: &str) -> Result<Vec<u32>> {
        let e = self
            .inner
            .encode(text, false)
            .map_err(|e| anyhow!("tokenizing {:?}: {e}", truncated(text)))?;
        Ok(e.get_ids().to_vec())
    }

    /// The text of `ids`, special tokens as their text (so every text round-trips: the
    /// prompt markup is made of special tokens); an id outside the vocabulary is an error.
    pub fn decode(&self, ids: &[u32]) -> Result<String> {
        let size = self.vocab_size();
        if let Some(bad) = ids.iter().find(|&&i| i as usize >= size) {
            bail!("token id {bad} is outside the vocabulary ({size} tokens)");
        }
        self.inner
            .decode(ids, false)
            .map_err(|e| anyhow!("decoding {} tokens: {e}", ids.len()))
    }

    /// The id of a special token.
    pub fn special(&self, s: Special) -> u32 {
        self.specials[s as usize]
    }

    /// Tokens in the vocabulary, special tokens included.
    pub fn vocab_size(&self) -> usize {
        self.inner.get_vocab_size(true)
    }

    /// The text of one token as the vocabulary holds it (byte-level symbols).
    pub fn token(&self, id: u32) -> Option<String> {
        self.inner.id_to_token(id)
    }
}

/// The start of a long text, for error messages.
fn truncated(text: &str) -> &str {
    const SHOWN: usize = 60;
    let mut end = text.len().min(SHOWN);
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    &text[..end]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn texts() -> Vec<String> {
        let mut t = Vec::new();
        for i in 0..40 {
            t.push(format!(
                "What is the moving status of object <c{},CAM_FRONT,{}.{},{}.5>?",
                i % 4,
                100 + i * 7,
                i % 10,
                300 - i
            ));
            t.push("The ego vehicle is going straight. The ego vehicle is driving fast.".into());
            t.push(format!(
                "Context: Q: Is <c1,CAM_FRONT,86.0,131.0> moving? A: Going ahead.\nQuestion: What should the ego vehicle do {i}?"
            ));
        }
        t
    }

    fn small() -> TokenizerConfig {
        TokenizerConfig {
            vocab_size: 400,
            min_frequency: 2,
        }
    }

    #[test]
    fn special_tokens_come_first_and_stay_whole() {
        let t = DriveTokenizer::train(&texts(), small()).unwrap();
        for (k, s) in Special::ALL.iter().enumerate() {
            assert_eq!(t.special(*s), k as u32);
        }
        let ids = t.encode("Context: Q: a A: b\nQuestion: c<|end|>").unwrap();
        assert_eq!(ids[0], t.special(Special::Context));
        assert!(ids.contains(&t.special(Special::Question)));
        assert_eq!(*ids.last().unwrap(), t.special(Special::End));
    }

    #[test]
    fn digits_are_single_tokens_and_text_round_trips() {
        let t = DriveTokenizer::train(&texts(), small()).unwrap();
        let tag = "<c1,CAM_FRONT,86.0,131.0>";
        let ids = t.encode(tag).unwrap();
        let pieces: Vec<String> = ids.iter().map(|&i| t.token(i).unwrap()).collect();
        for d in ["8", "6", "0", "1", "3"] {
            assert!(pieces.iter().any(|p| p == d), "{pieces:?}");
        }
        assert!(pieces
            .iter()
            .all(|p| !p.chars().any(|c| c.is_ascii_digit()) || p.len() == 1));
        for text in texts()
            .iter()
            .chain([&"naïve: ünseen ✓ 12\t\r\n".to_string()])
        {
            let ids = t.encode(text).unwrap();
            assert_eq!(&t.decode(&ids).unwrap(), text);
        }
        assert!(t.decode(&[t.vocab_size() as u32]).is_err());
    }

    #[test]
    fn training_is_deterministic_and_files_round_trip() {
        let a = DriveTokenizer::train(&texts(), small()).unwrap();
        let b = DriveTokenizer::train(&texts(), small()).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let (pa, pb) = (dir.path().join("a.json"), dir.path().join("b.json"));
        a.save(&pa).unwrap();
        b.save(&pb).unwrap();
        assert_eq!(std::fs::read(&pa).unwrap(), std::fs::read(&pb).unwrap());
        let back = DriveTokenizer::load(&pa).unwrap();
        let text = &texts()[2];
        assert_eq!(back.encode(text).unwrap(), a.encode(text).unwrap());
        std::fs::write(&pb, b"{\"version\": 1}").unwrap();
        let e = DriveTokenizer::load(&pb).unwrap_err().to_string();
        assert!(e.contains("b.json"), "{e}");
        // A syntax error inside the decoder section is an error, not the crate's panic
        // (the case the `tokenizer_file` fuzz target found).
        let json = a.to_json().unwrap();
        let broken = json.replacen("\"decoder\": {", "\"decoder\": {\"type\" ]", 1);
        assert_ne!(broken, json);
        let e = DriveTokenizer::from_json(&broken)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("not a tokenizer"), "{e}");
        assert!(DriveTokenizer::train(
            &texts(),
            TokenizerConfig {
                vocab_size: 100,
                min_frequency: 2
            }
        )
        .is_err());
    }
}
