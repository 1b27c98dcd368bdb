#!/usr/bin/env bash
# Slurm: the shards as a job array, one task per shard, then the merge once every task is done:
#   jobid=$(sbatch --parsable docs/recipes/course.sbatch)
#   sbatch --dependency=afterok:$jobid --wrap docs/recipes/merge.sh
# The array's size is the shard count: change --array and N together.
#SBATCH --job-name=rollator-course
#SBATCH --array=0-9
#SBATCH --cpus-per-task=1
#SBATCH --mem=1G
#SBATCH --time=00:30:00
#SBATCH --output=slurm-%A_%a.out
set -euo pipefail
N=10
exec docs/recipes/course-shard.sh "${SLURM_ARRAY_TASK_ID:?run me with sbatch}" "$N"
