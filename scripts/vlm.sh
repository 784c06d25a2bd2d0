#!/usr/bin/env bash
# The local vision-language model's recipe and evaluation (docs/vlm.md).
#
#   bash scripts/vlm.sh train [DIR]   data, tokenizer, the model and the prior into DIR
#                                     (default target/vlm): the recipe of the model whose
#                                     figures docs/vlm.md gives (not shipped)
#   bash scripts/vlm.sh eval MODEL [DIR]
#                                     the evaluation on splits of seed 31 (never used for
#                                     training or tuning): the context ablation on val and
#                                     ped beside the prior and the oracle, the zero-shot
#                                     camera setup, and the challenge subset's scores
#
# Seeds: train 1 (12 scenes), the held-out loss during training val 2, evaluation 31.
# Set EGO_STATE=0 for the paper-faithful setting (image and questions only).
set -euo pipefail
cd "$(dirname "$0")/.."
bin=target/release/drivelm
cargo build -q --release -p drivelm
ego=(--ego-state)
if [ "${EGO_STATE:-1}" = 0 ]; then ego=(); fi

case "${1:-}" in
  train)
    dir=${2:-target/vlm}
    "$bin" generate --split train --scenes 12 --seed 1 --out "$dir/data" --quiet
    "$bin" generate --split val --scenes 1 --seed 2 --out "$dir/data" --quiet
    "$bin" train-tokenizer --data "$dir/data" --out "$dir/tokenizer.json"
    # 9,000 steps: 46 minutes on the 2-core EPYC of docs/vlm.md, start to end.
    "$bin" train-vlm --data "$dir/data" --tokenizer "$dir/tokenizer.json" --val-split val \
      "${ego[@]}" --steps "${STEPS:-9000}" --out "$dir/vlm.safetensors"
    "$bin" fit-prior --data "$dir/data" --split train --out "$dir/prior.json"
    ;;
  eval)
    model=${2:?usage: scripts/vlm.sh eval MODEL [DIR]}
    dir=${3:-target/vlm}
    prior="$dir/prior.json"
    [ -f "$prior" ] || { echo "vlm.sh: $prior is missing (run: scripts/vlm.sh train)" >&2; exit 1; }
    "$bin" generate --split val --scenes 1 --seed 31 --out "$dir/eval" --quiet
    "$bin" generate --split ped --scenes 4 --seed 31 --out "$dir/eval" --quiet
    "$bin" generate --split val --scenes 1 --seed 31 --sensor zero-shot --out "$dir/eval-zero-shot" --quiet
    local=(--backend local --vlm "$model" "${ego[@]}")
    "$bin" ablate --data "$dir/eval" "${local[@]}" --question-wise --quiet --out "$dir/ablate-local"
    "$bin" ablate --data "$dir/eval" --backend prior --prior "$prior" --quiet --out "$dir/ablate-prior"
    "$bin" ablate --data "$dir/eval-zero-shot" --splits val "${local[@]}" --quiet --out "$dir/ablate-zero-shot"
    for b in local prior oracle; do
      case $b in
        local) args=("${local[@]}") ;;
        prior) args=(--backend prior --prior "$prior") ;;
        oracle) args=(--backend oracle) ;;
      esac
      "$bin" agent --data "$dir/eval" --split val "${args[@]}" --context graph \
        --questions challenge --quiet --out "$dir/challenge-$b"
    done
    ;;
  *)
    sed -n '2,15p' "$0" >&2
    exit 2
    ;;
esac
