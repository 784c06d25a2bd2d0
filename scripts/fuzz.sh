#!/usr/bin/env bash
# Runs a cargo-fuzz target of a parser of untrusted bytes.
#   bash scripts/fuzz.sh container [SECONDS]          (model container parser)
#   bash scripts/fuzz.sh behavior_text [SECONDS]      (behaviour sentence / choice parsers)
#   bash scripts/fuzz.sh trajectory_tokens [SECONDS]  (trajectory token decoder)
#   bash scripts/fuzz.sh ptb_tokenize [SECONDS]       (the evaluation's PTB tokenizer)
#   bash scripts/fuzz.sh eval_files [SECONDS]         (evaluation + prediction files)
#   bash scripts/fuzz.sh judge_reply [SECONDS]        (the judge's reply parser)
#   bash scripts/fuzz.sh motion_model [SECONDS]       (motion runtime on patched shipped models)
#   bash scripts/fuzz.sh link_frames [SECONDS]        (the host <-> module link's frame decoder)
# Needs a nightly toolchain (sanitizers) and cargo-fuzz; installs cargo-fuzz when missing.
# Seeds the container corpus with a real container made by drivelm-quantize.
set -euo pipefail
cd "$(dirname "$0")/.."
target="${1:?usage: scripts/fuzz.sh TARGET [SECONDS]}"
seconds="${2:-600}"

rustup toolchain list | grep -q '^nightly' || {
  echo "fuzz: a nightly toolchain is required (rustup toolchain install nightly)" >&2
  exit 1
}
command -v cargo-fuzz >/dev/null 2>&1 || cargo install cargo-fuzz

corpus="fuzz/corpus/$target"
mkdir -p "$corpus"
if [ "$target" = container ] && [ -z "$(ls -A "$corpus")" ]; then
  tmp=$(mktemp -d)
  python3 - "$tmp" <<'PY'
import json, struct, sys, random
random.seed(3)
out = sys.argv[1]
tensors = {"layers.0.w": (8, 64), "norm": (16,), "head": (4, 32)}
header, data = {}, b""
for name, shape in tensors.items():
    n = 1
    for d in shape:
        n *= d
    b = struct.pack("<%df" % n, *[random.uniform(-1, 1) for _ in range(n)])
    header[name] = {"dtype": "F32", "shape": list(shape), "data_offsets": [len(data), len(data) + len(b)]}
    data += b
header["__metadata__"] = {
    "drivelm.tokenizer": json.dumps({"x": {"min": -16.0, "max": 16.0, "bins": 256}, "y": {"min": -4.0, "max": 64.0, "bins": 256}, "offset": 0}),
    "drivelm.params": json.dumps({"d_model": 64, "eps": 1e-5}),
}
h = json.dumps(header).encode()
h += b" " * ((8 - len(h) % 8) % 8)
open(out + "/seed.safetensors", "wb").write(struct.pack("<Q", len(h)) + h + data)
PY
  cargo run -q --release -p drivelm-quantize -- "$tmp/seed.safetensors" --dtype q4_0 --rule 'head=q8_0' -q -o "$tmp/seed.dlmc"
  { printf '\x00'; cat "$tmp/seed.dlmc"; } > "$corpus/seed-crc-kept"
  { printf '\x01'; cat "$tmp/seed.dlmc"; } > "$corpus/seed-crc-fixed"
  rm -rf "$tmp"
fi
cargo +nightly fuzz run "$target" "$corpus" -- -max_total_time="$seconds" -print_final_stats=1
