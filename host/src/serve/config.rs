//! How the server listens and how much it takes on.

/// Default address: loopback only, since the server has no authentication; port 8000 is
/// where vLLM and llama.cpp's servers listen by default, so clients' defaults fit.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8000";
/// Default model name shown by `GET /v1/models`.
pub const DEFAULT_MODEL_NAME: &str = "drivelm";
/// Default worker threads, i.e. requests answered at once: enough to keep a remote or
/// batched backend busy; a local backend answers in microseconds either way.
pub const DEFAULT_WORKERS: usize = 4;
/// Default queue length: requests waiting for a worker before new ones get HTTP 429
/// (a few batches of a typical client's 8 concurrent requests).
pub const DEFAULT_QUEUE: usize = 64;
/// Default body limit: nuScenes camera frames are 1600x900 JPEGs of a few hundred kB, and
/// even re-encoded as PNG (4.3 MB of raw RGB, about half that compressed) six of them in
/// base64 (a third more) stay under about 20 MB; 32 MiB leaves room to spare.
pub const DEFAULT_MAX_BODY: usize = 32 << 20;
/// Default time a request body may take to arrive: the largest body (32 MiB) at about
/// half a megabyte per second, a slow link; past it the request gets HTTP 408 and the
/// connection is closed, so that a client that stops sending cannot hold one for ever.
pub const DEFAULT_BODY_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(60);

/// The server's settings.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServeConfig {
    /// Where to listen (`host:port`; port 0 picks a free one).
    pub addr: String,
    /// The model name `GET /v1/models` reports (a reply echoes the request's model).
    pub model_name: String,
    /// Worker threads answering chat requests.
    pub workers: usize,
    /// Chat requests that may wait for a worker (at least 1); past that they get HTTP 429
    /// at once.
    pub queue: usize,
    /// Largest request body read, bytes; longer ones get HTTP 413.
    pub max_body: usize,
    /// How long a request body may take to arrive; slower ones get HTTP 408.
    pub body_timeout: std::time::Duration,
}

impl ServeConfig {
    /// The defaults, serving `model_name`.
    pub fn new(model_name: impl Into<String>) -> Self {
        ServeConfig {
            addr: DEFAULT_ADDR.to_string(),
            model_name: model_name.into(),
            workers: DEFAULT_WORKERS,
            queue: DEFAULT_QUEUE,
            max_body: DEFAULT_MAX_BODY,
            body_timeout: DEFAULT_BODY_TIMEOUT,
        }
    }
}

impl Default for ServeConfig {
    fn default() -> Self {
        ServeConfig::new(DEFAULT_MODEL_NAME)
    }
}
