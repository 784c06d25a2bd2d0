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
#   bash scripts/fuzz.sh drivelm_data [SECONDS]       (a DriveLM v1.1 file through the agent)
#   bash scripts/fuzz.sh chat_request [SECONDS]       (the server's chat endpoint, past the socket)
#   bash scripts/fuzz.sh prior_file [SECONDS]         (a fitted prior file, then its answers)
#   bash scripts/fuzz.sh tokenizer_file [SECONDS]     (the local model's tokenizer.json)
#   bash scripts/fuzz.sh vlm_checkpoint [SECONDS]     (the local model's checkpoint reader, damaged files)
# Needs a nightly toolchain (sanitizers) and cargo-fuzz; installs cargo-fuzz when missing.
# Seeds an empty corpus with real files: a container made by drivelm-quantize, key frames
# of a generated split (and of ../shared, if there), a fitted prior, a trained tokenizer,
# a request as the `openai` backend sends it, one checkpoint damage of each kind.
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
# A one-scene generated split, for the seeds of the targets that read generated files.
generated() {
  cargo run -q --release -p drivelm -- generate --split "$1" --scenes 1 --seed 5 --out "$2" --quiet
}
if [ -z "$(ls -A "$corpus")" ]; then
  tmp=$(mktemp -d)
  case "$target" in
  drivelm_data)
    generated val "$tmp"
    # Small seeds run fast: a few key frames, at most four QAs of each stage.
    python3 - "$tmp/val.json" "$corpus/generated" ../shared/drivelm/train_sample.json "$corpus/official" <<'PY'
import json, os, sys
def cut(src, dst, frames):
    data = json.load(open(src))
    scene_id, scene = next(iter(data.items()))
    keys = list(scene["key_frames"])[:frames]
    scene["key_frames"] = {k: scene["key_frames"][k] for k in keys}
    for f in scene["key_frames"].values():
        f["QA"] = {stage: qas[:4] for stage, qas in f["QA"].items()}
    json.dump({scene_id: scene}, open(dst, "w"))
cut(sys.argv[1], sys.argv[2], 2)
if os.path.exists(sys.argv[3]):
    cut(sys.argv[3], sys.argv[4], 1)
PY
    ;;
  prior_file)
    generated train "$tmp"
    cargo run -q --release -p drivelm -- fit-prior --data "$tmp" --split train --out "$corpus/fitted"
    ;;
  tokenizer_file)
    generated train "$tmp"
    cargo run -q --release -p drivelm -- train-tokenizer --data "$tmp" --split train --out "$corpus/trained"
    ;;
  chat_request)
    # A request as the `openai` backend sends it: a labelled image and a prompt with context.
    python3 - "$corpus/openai-backend" <<'PY'
import base64, json, struct, sys, zlib
def chunk(kind, data):
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 1, 1, 8, 2, 0, 0, 0)) \
    + chunk(b"IDAT", zlib.compress(b"\x00\x10\x20\x30")) + chunk(b"IEND", b"")
url = "data:image/png;base64," + base64.b64encode(png).decode()
body = {"model": "prior", "temperature": 0, "max_tokens": 64, "messages": [
    {"role": "system", "content": "You are a driving assistant."},
    {"role": "user", "content": [
        {"type": "text", "text": "CAM_FRONT:"},
        {"type": "image_url", "image_url": {"url": url}},
        {"type": "text", "text": "Context: Q: What is the moving status of <c1,CAM_FRONT,812.5,401.0>? A: Going ahead.\nQuestion: Predict the behavior of the ego vehicle."}]}]}
open(sys.argv[1], "w").write(json.dumps(body))
PY
    ;;
  vlm_checkpoint)
    # One seed of each damage (the first byte): patches anywhere, patches in the header, a
    # configuration, a tokenizer (the target's own, so the seed loads).
    printf '\000\020\000\000\377' > "$corpus/patch-anywhere"
    printf '\001\010\000\000\175' > "$corpus/patch-header"
    printf '\002{"image_size":16,"patch":8,"d_model":8,"n_layers":1,"n_heads":2,"d_ff":16,"vocab":280,"max_text":32}' > "$corpus/config"
    printf '\003{"version":"1.0"}' > "$corpus/tokenizer"
    ;;
  esac
  rm -rf "$tmp"
fi
cargo +nightly fuzz run "$target" "$corpus" -- -max_total_time="$seconds" -print_final_stats=1
