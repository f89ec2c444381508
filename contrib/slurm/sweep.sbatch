#!/bin/bash
# A sweep as a Slurm job array: one array task per row, each running
#   launch sweep SWEEP --index $SLURM_ARRAY_TASK_ID --out OUT
# (launch reads SLURM_ARRAY_TASK_ID itself). A row already complete is
# skipped, so resubmitting the array (or only its failed indices) resumes.
#
# Submit from the workspace, on a file system every node sees:
#   launch sweep networks/sweep-ecms.toml --list      # checks every row, prints N
#   sbatch --array=0-31%8 contrib/slurm/sweep.sbatch networks/sweep-ecms.toml out/sweep-ecms
#   # then, once the array is done (or as a dependent job):
#   sbatch --dependency=afterany:JOBID --wrap "target/release/launch sweep collect out/sweep-ecms"
#
# --array=0-(N-1): indices start at 0; %8: at most 8 tasks at a time.
#SBATCH --job-name=hev-sweep
#SBATCH --cpus-per-task=1
#SBATCH --mem=2G
#SBATCH --time=00:30:00
#SBATCH --output=slurm-%A_%a.out
set -euo pipefail
SWEEP=${1:?usage: sbatch --array=0-N contrib/slurm/sweep.sbatch SWEEP.toml OUT_DIR}
OUT=${2:?usage: sbatch --array=0-N contrib/slurm/sweep.sbatch SWEEP.toml OUT_DIR}
LAUNCH=${LAUNCH:-target/release/launch}
exec "$LAUNCH" sweep "$SWEEP" --out "$OUT"
