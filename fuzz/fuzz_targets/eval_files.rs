//! An evaluation file and a prediction file from arbitrary bytes (split at the first NUL):
//! parsing, id checks, the graph rule and every metric either succeed or return an error,
//! never panic.
#![no_main]

use drivelm::dataset::{EvalData, PredictedAnswer};
use drivelm::eval::judge::Judge;
use drivelm::eval::{challenge, official};
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let (gt, preds) = match data.iter().position(|&b| b == 0) {
        Some(i) => (&data[..i], &data[i + 1..]),
        None => (data, &b"[]"[..]),
    };
    let (gp, pp) = (Path::new("gt.json"), Path::new("pred.json"));
    let Ok(gt) = drivelm::json::from_slice_borrowed::<EvalData<'_>>(gp, gt) else {
        return;
    };
    let Ok(preds) = drivelm::json::from_slice_borrowed::<Vec<PredictedAnswer<'_>>>(pp, preds)
    else {
        return;
    };
    let Ok(index) = official::index_by_id(pp, &preds) else {
        return;
    };
    let Ok(items) = official::select(pp, &preds, &index, gp, &gt) else {
        return;
    };
    let judge = Judge {
        model: "m".into(),
        cache: None,
        client: None,
    };
    let _ = challenge::compute(&items, &judge);
});
