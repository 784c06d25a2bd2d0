#!/usr/bin/env bash
# Sets up a fresh Debian machine (scripts/setup.sh) and runs every test of the project:
# formatting, lints, the no_std Cortex-M build of the core, unit, property and CLI tests,
# and the QEMU tests (digest parity with the host, panic audit).
set -euo pipefail
cd "$(dirname "$0")/.."

bash scripts/setup.sh

started=$(date +%s)
# Each step says when it starts (seconds since the script began): where the time goes.
step() { printf '\n== %s  [%ss]\n' "$*" "$(($(date +%s) - started))"; }

step "format"
cargo fmt --all -- --check

step "lints (the fuzz targets too: run them with scripts/fuzz.sh)"
cargo clippy --workspace --all-targets -- -D warnings
# The firmware images only exist for the device target; lint them there too.
cargo clippy -p drivelm-firmware --bins --profile firmware --target thumbv7em-none-eabihf -- -D warnings

step "core builds for Cortex-M without alloc"
# The core is #![no_std]; tests may use std, nothing may use alloc (the firmware images,
# which have no global allocator, would not link if it did).
if grep -rnE 'extern crate alloc|\balloc::' core/src; then
  echo "core must not use alloc" >&2
  exit 1
fi
cargo build -p drivelm-core --target thumbv7em-none-eabihf --release
cargo build -p drivelm-core --target thumbv7em-none-eabihf --release --features defmt,serde,link

step "tests (host, QEMU)"
cargo test --workspace

step "all tests passed"
