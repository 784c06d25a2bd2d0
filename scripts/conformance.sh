#!/usr/bin/env bash
# Conformance checks against the real files of the public DriveLM release, expected in
# ../shared/drivelm (or the folder named by DRIVELM_SHARED), and against the reference
# implementation of the challenge metrics: the COCO caption evaluator from PyPI
# (pycocoevalcap 1.2, which runs Stanford's PTBTokenizer in Java) plus our Python harness
# of the official scoring algorithm (tests/reference/drivelm_reference.py); and the agent's
# OpenAI-compatible server against the official `openai` Python client from PyPI; and the
# UniAD planning-metric collision against our port of UniAD's code
# (tests/reference/uniad_reference.py, with OpenCV 4.10 and scikit-image 0.26 from PyPI).
# Every check fails loudly when its data or tool is missing.
set -euo pipefail
cd "$(dirname "$0")/.."

export DRIVELM_SHARED="${DRIVELM_SHARED:-$(cd .. && pwd)/shared/drivelm}"
if [ ! -f "$DRIVELM_SHARED/train_sample.json" ]; then
  echo "conformance: DriveLM reference files not found in $DRIVELM_SHARED" >&2
  exit 1
fi

started=$(date +%s)
# Each step says when it starts (seconds since the script began): where the time goes.
step() { printf '\n== %s  [%ss]\n' "$*" "$(($(date +%s) - started))"; }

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

step "build (the test profile: after scripts/test.sh everything is already built)"
# The same build as the test run (bins, examples and tests of the workspace), not a second
# full build of the dependencies in another profile.
cargo test --workspace --no-run --quiet
bin=target/debug/drivelm
for b in "$bin" target/debug/drivelm-quantize target/debug/examples/ptb_tokenize; do
  [ -x "$b" ] || { echo "conformance: $b was not built" >&2; exit 1; }
done

step "Rust conformance tests"
# Selected across the workspace (not `-p drivelm-tests`), so that every dependency keeps
# the features of the test build and only the conformance test itself is compiled.
cargo test --workspace --features drivelm-tests/conformance --test conformance -- --nocapture

step "PTB tokenizer vs the Stanford jar"
"$py" "$harness" tokcheck target/debug/examples/ptb_tokenize "$DRIVELM_SHARED" host/tests/data/ptb_jar_cases.json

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

step "UniAD's planning-metric collision vs a port of UniAD's code (OpenCV 4.10, scikit-image 0.26)"
# The versions UniAD's figures were computed with: OpenCV 4.11 and later fill polygons
# differently (core/src/collision/uniad/fill_poly.rs).
if ! "$py" -c "import cv2, skimage; assert cv2.__version__ == '4.10.0' and skimage.__version__ == '0.26.0'" 2>/dev/null; then
  "$venv/bin/pip" install --quiet --disable-pip-version-check "opencv-python-headless==4.10.0.84" "scikit-image==0.26.0"
fi
"$py" -c "import cv2, skimage; print('opencv', cv2.__version__, 'scikit-image', skimage.__version__)"
uref=tests/reference/uniad_reference.py
uq="$work/uniad"
mkdir -p "$uq"
# 5,000 random cases (rotated agents of every size, five ego boxes) and the boundary sweep:
# every step's point and box flags and the excluded steps.
"$py" "$uref" random "$uq" --cases 5000 --seed 17 >/dev/null
"$py" "$uref" sweep "$uq" >/dev/null
for f in "$uq"/random-*.json "$uq"/sweep-*.json; do
  "$bin" analyze "$f" --json --uniad-frames "$f.inputs" > "$f.report"
  "$py" "$uref" check-analyze "$f.inputs" "$f.report" || status=1
done
# eval-motion on a val split: every row's UniAD columns, read both ways.
"$bin" generate --split val --scenes 2 --seed 5 --out "$gen_dir" --quiet
"$bin" train-motion --data "$gen_dir" --out "$uq/motion.safetensors" --steps 60 --batch 64 --eval-every 1000 --qat-steps 0 --quiet >/dev/null
target/debug/drivelm-quantize "$uq/motion.safetensors" --dtype q4_0 -o "$uq/motion-q4_0.dlmc" >/dev/null
for averaging in uniad stp3; do
  "$bin" eval-motion --data "$gen_dir" --model "$uq/motion.safetensors" --averaging "$averaging" --uniad-frames "$uq/frames-$averaging.json" --json >/dev/null
  "$py" "$uref" check-rows "$uq/frames-$averaging.json" || status=1
done

step "drivelm serve answers the official openai Python client (an image question, plain and streamed)"
if ! "$py" -c "import openai" 2>/dev/null; then
  "$venv/bin/pip" install --quiet --disable-pip-version-check "openai==3.69.1"
fi
"$py" -c "import openai; print('openai', openai.__version__)"
"$bin" fit-prior --data "$gen_dir" --split train --out "$work/prior.json"
# A real prompt of the agent: a question with its graph parents' QAs as context.
"$bin" export-pairs --data "$gen_dir" --split train --context graph --out "$work/pairs.jsonl" >/dev/null
prompt=$("$py" -c 'import json,sys
for line in open(sys.argv[1]):
    p = json.loads(line)["prompt"]
    if p.startswith("Context: ") and "<c" in p:
        print(p, end=""); break' "$work/pairs.jsonl")
[ -n "$prompt" ] || { echo "conformance: no context prompt in the exported pairs" >&2; exit 1; }
expected=$("$bin" ask --backend prior --prior "$work/prior.json" "$prompt")
"$bin" serve --backend prior --prior "$work/prior.json" --addr 127.0.0.1:0 2>"$work/serve.log" &
serve_pid=$!
trap 'kill "$serve_pid" 2>/dev/null || true' EXIT
url=""
for _ in $(seq 1 100); do
  url=$(grep -o 'http://[0-9.:]*/v1' "$work/serve.log" || true)
  [ -n "$url" ] && break
  kill -0 "$serve_pid" 2>/dev/null || { cat "$work/serve.log" >&2; echo "conformance: drivelm serve exited" >&2; exit 1; }
  sleep 0.1
done
[ -n "$url" ] || { cat "$work/serve.log" >&2; echo "conformance: drivelm serve did not start" >&2; exit 1; }
"$py" tests/reference/openai_client_check.py "$url" "$expected" --prompt "$prompt" || status=1
kill -INT "$serve_pid"
wait "$serve_pid" || { echo "conformance: drivelm serve did not shut down cleanly" >&2; status=1; }
trap - EXIT

step "the local model's tokenizer.json read by Python's tokenizers (same ids, same text back)"
if ! "$py" -c "import tokenizers; assert tokenizers.__version__ == '0.23.2'" 2>/dev/null; then
  "$venv/bin/pip" install --quiet --disable-pip-version-check "tokenizers==0.23.2"
fi
"$bin" train-tokenizer --data "$gen_dir" --split train --out "$work/tokenizer.json"
# Real prompts and answers of the exported pairs, and texts outside the training language.
"$py" -c 'import json,sys
texts = []
for i, line in enumerate(open(sys.argv[1])):
    if i >= 400: break
    p = json.loads(line)
    texts += [p["prompt"], p["answer"]]
texts += ["naïve ✓ <c12,CAM_BACK,-3.25,1024> 007\t\r\n", "<|image|>Question: x<|end|>", ""]
json.dump(texts, open(sys.argv[2], "w"))' "$work/pairs.jsonl" "$work/tok-texts.json"
"$bin" tokenize --tokenizer "$work/tokenizer.json" --texts "$work/tok-texts.json" > "$work/tok-ids.json"
"$py" tests/reference/tokenizer_check.py "$work/tokenizer.json" "$work/tok-texts.json" "$work/tok-ids.json" || status=1

if [ "$status" -ne 0 ]; then
  echo "conformance: some checks differ from the reference (see above)" >&2
  exit 1
fi
echo "conformance: all checks passed"
