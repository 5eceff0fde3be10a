#!/usr/bin/env bash
# Slurm template for mpigran (module-free Open MPI launch), with a restart chain.
#
#   sbatch [--nodes=N] [--ntasks=N] [--time=T] scripts/slurm/mpigran.sbatch JOB.toml [--set k=v ...]
#   SBATCH_SIGNAL=USR1@300 sbatch ... JOB.toml      # another warning lead, kept by the chain (below)
#
# Launch: srun --mpi=$SLURM_MPI_TYPE when set, else --mpi=pmix when this srun lists it
# (srun --mpi=list). Debian's / Ubuntu's Open MPI starts only under PMIx: with Slurm's
# default MpiDefault=none, or pmi2, every rank dies with "OMPI was not built with
# SLURM's PMI support". MPIGRAN_LAUNCHER replaces the whole launch line.
#
# Before the time limit Slurm sends SIGUSR1 to every task of the job step
# (--signal=USR1@120: 120 s before the end; without "B:" it reaches the ranks, not
# just this batch shell; Slurm checks every 30 s, so it may come up to ~30 s early).
# mpigran then checkpoints at the next step boundary and exits 0 with "stopped by
# signal" (a signal during its start-up too); this script resubmits itself from the
# latest checkpoint until the run completes. The next job gets this job's size (--nodes,
# --ntasks, --ntasks-per-node, --cpus-per-task, memory), --time, partition, account, QOS and
# name as Slurm reports them, and the signal: Slurm does not tell a job its --signal,
# so the chain uses $SBATCH_SIGNAL (sbatch reads it and exports it into the job, so
# every job of the chain has it) or else this header's value.
#
# Minimum useful time limit: start-up (~10-30 s: imports, Numba cache, scene) + the
# signal lead (120 s) + ~30 s of Slurm's timing slack + the stepping you want per job,
# i.e. at least 5 min with USR1@120; use >= 30 min so start-up is a small share. A job
# whose limit is below the lead gets the signal at once and advances one step; the
# chain stops after 3 such jobs in a row (exit 1) instead of resubmitting forever.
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
  MPI_TYPE=${SLURM_MPI_TYPE:-}
  if [ -z "$MPI_TYPE" ] && srun --mpi=list 2>&1 | grep -qw pmix; then MPI_TYPE=pmix; fi
  LAUNCH=(srun --kill-on-bad-exit=1)
  if [ -n "$MPI_TYPE" ]; then
    LAUNCH+=(--mpi="$MPI_TYPE")
  else
    echo "mpigran.sbatch: warning: srun lists no pmix plugin; launching with the site's MpiDefault" >&2
  fi
else
  LAUNCH=(mpirun -n "$NTASKS")
  [ "$(id -u)" = 0 ] && LAUNCH+=(--allow-run-as-root)
  [ "$NTASKS" -gt "$(nproc)" ] && LAUNCH+=(--oversubscribe)
fi

# The options of the next job of the chain: this job's, as Slurm reports them (read now,
# before the run: the limit it was started with).
NEXT=()
if [ -n "${SLURM_JOB_ID:-}" ]; then
  [ -n "${SLURM_JOB_NUM_NODES:-}" ] && NEXT+=(--nodes="$SLURM_JOB_NUM_NODES")
  [ -n "${SLURM_NTASKS:-}" ] && NEXT+=(--ntasks="$SLURM_NTASKS")
  [ -n "${SLURM_NTASKS_PER_NODE:-}" ] && NEXT+=(--ntasks-per-node="$SLURM_NTASKS_PER_NODE")
  [ -n "${SLURM_CPUS_PER_TASK:-}" ] && NEXT+=(--cpus-per-task="$SLURM_CPUS_PER_TASK")
  [ -n "${SLURM_MEM_PER_NODE:-}" ] && NEXT+=(--mem="$SLURM_MEM_PER_NODE")
  [ -n "${SLURM_MEM_PER_CPU:-}" ] && NEXT+=(--mem-per-cpu="$SLURM_MEM_PER_CPU")
  LIMIT=$(squeue -h -j "$SLURM_JOB_ID" -o %l 2>/dev/null | head -n 1 || true)
  case "$LIMIT" in
    ""|UNLIMITED|INVALID|NOT_SET) ;;
    *) NEXT+=(--time="$LIMIT") ;;
  esac
  SIGNAL=${SBATCH_SIGNAL:-$(sed -n 's/^#SBATCH --signal=\([^ ]*\).*/\1/p' "$0" | head -n 1)}
  [ -n "$SIGNAL" ] && NEXT+=(--signal="$SIGNAL")
  [ -n "${SLURM_JOB_PARTITION:-}" ] && NEXT+=(--partition="$SLURM_JOB_PARTITION")
  [ -n "${SLURM_JOB_ACCOUNT:-}" ] && NEXT+=(--account="$SLURM_JOB_ACCOUNT")
  [ -n "${SLURM_JOB_QOS:-}" ] && NEXT+=(--qos="$SLURM_JOB_QOS")
  [ -n "${SLURM_JOB_NAME:-}" ] && NEXT+=(--job-name="$SLURM_JOB_NAME")
fi

RUN_DIR=$("$PY" -m mpigran show-job "$JOB" "$@" | sed -n 's/^path = "\(.*\)"$/\1/p' | head -n 1)
RESTART=()
STEP0=0
if [ -f "$RUN_DIR/checkpoints/latest" ] && [ -f "$RUN_DIR/.incomplete" ]; then
  RESTART=(--restart "$RUN_DIR/checkpoints")
  ckpt=$(cat "$RUN_DIR/checkpoints/latest")
  digits=${ckpt//[!0-9]/}
  STEP0=$((10#${digits:-0}))
  echo "mpigran.sbatch: restarting from $ckpt"
fi
mkdir -p "$RUN_DIR"
touch "$RUN_DIR/.incomplete"
"${LAUNCH[@]}" "$PY" -m mpigran run "$JOB" "$@" "${RESTART[@]}" --log "$RUN_DIR/run.log"

read -r steps status < <("$PY" -c "import json,sys; s=json.load(open(sys.argv[1])); print(s['steps'], s['status'])" "$RUN_DIR/summary.json")
if [[ "$status" == stopped* ]]; then
  # Stopped before the end by the time-limit signal: continue in a new job.
  # One step or none: the signal came during start-up (time limit below the lead + start-up).
  stalls=0
  [ $((steps - STEP0)) -le 1 ] && stalls=$(( ${MPIGRAN_STALLS:-0} + 1 ))
  if [ "$stalls" -ge 3 ]; then
    echo "mpigran.sbatch: error: $stalls jobs in a row were signalled during start-up (step $steps);" \
         "give --time more than the signal lead (${SIGNAL:-?}) + start-up; not resubmitting" >&2
    exit 1
  fi
  if [ -n "${SLURM_JOB_ID:-}" ] && command -v sbatch >/dev/null; then
    echo "mpigran.sbatch: resubmitting: sbatch ${NEXT[*]} $0 $JOB $*"
    MPIGRAN_STALLS=$stalls sbatch "${NEXT[@]}" "$0" "$JOB" "$@"
  else
    echo "mpigran.sbatch: run stopped ($status); resubmit to continue from the checkpoint"
  fi
else
  rm -f "$RUN_DIR/.incomplete"
  echo "mpigran.sbatch: run $status"
fi
