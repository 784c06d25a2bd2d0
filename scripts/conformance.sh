#!/usr/bin/env bash
# Conformance checks against the real files of the public DriveLM release, expected in
# ../shared/drivelm (or the folder named by DRIVELM_SHARED). Fails when they are missing.
set -euo pipefail
cd "$(dirname "$0")/.."

export DRIVELM_SHARED="${DRIVELM_SHARED:-$(cd .. && pwd)/shared/drivelm}"
if [ ! -f "$DRIVELM_SHARED/train_sample.json" ]; then
  echo "conformance: DriveLM reference files not found in $DRIVELM_SHARED" >&2
  exit 1
fi
cargo test -p drivelm-tests --features conformance --test conformance -- --nocapture
