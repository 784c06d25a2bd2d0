//! The `oracle` backend: every question answered with its ground truth. It is the upper
//! bound of every table and the test double of the whole pipeline: with it the challenge
//! accuracy and the behaviour accuracy must be 100 %, and the motion figures those of the
//! ground-truth behaviour (B*).

use super::{answer_in_parallel, Backend, BackendError, Query, Reply};

/// Answers with the query's ground truth.
#[derive(Debug, Clone, Copy, Default)]
pub struct Oracle;

impl Backend for Oracle {
    fn name(&self) -> String {
        "oracle".to_string()
    }

    fn needs_images(&self) -> bool {
        false
    }

    fn batches_across_frames(&self) -> bool {
        // A table look-up per question: nothing to gain from a chunk-wide batch.
        false
    }

    fn answer(&self, queries: &[Query<'_>]) -> Vec<Result<Reply, BackendError>> {
        answer_in_parallel(queries, |q| {
            q.truth.map(str::to_string).ok_or_else(|| {
                BackendError::Permanent(format!(
                    "{}: the oracle needs the ground truth, and this query has none",
                    q.id
                ))
            })
        })
    }
}
