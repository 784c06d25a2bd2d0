#!/usr/bin/env bash
# Installs what DriveLM-RS needs on a Debian machine that has Rust through rustup:
# the Cortex-M target, rustfmt and clippy, QEMU for the device tests and headless Chromium
# for the report test (it renders `drivelm report`'s page).
# Safe to run again: it only installs what is missing. Run as root (or with sudo available).
# `setup.sh --java` installs only what the conformance checks need beyond Rust: a Java
# runtime (for Stanford's PTBTokenizer) and Python's venv module.
set -euo pipefail

need_apt=()
if [ "${1:-}" = "--java" ]; then
  command -v java >/dev/null 2>&1 || need_apt+=(default-jre-headless)
  python3 -m venv --help >/dev/null 2>&1 || need_apt+=(python3-venv)
else
  command -v qemu-system-arm >/dev/null 2>&1 || need_apt+=(qemu-system-arm)
  command -v chromium >/dev/null 2>&1 || need_apt+=(chromium)
fi

if ((${#need_apt[@]})); then
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  echo "setup: installing ${need_apt[*]} (apt)"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${need_apt[@]}"
fi

if [ "${1:-}" = "--java" ]; then
  exit 0
fi

rustup target list --installed | grep -qx thumbv7em-none-eabihf || rustup target add thumbv7em-none-eabihf
for component in rustfmt clippy; do
  rustup component list --installed | grep -q "^${component}" || rustup component add "$component"
done

qemu-system-arm --version | head -n 1
chromium --version
