#!/usr/bin/env bash
# Rebuild table.md / table.json from the run folders (RUNS defaults to runs-11, a folder
# outside the repository; pass your own).
set -euo pipefail
RUNS=${1:-runs-11}
here=$(dirname "$0")
python -m svmix.experiments.ablation "$RUNS/timing" "$RUNS/ablation" --from 50 --to 100 \
    --json "$here/table.json" > "$here/table.md"
python -m svmix.experiments.ablation "$RUNS/timing" --from 200 --to 300 \
    --json "$here/table-300ep.json" > "$here/table-300ep.md"
