//! The server's chat endpoint past the socket, on an arbitrary request body: the JSON body,
//! the messages and their parts, the images' data URLs, the prompt read back into context
//! pairs and a question, and the `prior` backend's answer to it (the server's backend, fitted
//! once on a generated train scene). Every body gets a reply or an API error with an HTTP
//! error status, never a panic (a panic aborts the fuzzer, even one the server would catch).
#![no_main]

use drivelm::agent::backend::prior::{fit, Prior};
use drivelm::agent::backend::Backend;
use drivelm::gvqa_gen::generate::generate;
use drivelm::gvqa_gen::splits::Split;
use drivelm::serve::config::DEFAULT_MAX_BODY;
use drivelm::serve::handler::Service;
use libfuzzer_sys::fuzz_target;
use std::sync::{Arc, OnceLock};

/// The service, with a prior fitted on one generated train scene (made once, in a
/// temporary folder).
fn service() -> &'static Service {
    static SERVICE: OnceLock<Service> = OnceLock::new();
    SERVICE.get_or_init(|| {
        let dir = tempfile::tempdir().expect("a temporary folder");
        generate(Split::Train, 1, 3, dir.path(), |_| {}).expect("generate");
        let data = drivelm::dataset::read_dataset(&dir.path().join("train.json")).expect("read");
        let prior = Prior::new(fit(&data, "train.json").expect("fit")).expect("prior");
        let backend: Arc<dyn Backend> = Arc::new(prior);
        Service::new(backend, "prior".to_string(), DEFAULT_MAX_BODY)
    })
}

fuzz_target!(|body: &[u8]| {
    if let Err(e) = service().chat_body(body) {
        assert!((400..600).contains(&e.status), "status {}", e.status);
        assert!(!e.message.is_empty());
    }
});
