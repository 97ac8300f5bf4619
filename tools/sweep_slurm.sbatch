#!/bin/bash
# Slurm job array for `spinaxis sweep` (docs/sweep.md, "On a cluster"): array task K of N runs the
# K-th of N disjoint shards of a study into OUT/shard_K; a dependent job merges them into OUT/merged.
#
#   jid=$(sbatch --parsable --array=1-16 tools/sweep_slurm.sbatch configs/studies/lunar_uncertainty.yaml /scratch/$USER/lunar)
#   sbatch --dependency=afterok:$jid --export=ALL,SPINAXIS_SWEEP_MERGE=1 --array=1 \
#          tools/sweep_slurm.sbatch configs/studies/lunar_uncertainty.yaml /scratch/$USER/lunar
#
# A shard that is killed (time limit, preemption, `scontrol requeue`) resumes where it stopped when it
# runs again: trials.csv is append-only and done keys are skipped. The array size is the shard count;
# every task of one study must use the same N (and the same --trials, if given through SPINAXIS_SWEEP_ARGS).
#
# Environment:
#   SPINAXIS               the spinaxis executable (default: spinaxis on PATH)
#   SPINAXIS_SWEEP_ARGS    extra arguments for `spinaxis sweep`, e.g. "--trials 200"
#   SPINAXIS_SWEEP_MERGE=1 merge OUT/shard_* into OUT/merged instead of running a shard
#   SPINAXIS_SWEEP_DRY_RUN=1  print the command line instead of running it (tests)
#SBATCH --job-name=spinaxis-sweep
#SBATCH --array=1-8
#SBATCH --cpus-per-task=4
#SBATCH --mem-per-cpu=1G
#SBATCH --time=04:00:00
#SBATCH --output=spinaxis-sweep-%A_%a.log
set -euo pipefail

study=${1:?usage: sbatch --array=1-N tools/sweep_slurm.sbatch STUDY.yaml OUT_DIR}
out=${2:?usage: sbatch --array=1-N tools/sweep_slurm.sbatch STUDY.yaml OUT_DIR}
exe=${SPINAXIS:-spinaxis}
read -r -a extra <<< "${SPINAXIS_SWEEP_ARGS:-}"

if [[ "${SPINAXIS_SWEEP_MERGE:-0}" == 1 ]]; then
  shopt -s nullglob
  shards=("$out"/shard_*)
  if [[ ${#shards[@]} -eq 0 ]]; then
    echo "sweep_slurm: no $out/shard_* folder to merge" >&2
    exit 1
  fi
  cmd=("$exe" sweep merge "${shards[@]}" --out "$out/merged")
else
  k=${SLURM_ARRAY_TASK_ID:?not inside a Slurm job array (set SLURM_ARRAY_TASK_ID and SLURM_ARRAY_TASK_COUNT)}
  # SLURM_ARRAY_TASK_COUNT is set by Slurm >= 18.08; older ones: MAX - MIN + 1 (arrays start at 1).
  n=${SLURM_ARRAY_TASK_COUNT:-$(( ${SLURM_ARRAY_TASK_MAX:?no SLURM_ARRAY_TASK_COUNT} - ${SLURM_ARRAY_TASK_MIN:-1} + 1 ))}
  jobs=${SLURM_CPUS_PER_TASK:-$(nproc)}
  cmd=("$exe" sweep "$study" --shard "$k/$n" --out "$out/shard_$k" --jobs "$jobs" --progress-interval 60
       ${extra[@]+"${extra[@]}"})
fi

if [[ -n "${SPINAXIS_SWEEP_DRY_RUN:-}" ]]; then
  printf '%q ' "${cmd[@]}"
  echo
  exit 0
fi
exec "${cmd[@]}"
