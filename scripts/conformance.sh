#!/usr/bin/env bash
# Conformance checks against the real files of the public DriveLM release, expected in
# ../shared/drivelm (or the folder named by DRIVELM_SHARED), and against the reference
# implementation of the challenge metrics: the COCO caption evaluator from PyPI
# (pycocoevalcap 1.2, which runs Stanford's PTBTokenizer in Java) plus our Python harness
# of the official scoring algorithm (tests/reference/drivelm_reference.py).
# Every check fails loudly when its data or tool is missing.
set -euo pipefail
cd "$(dirname "$0")/.."

export DRIVELM_SHARED="${DRIVELM_SHARED:-$(cd .. && pwd)/shared/drivelm}"
if [ ! -f "$DRIVELM_SHARED/train_sample.json" ]; then
  echo "conformance: DriveLM reference files not found in $DRIVELM_SHARED" >&2
  exit 1
fi

step() { printf '\n== %s\n' "$*"; }

step "reference tools (Python 3, Java, pycocoevalcap 1.2 in target/conformance-venv)"
command -v python3 >/dev/null || { echo "conformance: python3 is required" >&2; exit 1; }
if ! command -v java >/dev/null; then
  bash scripts/setup.sh --java
fi
command -v java >/dev/null || { echo "conformance: java is required (scripts/setup.sh --java installs it)" >&2; exit 1; }
venv=target/conformance-venv
if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c "import pycocoevalcap, numpy" 2>/dev/null; then
  python3 -m venv "$venv" || { echo "conformance: python3 -m venv failed (Debian: apt-get install python3-venv)" >&2; exit 1; }
  "$venv/bin/pip" install --quiet --disable-pip-version-check "pycocoevalcap==1.2" numpy
fi
py="$venv/bin/python"
harness=tests/reference/drivelm_reference.py
java -version 2>&1 | head -n 1
"$py" -c "import pycocoevalcap, numpy; print('numpy', numpy.__version__)"

step "build"
cargo build --release --quiet -p drivelm --bin drivelm --example ptb_tokenize
bin=target/release/drivelm

step "Rust conformance tests"
cargo test --release -p drivelm-tests --features conformance --test conformance -- --nocapture

step "PTB tokenizer vs the Stanford jar"
"$py" "$harness" tokcheck target/release/examples/ptb_tokenize "$DRIVELM_SHARED" host/tests/data/ptb_jar_cases.json

step "challenge metrics vs the reference (1e-9), judge scores injected through the cache"
work=target/conformance-work
rm -rf "$work"
mkdir -p "$work"
gt="$DRIVELM_SHARED/test_eval.json"
files=("$DRIVELM_SHARED/output.json")
while IFS= read -r f; do files+=("$f"); done < <("$py" "$harness" derive "$DRIVELM_SHARED/output.json" "$gt" "$work/derived")
model=conformance-judge
for f in "${files[@]}"; do
  "$py" "$harness" inject "$f" "$gt" "$work/cache" "$model" >/dev/null
done
status=0
for f in "${files[@]}"; do
  "$py" "$harness" compare "$bin" "$f" "$gt" "$work/cache" "$model" 2> >(grep -v "PTBTokenizer tokenized" >&2) || status=1
done

step "METEOR through the jar of the wheel vs pycocoevalcap's Meteor"
for f in "$DRIVELM_SHARED/output.json" "$work/derived/perturbed.json"; do
  "$py" "$harness" meteor "$bin" "$f" "$gt" 2> >(grep -v "PTBTokenizer tokenized" >&2) || status=1
done
step "generator output read the way the official challenge scripts read it"
# A plain Python json.load with the field accesses of DriveLM's challenge/extract_data.py,
# compared with the official sample.
gen_dir="$work/generated"
mkdir -p "$gen_dir"
"$bin" generate --split train --scenes 2 --seed 1 --out "$gen_dir" --quiet
"$bin" generate --split ped --scenes 3 --seed 3 --out "$gen_dir" --quiet
python3 scripts/drivelm_conformance.py "$gen_dir/train.json" "$DRIVELM_SHARED/train_sample.json" || status=1
python3 scripts/drivelm_conformance.py "$gen_dir/ped.json" "$DRIVELM_SHARED/train_sample.json" || status=1

if [ "$status" -ne 0 ]; then
  echo "conformance: some checks differ from the reference (see above)" >&2
  exit 1
fi
echo "conformance: all checks passed"
