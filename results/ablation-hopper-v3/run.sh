#!/usr/bin/env bash
# Ablation of PG-Meta-MORL on mo-Hopper-v3 (issue 11: which part of it leaves the standing
# corner where Meta-MORL stays): the campaign's settings (`--preset campaign`, 1M steps, seeds
# 0-2), without Algorithm 3 (`--augment-preferences 0`), with random tasks instead of
# Algorithm 4 (`--task-selection random`), and without both. The full method's runs are the
# campaign's (results/campaign/runs/mo-Hopper-v3/pg-meta-morl). Two runs at a time, one
# physics thread each, as the campaign. Resumable: rerun it to continue.
#   MUJOCO_GL=egl bash results/ablation-hopper-v3/run.sh
#   python results/ablation-hopper-v3/summarise.py > results/ablation-hopper-v3/table.md
set -euo pipefail
cd "$(dirname "$0")/../.."
pgmm=${PGMM:-.venv/bin/pgmm}
out=results/ablation-hopper-v3/runs
mkdir -p "$out"
jobs=()
for variant in no-augment random-tasks neither; do
    case "$variant" in
        no-augment) flags="--augment-preferences 0" ;;
        random-tasks) flags="--task-selection random" ;;
        neither) flags="--augment-preferences 0 --task-selection random" ;;
    esac
    for seed in 0 1 2; do jobs+=("$variant $seed $flags"); done
done
run_one() {
    local variant=$1 seed=$2; shift 2
    local folder=$out/$variant/s$seed
    if [[ -e $folder/done ]]; then echo "skip (finished): $folder"; return; fi
    mkdir -p "$out/$variant"
    if [[ -e $folder/checkpoint.pt ]]; then
        "$pgmm" train --resume "$folder" --quiet --no-tensorboard > "$folder.log" 2>&1
    else
        rm -rf "$folder"
        "$pgmm" train --preset campaign --env mo-Hopper-v3 --algo pg-meta-morl --seed "$seed" \
            --threads 1 "$@" --out "$folder" --quiet --no-tensorboard > "$folder.log" 2>&1
    fi
    touch "$folder/done"
    echo "finished: $folder"
}
export -f run_one
export pgmm out
printf '%s\n' "${jobs[@]}" | xargs -P "${JOBS:-2}" -L 1 bash -c 'run_one $0 "$@"'
