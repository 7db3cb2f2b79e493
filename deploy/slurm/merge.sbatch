#!/bin/bash
# The shards of sweep.sbatch's array (DIR/shard-0 .. DIR/shard-N-1) merged into DIR: its
# runs.csv and reports are the bytes an unsharded `auvswarm sweep run SPEC --out DIR` writes.
# Submit it after the array, `sbatch --dependency=afterok:ARRAY_JOB_ID merge.sbatch DIR N`
# (`submit` does). A merge with runs missing fails naming them.
#SBATCH --job-name=auvswarm-merge
#SBATCH --output=auvswarm-merge-%j.out
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
set -euo pipefail

if [ $# -ne 2 ]; then
  echo "usage: sbatch [--dependency=afterok:ARRAY_JOB_ID] merge.sbatch DIR N" >&2
  exit 2
fi
dir=$1
tasks=$2
shards=()
for ((k = 0; k < tasks; k++)); do shards+=("$dir/shard-$k"); done
exec "${AUVSWARM_BIN:-auvswarm}" sweep merge "$dir" "${shards[@]}"
