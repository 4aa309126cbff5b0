#!/usr/bin/env bash
# Builds simppm and renders the embedded Cornell box to cornell-box.exr (and
# the PNG preview cornell-box.png). Installs what the build needs when it is
# missing: a C toolchain for linking (Debian/Ubuntu: build-essential) and Rust.
# Extra arguments go to `simppm render`.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/ensure-toolchain.sh
cargo build --release --locked -p simppm
./target/release/simppm render --out cornell-box.exr "$@"
