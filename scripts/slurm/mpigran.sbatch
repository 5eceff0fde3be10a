#!/usr/bin/env bash
# Slurm template for mpigran (module-free Open MPI launch), with a restart chain.
#
#   sbatch scripts/slurm/mpigran.sbatch jobs/collapse.toml [--set section.key=value ...]
#
# Before the time limit Slurm sends SIGUSR1 to every task of the job step
# (--signal=USR1@120: 120 s before the end; without "B:" it reaches the ranks, not
# just this batch shell). mpigran then checkpoints at the next step boundary and
# exits 0 with "stopped by signal"; this script resubmits itself from the latest
# checkpoint until the run completes.
#SBATCH --job-name=mpigran
#SBATCH --nodes=1
#SBATCH --ntasks=4
#SBATCH --cpus-per-task=1
#SBATCH --time=01:00:00
#SBATCH --signal=USR1@120
#SBATCH --output=mpigran-%j.out
set -euo pipefail

JOB=${1:?usage: sbatch mpigran.sbatch JOB.toml [--set k=v ...]}
shift
TOP=${MPIGRAN_HOME:-${SLURM_SUBMIT_DIR:-$(pwd)}}
PY=${MPIGRAN_PYTHON:-$TOP/.venv/bin/python}
NTASKS=${SLURM_NTASKS:-${MPIGRAN_NTASKS:-2}}
# Launcher: srun inside Slurm; mpirun elsewhere (MPIGRAN_LAUNCHER overrides, e.g. "mpirun -n 2").
if [ -n "${MPIGRAN_LAUNCHER:-}" ]; then
  LAUNCH=($MPIGRAN_LAUNCHER)
elif [ -n "${SLURM_JOB_ID:-}" ] && command -v srun >/dev/null; then
  LAUNCH=(srun --kill-on-bad-exit=1)
else
  LAUNCH=(mpirun -n "$NTASKS")
  [ "$(id -u)" = 0 ] && LAUNCH+=(--allow-run-as-root)
  [ "$NTASKS" -gt "$(nproc)" ] && LAUNCH+=(--oversubscribe)
fi

RUN_DIR=$("$PY" -m mpigran show-job "$JOB" "$@" | sed -n 's/^path = "\(.*\)"$/\1/p' | head -n 1)
RESTART=()
if [ -f "$RUN_DIR/checkpoints/latest" ] && [ -f "$RUN_DIR/.incomplete" ]; then
  RESTART=(--restart "$RUN_DIR/checkpoints")
  echo "mpigran.sbatch: restarting from $(cat "$RUN_DIR/checkpoints/latest")"
fi
mkdir -p "$RUN_DIR"
touch "$RUN_DIR/.incomplete"
"${LAUNCH[@]}" "$PY" -m mpigran run "$JOB" "$@" "${RESTART[@]}" --log "$RUN_DIR/run.log"

status=$("$PY" -c "import json,sys; print(json.load(open(sys.argv[1]))['status'])" "$RUN_DIR/summary.json")
if [[ "$status" == stopped* ]]; then
  # Stopped before the end by the time-limit signal: continue in a new job.
  if [ -n "${SLURM_JOB_ID:-}" ] && command -v sbatch >/dev/null; then
    sbatch "$0" "$JOB" "$@"
  else
    echo "mpigran.sbatch: run stopped ($status); resubmit to continue from the checkpoint"
  fi
else
  rm -f "$RUN_DIR/.incomplete"
  echo "mpigran.sbatch: run $status"
fi
