#!/usr/bin/env bash
# Checks that a build on a machine without the shaderc/glslang/SPIRV-Tools
# archives stops with simppm's message naming the packages to install, not
# with shaderc-sys's fallback ("couldn't find required command: cmake").
# The missing packages are simulated by pointing SHADERC_LIB_DIR at an empty
# directory (without .cargo/config.toml's override of shaderc-sys's build
# script, shaderc-sys would fall back to building from source there, as on a
# fresh machine); the build runs in a target directory of its own.
set -euo pipefail
cd "$(dirname "$0")/.."
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mkdir "$work/empty"
status=0
SHADERC_LIB_DIR="$work/empty" CARGO_TARGET_DIR="$work/target" \
  cargo build --release --locked >"$work/log" 2>&1 || status=$?
if [ "$status" -eq 0 ]; then
  echo "check-build-message: the build succeeded without the archives" >&2
  exit 1
fi
for want in "sudo apt-get install" "libshaderc-dev glslang-dev spirv-tools" "libshaderc_combined.a"; do
  if ! grep -qF "$want" "$work/log"; then
    echo "check-build-message: the failed build did not say '$want'; it said:" >&2
    tail -40 "$work/log" >&2
    exit 1
  fi
done
if grep -q "couldn't find required command" "$work/log"; then
  echo "check-build-message: shaderc-sys's fallback ran before the preflight check:" >&2
  tail -40 "$work/log" >&2
  exit 1
fi
echo "check-build-message: a build without the archives stops and names the packages"
