#!/usr/bin/env bash
# The results campaign (issue 11): `--preset campaign`, one environment at a time, so that Fig. 5
# (Ant, Humanoid) is computed while the pg-meta-morl runs' policies are still on this machine;
# each run's adaptation.json keeps it for any machine. Resumable: rerun it to continue.
#   MUJOCO_GL=egl bash results/campaign/run.sh
# Hopper-v3 runs before Humanoid: Humanoid alone is about a third of the grid's physics, so the
# cheaper environment completes Table I's sixth column first.
# Two runs at a time with one physics thread each (JOBS=1 THREADS=2 for one at a time): a run's
# PPO updates use one core, so a second run keeps the other busy. Thread counts do not change
# the results (benchmarks/same_archive.py).
set -euo pipefail
cd "$(dirname "$0")/../.."
pgmm=${PGMM:-.venv/bin/pgmm}
out=results/campaign
parallel=(--jobs "${JOBS:-2}" --threads "${THREADS:-1}")
for env in mo-HalfCheetah-v2 mo-Swimmer-v2 mo-Hopper-v2 mo-Walker2d-v2 mo-Ant-v2 mo-Hopper-v3 mo-Humanoid-v2; do
    extra=()
    case "$env" in mo-Ant-v2 | mo-Humanoid-v2) extra=(--adaptation) ;; esac
    "$pgmm" bench --preset campaign --envs "$env" --out "$out" "${parallel[@]}" "${extra[@]}"
done
# the whole table, the fronts and Fig. 5 from what is there
"$pgmm" bench --preset campaign --out "$out" --adaptation --table-only
