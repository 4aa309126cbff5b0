#!/usr/bin/env bash
# One task of a simppm render split by pass ranges across a Slurm job array.
# Task i (0-based SLURM_ARRAY_TASK_ID) of SLURM_ARRAY_TASK_COUNT renders its
# share of passes 1..SIMPPM_PASSES into $SIMPPM_WORK/shard-i.{exr,png,state}.
# Submitted by deploy/slurm/submit.sh; all settings come from the environment:
#   SIMPPM      path to the simppm binary (visible on every node)
#   SIMPPM_SCENE  scene file (empty: the embedded Cornell box)
#   SIMPPM_PASSES total passes; SIMPPM_WORK shared output directory
#   SIMPPM_ARGS   further render options, identical for every task (e.g. --photons 200000 --seed 1)
#SBATCH --job-name=simppm-shard
#SBATCH --cpus-per-task=1
set -euo pipefail
i=${SLURM_ARRAY_TASK_ID:?run me as a Slurm array task}
n=${SLURM_ARRAY_TASK_COUNT:?}
total=${SIMPPM_PASSES:?}
per=$(( (total + n - 1) / n ))
from=$(( i * per + 1 ))
to=$(( (i + 1) * per ))
if [ "$to" -gt "$total" ]; then to=$total; fi
if [ "$from" -gt "$to" ]; then
  echo "task $i: no passes left (total $total)"; exit 0
fi
# shellcheck disable=SC2086 # SIMPPM_ARGS is a list of options
"$SIMPPM" render ${SIMPPM_SCENE:+"$SIMPPM_SCENE"} $SIMPPM_ARGS \
  --threads "${SLURM_CPUS_PER_TASK:-1}" \
  --passes-from "$from" --passes-to "$to" \
  --out "$SIMPPM_WORK/shard-$i.exr"
