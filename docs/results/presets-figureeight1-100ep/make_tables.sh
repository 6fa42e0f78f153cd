#!/usr/bin/env bash
# Rebuild table.md / table.json from the run folders (RUNS: the folder the sweeps wrote).
set -euo pipefail
RUNS=${1:-runs-11}
here=$(dirname "$0")
python -m svmix.experiments.ablation "$RUNS/presets" "$RUNS/timing" "$RUNS/ablation" \
    --from 50 --to 100 --json "$here/all.json" > "$here/all.md"
# keep the rows of this comparison: the pure presets and IDM
{ head -2 "$here/all.md"; grep -E '^\| (svmix|qmix|mgan|firl)-preset=(paper|tuned) \||^\| idm \|' "$here/all.md"; } > "$here/table.md"
rm "$here/all.md" "$here/all.json"
