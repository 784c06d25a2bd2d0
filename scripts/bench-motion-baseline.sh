#!/usr/bin/env bash
# The host motion bench with an earlier commit's path as one more row, measured in the same
# run, turn by turn (issue 18's "1.5x today's, side by side with the previous path").
#
#   bash scripts/bench-motion-baseline.sh [REV]
#
# REV defaults to c573e5d, main as issue 18 was filed against it (the Cortex-M4 at 8.73 M
# instructions per trajectory, the host on the row-major kernels). The script checks REV out
# in a temporary worktree, builds host/examples/motion_probe.rs there (that file uses only
# the planner API every commit since the motion runtime has), and runs
# `cargo bench -p drivelm --bench motion_speed` here with BASELINE_PROBE pointing at it.
# DRIVELM_KERNEL passes through (avx2-fma pins this tree's kernels to AVX2; the probe takes
# the best kernel its commit knows, AVX2 on a host without AVX-512). The bench and the probe
# run pinned to one core (BASELINE_PIN, default 0; empty to let them float): the probe waits
# on its pipe between turns, and woken on the other core its rounds scattered (packed vs the
# baseline 1.86x to 2.77x on a 2-core VM); pinned, the rounds agreed within 1 %.
set -euo pipefail
rev="${1:-c573e5d}"
pin="${BASELINE_PIN-0}"
root="$(cd "$(dirname "$0")/.." && pwd)"
work="$(mktemp -d)"
cleanup() {
    git -C "$root" worktree remove --force "$work/tree" 2>/dev/null || true
    rm -rf "$work"
}
trap cleanup EXIT
git -C "$root" worktree add --detach "$work/tree" "$rev" >/dev/null
mkdir -p "$work/tree/host/examples"
cp "$root/host/examples/motion_probe.rs" "$work/tree/host/examples/motion_probe.rs"
# The baseline's own target directory, kept between runs (its build takes minutes).
target="${BASELINE_TARGET_DIR:-$root/target/baseline-$rev}"
(cd "$work/tree" && CARGO_TARGET_DIR="$target" cargo build --release -q -p drivelm --example motion_probe)
cp "$target/release/examples/motion_probe" "$work/motion_probe"
cd "$root"
BASELINE_PROBE="$work/motion_probe" BASELINE_LABEL="$rev" ${pin:+taskset -c "$pin"} cargo bench -q -p drivelm --bench motion_speed
