#!/usr/bin/env bash
# Full-size conformance of the Vulkan search (minutes on lavapipe, so not
# part of scripts/test.sh): every built-in scene at its own resolution with
# 200 000 x {1, 4, 16} photon paths at passes 1 and 1024, Vulkan against the
# CPU twins level by level, then pair counts and radiance bits against the
# recursive search; then one query among 2M photons and 1M queries on one
# point against brute force. Prints one line per case.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/ensure-toolchain.sh
exec cargo test --release --locked --test vulkan_search -- --ignored --nocapture --test-threads 1 full_size_passes_of_every_built_in_scene million_scale_clouds
