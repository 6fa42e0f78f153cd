#!/usr/bin/env bash
# Rebuild table.md / table.json from the run folders. RUNS is a folder outside the
# repository: RUNS/ablation, RUNS/ablation-paper-plus and RUNS/ablation-sgnn-shift hold the
# sweeps of grid.yaml, grid-paper-plus.yaml and grid-sgnn-shift.yaml; the pure presets are
# the main experiment's QMIX and SVMIX seeds 0-2 (RUNS/paper, RUNS/tuned), linked in as variants <algo>-preset=paper / -preset=tuned.
set -euo pipefail
RUNS=${1:?usage: make_table.sh RUNS}
here=$(dirname "$0")
base="$RUNS/ablation-base"
for algo in qmix svmix; do
  for p in paper tuned; do
    mkdir -p "$base/$algo-preset=$p"
    for k in 0 1 2; do
      ln -sfn "$(cd "$RUNS/$p/figureeight1/$algo/seed$k" && pwd)" "$base/$algo-preset=$p/seed$k"
    done
  done
done
# only finished cells: a run without checkpoints/final.pt is still training
roots=("$base"/*/seed*)
for d in "$RUNS"/ablation/variants/*/figureeight1/*/seed* \
         "$RUNS"/ablation-paper-plus/variants/*/figureeight1/*/seed* \
         "$RUNS"/ablation-sgnn-shift/variants/*/figureeight1/*/seed*; do
  [ -e "$d/checkpoints/final.pt" ] && roots+=("$d")
done
python -m svmix.experiments.ablation "${roots[@]}" --from 200 --to 300 \
    --json "$here/table.json" > "$here/table.md"
