#!/bin/bash
# Merges the shards of render-array.sbatch once they have all finished:
#
#   sbatch --dependency=afterok:JOBID merge.sbatch OUTDIR IMAGE.png [IMAGE.exr]
#
# `neumann merge` refuses (exit 2) films of different scenes or settings, overlaps, gaps,
# and damaged files, naming them.
#SBATCH --job-name=neumann-merge
#SBATCH --output=neumann-merge-%j.log
set -euo pipefail
out=$1 png=$2
args=(-o "$png")
if [ $# -ge 3 ]; then args+=(--hdr "$3"); fi
exec "${NEUMANN:-neumann}" merge "$out"/part-*.nfilm "${args[@]}" --partial "$out/merged.nfilm"
