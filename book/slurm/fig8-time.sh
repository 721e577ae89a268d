#!/bin/bash
# Run experiments/fig8-time.toml as a 7-way SLURM array, then merge.
#   sbatch book/slurm/fig8-time.sh
#SBATCH --job-name=fig8-time
#SBATCH --array=0-6
#SBATCH --cpus-per-task=4
#SBATCH --time=00:30:00
#SBATCH --output=results/slurm-%A_%a.out
set -euo pipefail
N=7
cargo build --release --quiet
./target/release/equifinal run experiments/fig8-time.toml \
    --shard "${SLURM_ARRAY_TASK_ID}/${N}" --threads "${SLURM_CPUS_PER_TASK}" --out results/parts

# The last task to finish merges (a dependent job, `sbatch --dependency=afterok:...`, works too).
if [ "$(ls results/parts/fig8-time.shard-*-of-${N}.json 2>/dev/null | wc -l)" -eq "$N" ]; then
    ./target/release/equifinal merge results/parts/fig8-time.shard-*-of-${N}.json \
        --out results/fig8-time.json
fi
