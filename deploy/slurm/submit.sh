#!/bin/bash
# Submits a sharded render and its merge to Slurm: an N-task array, then a merge job that
# waits for every task to succeed.
#
#   deploy/slurm/submit.sh SCENE SPP SHARDS OUTDIR IMAGE.png [render flags...]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
scene=$1 spp=$2 shards=$3 out=$4 png=$5
shift 5
array=$(sbatch --parsable --array=0-$((shards - 1)) "$here/render-array.sbatch" \
    "$scene" "$spp" "$out" "$@")
merge=$(sbatch --parsable --dependency=afterok:"$array" "$here/merge.sbatch" \
    "$out" "$png" "${png%.png}.exr")
echo "array job $array ($shards shards), merge job $merge"
