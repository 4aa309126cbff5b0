#!/usr/bin/env bash
# Runs the whole test suite (the README's test command). Installs what the
# build needs when it is missing, then runs every test in release mode.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v cargo >/dev/null 2>&1; then
  echo "cargo not found: install Rust first (https://rustup.rs), then rerun" >&2
  exit 1
fi
if ! command -v cc >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ]; then SUDO=; else SUDO=sudo; fi
  $SUDO apt-get update && $SUDO apt-get install -y build-essential
fi
cargo test --workspace --release --locked "$@"
