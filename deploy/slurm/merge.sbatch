#!/usr/bin/env bash
# The merge step after every array task: sums the shards' states into
# $SIMPPM_WORK/render.exr (and render.png, render.state).
#SBATCH --job-name=simppm-merge
set -euo pipefail
shopt -s nullglob
states=("$SIMPPM_WORK"/shard-*.state)
"$SIMPPM" merge "${states[@]}" --out "$SIMPPM_WORK/render.exr"
