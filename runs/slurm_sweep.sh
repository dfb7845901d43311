#!/bin/bash
# SLURM job-script template: a parameter sweep, or a long run that survives being killed.
# Submit from the repository root:   sbatch runs/slurm_sweep.sh
# Edit the #SBATCH lines and the two variables below for your cluster.
#
# Sweeps: the cases are spread over the tasks (one case per task by default; see
# sweep.ranks_per_case and sweep.parallel in the sweep file). A rerun of the same
# command skips every case that finished, so a job killed at its time limit is
# continued by submitting it again (or by --requeue below).
#
# Long runs: with output.checkpoint_every > 0 a run checkpoints every N steps, and
# on SIGTERM (which SLURM sends --signal seconds before the time limit) it
# checkpoints its current step and exits with status 3. Rerun with --resume to
# continue from the last checkpoint, on any number of tasks.

#SBATCH --job-name=shell-sweep
#SBATCH --ntasks=8                 # MPI ranks: sweep cases run side by side
#SBATCH --cpus-per-task=1
#SBATCH --time=02:00:00
#SBATCH --signal=TERM@120          # SIGTERM two minutes before the limit: checkpoint and stop
#SBATCH --requeue                  # a requeued job resumes (see below)
#SBATCH --output=slurm-%x-%j.out

set -euo pipefail
SWEEP=${SWEEP:-runs/sweep_poisson.toml}   # a sweep file, or leave empty and set SCENE
SCENE=${SCENE:-}                          # a long run (e.g. runs/collapse.toml with output.checkpoint_every)
OUT=${OUT:-results/${SLURM_JOB_NAME:-shell}}

export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1   # one core per rank: no BLAS threads fighting the ranks
# Only for mpirun in place of srun: Open MPI's mpirun forwards a SIGTERM after this many seconds and SIGKILLs the
# ranks as long again later (default 1 s, which can land before the checkpoint is written).
export OMPI_MCA_odls_base_sigkill_timeout=30
WORKBENCH=".venv/bin/workbench"

if [ -n "$SCENE" ]; then
  resume=""
  [ -f "$OUT/checkpoint/latest.json" ] && resume="--resume"
  # SLURM's SIGTERM goes to the tasks srun started: they checkpoint and exit 3. srun, not mpirun: a SIGTERM to
  # mpirun reaches the ranks only after odls_base_sigkill_timeout (above), late in a short grace period.
  srun "$WORKBENCH" run "$SCENE" --out "$OUT" --set output.checkpoint_every=50 $resume
else
  srun "$WORKBENCH" sweep "$SWEEP" --out "$OUT"   # finished cases are skipped on a rerun
fi
