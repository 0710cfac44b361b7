#!/bin/bash
# One shard of a neumann render per task of a Slurm job array.
#
#   sbatch --array=0-15 render-array.sbatch SCENE SPP OUTDIR [render flags...]
#
# Task k renders shard k of N (N = the array's task count) of SPP samples per pixel, with
# `neumann render --shard auto`, which reads SLURM_ARRAY_TASK_ID, SLURM_ARRAY_TASK_MIN and
# SLURM_ARRAY_TASK_COUNT, and writes OUTDIR/part-k.nfilm. Merge them with merge.sbatch.
#SBATCH --job-name=neumann-shard
#SBATCH --cpus-per-task=2
#SBATCH --output=neumann-shard-%A_%a.log
set -euo pipefail
scene=$1 spp=$2 out=$3
shift 3
mkdir -p "$out"
exec "${NEUMANN:-neumann}" render "$scene" --spp "$spp" --shard auto --quiet \
    --threads "${SLURM_CPUS_PER_TASK:-1}" \
    --partial "$out/part-${SLURM_ARRAY_TASK_ID}.nfilm" "$@"
