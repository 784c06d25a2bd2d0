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

# The generator's output read by a plain Python json.load with the field accesses of the
# official DriveLM challenge/extract_data.py, and compared with the official sample.
command -v python3 >/dev/null 2>&1 || { echo "conformance: python3 is required" >&2; exit 1; }
gen_dir="$(mktemp -d)"
trap 'rm -rf "$gen_dir"' EXIT
cargo run --release -q -p drivelm -- generate --split train --scenes 2 --seed 1 --out "$gen_dir" --quiet
cargo run --release -q -p drivelm -- generate --split ped --scenes 3 --seed 3 --out "$gen_dir" --quiet
python3 scripts/drivelm_conformance.py "$gen_dir/train.json" "$DRIVELM_SHARED/train_sample.json"
python3 scripts/drivelm_conformance.py "$gen_dir/ped.json" "$DRIVELM_SHARED/train_sample.json"
