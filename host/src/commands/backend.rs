//! The options that choose a question-answering backend, shared by `agent`, `ablate`,
//! `serve` and `demo`, and the options that name a data file.

use crate::agent::backend::local::LocalBackend;
use crate::agent::backend::openai::{self, OpenAiBackend, OpenAiConfig};
use crate::agent::backend::oracle::Oracle;
use crate::agent::backend::prior::Prior;
use crate::agent::backend::Backend;
use crate::vlm::infer::Engine;
use anyhow::{bail, Result};
use std::path::{Path, PathBuf};

/// Which backend answers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BackendKind {
    /// The ground truth (upper bound; needs the data's answers).
    Oracle,
    /// The most frequent training answer of the question's template (`--prior FILE`).
    Prior,
    /// Any OpenAI-compatible chat-completions server (`--openai-url`, `--openai-model`).
    Openai,
    /// The project's own vision-language model (`--vlm FILE`, from `drivelm train-vlm`).
    Local,
}

/// `--vlm-engine`: the local model's pass ([`Engine`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum VlmEngine {
    /// The candle-free pass, f32 weights.
    F32,
    /// Its matrices in Q8_0.
    #[value(name = "q8_0")]
    Q8_0,
    /// Its matrices in Q4_0.
    #[value(name = "q4_0")]
    Q4_0,
    /// The candle net.
    Candle,
}

impl VlmEngine {
    fn engine(self) -> Engine {
        match self {
            VlmEngine::F32 => Engine::Cpu,
            VlmEngine::Q8_0 => Engine::CpuQ8_0,
            VlmEngine::Q4_0 => Engine::CpuQ4_0,
            VlmEngine::Candle => Engine::Candle,
        }
    }
}

/// Backend options.
#[derive(Debug, Clone, clap::Args)]
pub struct BackendArgs {
    /// The backend.
    #[arg(long, value_enum, default_value_t = BackendKind::Prior)]
    pub backend: BackendKind,
    /// The prior file (from `drivelm fit-prior`) for `--backend prior`.
    #[arg(long)]
    pub prior: Option<PathBuf>,
    /// The local model's checkpoint (from `drivelm train-vlm`) for `--backend local`.
    #[arg(long)]
    pub vlm: Option<PathBuf>,
    /// How the local model computes: the f32 pass, its matrices in Q8_0 or Q4_0 through the
    /// core's kernels, or the candle net (the reference).
    #[arg(long, value_enum, default_value_t = VlmEngine::F32)]
    pub vlm_engine: VlmEngine,
    /// Base URL of the OpenAI-compatible API (`--backend openai`).
    #[arg(
        long,
        env = "OPENAI_BASE_URL",
        default_value = "http://127.0.0.1:8000/v1"
    )]
    pub openai_url: String,
    /// Model name sent to the API.
    #[arg(long, env = "OPENAI_MODEL", default_value = "drivelm")]
    pub openai_model: String,
    /// Environment variable holding the API key (may be unset for local servers).
    #[arg(long, default_value = "OPENAI_API_KEY")]
    pub openai_key_env: String,
    /// Response cache folder: a rerun sends nothing already answered.
    #[arg(long)]
    pub openai_cache: Option<PathBuf>,
    /// Requests in flight at once.
    #[arg(long, default_value_t = openai::DEFAULT_CONCURRENCY)]
    pub openai_concurrency: usize,
    /// Timeout of one attempt, seconds.
    #[arg(long, default_value_t = openai::DEFAULT_TIMEOUT.as_secs_f64())]
    pub openai_timeout: f64,
    /// Retries of a failed request (exponential backoff).
    #[arg(long, default_value_t = openai::DEFAULT_RETRIES)]
    pub openai_retries: u32,
    /// Sampling temperature.
    #[arg(long, default_value_t = 0.0)]
    pub openai_temperature: f64,
    /// Reply length limit, tokens.
    #[arg(long, default_value_t = openai::DEFAULT_MAX_TOKENS)]
    pub openai_max_tokens: u32,
}

impl BackendArgs {
    /// The options at their command-line defaults (the environment included).
    pub fn defaults() -> Result<BackendArgs> {
        // Parsed through clap, so the defaults stay in the attributes above.
        #[derive(clap::Parser)]
        struct Wrapper {
            #[command(flatten)]
            args: BackendArgs,
        }
        Ok(<Wrapper as clap::Parser>::try_parse_from(["drivelm"])?.args)
    }

    /// Builds the chosen backend.
    pub fn build(&self) -> Result<Box<dyn Backend>> {
        Ok(match self.backend {
            BackendKind::Oracle => Box::new(Oracle),
            BackendKind::Prior => match &self.prior {
                Some(p) => Box::new(Prior::read(p)?),
                None => {
                    bail!("--backend prior needs --prior FILE (write one with `drivelm fit-prior`)")
                }
            },
            BackendKind::Openai => Box::new(OpenAiBackend::new(self.openai_config()?)?),
            BackendKind::Local => match &self.vlm {
                Some(m) => Box::new(LocalBackend::read(m)?.with_engine(self.vlm_engine.engine())?),
                None => {
                    bail!("--backend local needs --vlm FILE (write one with `drivelm train-vlm`)")
                }
            },
        })
    }

    /// Builds the chosen backend for a run whose prompts carry the ego-state pair or not
    /// (`prompts`): a model trained the other way is refused, naming its file.
    pub fn build_for_run(&self, prompts: EgoPrompts) -> Result<Box<dyn Backend>> {
        let backend = self.build()?;
        let model = self
            .vlm
            .as_ref()
            .map_or_else(|| backend.name(), |p| p.display().to_string());
        check_ego_state(backend.as_ref(), &model, prompts)?;
        Ok(backend)
    }

    fn openai_config(&self) -> Result<OpenAiConfig> {
        if !(self.openai_timeout > 0.0 && self.openai_timeout.is_finite()) {
            bail!("--openai-timeout must be a positive number of seconds");
        }
        let mut c = OpenAiConfig::new(&self.openai_url, &self.openai_model);
        c.api_key = std::env::var(&self.openai_key_env)
            .ok()
            .filter(|k| !k.is_empty());
        c.cache_dir = self.openai_cache.clone();
        c.concurrency = self.openai_concurrency;
        c.timeout = std::time::Duration::from_secs_f64(self.openai_timeout);
        c.retries = self.openai_retries;
        c.temperature = self.openai_temperature;
        c.max_tokens = self.openai_max_tokens;
        Ok(c)
    }
}

/// The data a command reads: `--data DIR --split NAME` (the generator's layout,
/// `DIR/NAME.json`) or `--input FILE`.
#[derive(Debug, Clone, clap::Args)]
pub struct DataArgs {
    /// Folder of a generated data set.
    #[arg(long, conflicts_with = "input")]
    pub data: Option<PathBuf>,
    /// Split to read from `--data` (`DIR/<split>.json`; the command says its default).
    #[arg(long)]
    pub split: Option<String>,
    /// A DriveLM-nuScenes v1.1 file (generated or official) instead of `--data`.
    #[arg(long)]
    pub input: Option<PathBuf>,
}

impl DataArgs {
    /// The data file; `default_split` when no `--split` is given.
    pub fn file(&self, default_split: &str) -> Result<PathBuf> {
        match (&self.data, &self.input) {
            (_, Some(f)) => Ok(f.clone()),
            (Some(d), None) => Ok(d.join(format!(
                "{}.json",
                self.split.as_deref().unwrap_or(default_split)
            ))),
            (None, None) => bail!("give --data DIR (with --split) or --input FILE"),
        }
    }
}

/// The folder a data file's relative image paths start from.
pub fn data_folder(file: &Path) -> PathBuf {
    match file.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Whether a command's prompts carry the ego-state pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EgoPrompts {
    /// As the command's `--ego-state` flag says.
    Flag(bool),
    /// Never: the command (named) has no such flag.
    Never(&'static str),
}

/// Refuses a run whose prompts differ from the ones the backend's model was trained on
/// (with or without the ego-state pair); `model` names it (its file).
pub fn check_ego_state(backend: &dyn Backend, model: &str, prompts: EgoPrompts) -> Result<()> {
    let Some(trained) = backend.trained_with_ego_state() else {
        return Ok(());
    };
    let how = if trained {
        "with the ego-state pair first in its prompts (`train-vlm --ego-state`)"
    } else {
        "without the ego-state pair"
    };
    match prompts {
        EgoPrompts::Flag(run) if run != trained => bail!(
            "{model}: the model was trained {how}, and this run asks {} it: {} --ego-state to \
             ask as it was trained",
            if run { "with" } else { "without" },
            if trained { "give" } else { "leave out" }
        ),
        EgoPrompts::Never(command) if trained => bail!(
            "{model}: the model was trained {how}, and `drivelm {command}` asks without it: \
             use a model trained without --ego-state"
        ),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::backend::{BackendError, Query, Reply};

    /// A backend that only says how its model was trained.
    struct Trained(Option<bool>);

    impl Backend for Trained {
        fn name(&self) -> String {
            "local:m".into()
        }
        fn needs_images(&self) -> bool {
            false
        }
        fn trained_with_ego_state(&self) -> Option<bool> {
            self.0
        }
        fn answer(&self, _: &[Query<'_>]) -> Vec<Result<Reply, BackendError>> {
            Vec::new()
        }
    }

    #[test]
    fn a_run_must_ask_as_the_model_was_trained() {
        use EgoPrompts::{Flag, Never};
        for (trained, prompts, ok) in [
            (None, Flag(false), true),
            (None, Flag(true), true),
            (None, Never("drive"), true),
            (Some(true), Flag(true), true),
            (Some(false), Flag(false), true),
            (Some(false), Never("drive"), true),
            (Some(true), Flag(false), false),
            (Some(false), Flag(true), false),
            (Some(true), Never("drive"), false),
        ] {
            let got = check_ego_state(&Trained(trained), "m.safetensors", prompts);
            assert_eq!(got.is_ok(), ok, "{trained:?} {prompts:?}");
            if let Err(e) = got {
                let e = e.to_string();
                assert!(
                    e.starts_with("m.safetensors: the model was trained "),
                    "{e}"
                );
                let hint = match prompts {
                    Flag(true) => "leave out --ego-state",
                    Flag(false) => "give --ego-state",
                    Never(_) => "`drivelm drive` asks without it",
                };
                assert!(e.contains(hint), "{e}");
            }
        }
    }
}
