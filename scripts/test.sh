#!/usr/bin/env bash
# Runs the whole test suite (the README's test command): every unit,
# integration and CLI test in release mode. Installs what the build needs
# when it is missing. Extra arguments go to `cargo test`.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/ensure-toolchain.sh
cargo test --workspace --release --locked "$@"
