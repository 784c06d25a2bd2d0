#!/usr/bin/env bash
# Benchmark of `drivelm eval` against the reference (the COCO caption evaluator with Java
# and our harness of the official scoring) on the DriveLM sample replicated 50 times,
# side by side in one run: prints both wall times and the ratio.
# Needs what scripts/conformance.sh installs (it creates target/conformance-venv).
set -euo pipefail
cd "$(dirname "$0")/.."
export DRIVELM_SHARED="${DRIVELM_SHARED:-$(cd .. && pwd)/shared/drivelm}"
py=target/conformance-venv/bin/python
[ -x "$py" ] || { echo "bench: run scripts/conformance.sh first (it sets up the reference)" >&2; exit 1; }
harness=tests/reference/drivelm_reference.py
cargo build --release --quiet -p drivelm --bin drivelm
work=target/bench-eval
rm -rf "$work"
"$py" "$harness" replicate "$DRIVELM_SHARED/output.json" "$DRIVELM_SHARED/test_eval.json" "${REPLICAS:-50}" "$work"
"$py" "$harness" inject "$work/output.json" "$work/test_eval.json" "$work/cache" bench-judge >/dev/null
echo "input: ${REPLICAS:-50} x the sample ($(du -h "$work/output.json" | cut -f1) of predictions)"
"$py" "$harness" timeit target/release/drivelm "$work/output.json" "$work/test_eval.json" "$work/cache" bench-judge "${RUNS:-3}"
