#!/usr/bin/env bash
# Submits a simppm render as a Slurm job array of TASKS pass ranges plus a
# dependent merge step; prints the merge job's id.
#   deploy/slurm/submit.sh TASKS PASSES WORKDIR [SCENE] [-- RENDER OPTIONS...]
# e.g. deploy/slurm/submit.sh 8 1024 /shared/run1 scenes/cornell-glass/cornell-glass.toml -- --photons 500000
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
tasks=${1:?tasks}; passes=${2:?passes}; work=${3:?work directory}; shift 3
scene=
if [ $# -gt 0 ] && [ "$1" != "--" ]; then scene=$(realpath "$1"); shift; fi
if [ $# -gt 0 ] && [ "$1" = "--" ]; then shift; fi
mkdir -p "$work"
work=$(realpath "$work")
export SIMPPM=${SIMPPM:-$(command -v simppm || realpath "$here/../../target/release/simppm")}
export SIMPPM_SCENE=$scene SIMPPM_PASSES=$passes SIMPPM_WORK=$work SIMPPM_ARGS="$*"
array=$(sbatch --parsable --export=ALL --array="0-$((tasks - 1))" \
  --output="$work/shard-%a.log" "$here/render-array.sbatch")
sbatch --parsable --export=ALL --dependency="afterok:$array" \
  --output="$work/merge.log" "$here/merge.sbatch"
