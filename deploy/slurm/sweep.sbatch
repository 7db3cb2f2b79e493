#!/bin/bash
# One shard of an auvswarm sweep per task of a Slurm job array: task K of N runs the runs
# with index ≡ K (mod N) into DIR/shard-K. `submit` (beside this file) submits the array
# and the merge job after it; by hand:
#
#   sbatch --array=0-3 --cpus-per-task=4 sweep.sbatch SPEC DIR
#   sbatch --dependency=afterok:ARRAY_JOB_ID merge.sbatch DIR 4
#
# The binary is $AUVSWARM_BIN (default: auvswarm on PATH); DIR must be on a file system
# every node sees. The shard comes from the array's own variables (SLURM_ARRAY_TASK_ID
# less SLURM_ARRAY_TASK_MIN, of SLURM_ARRAY_TASK_COUNT), so --array=1-4 works too; an
# array with a step is refused.
#SBATCH --job-name=auvswarm-sweep
#SBATCH --output=auvswarm-sweep-%A_%a.out
set -euo pipefail

if [ $# -ne 2 ]; then
  echo "usage: sbatch --array=0-N-1 [--cpus-per-task=C] sweep.sbatch SPEC DIR" >&2
  exit 2
fi
spec=$1
dir=$2
if [ -z "${SLURM_ARRAY_TASK_ID:-}" ]; then
  echo "sweep.sbatch: not a job array task (SLURM_ARRAY_TASK_ID unset); submit with --array=0-N-1" >&2
  exit 2
fi
shard=$((SLURM_ARRAY_TASK_ID - ${SLURM_ARRAY_TASK_MIN:-0}))
# One sweep thread per CPU Slurm gave the task, not one per core of the node.
exec "${AUVSWARM_BIN:-auvswarm}" sweep run "$spec" --out "$dir/shard-$shard" \
  --jobs "${SLURM_CPUS_PER_TASK:-1}"
