"""Every finished flow-table run, one row each (runs.md): test speed, ratio, exits and
waiting vehicles (merge), wall time, training env-steps/s and where the time went.

    PYTHONPATH=. python docs/results/flow-table/per_run.py runs/flow-table > docs/results/flow-table/runs.md
"""

import json
import sys
from pathlib import Path

root = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/flow-table")
print("| benchmark | algo | seed | speed | human | ratio | exited (human) | waiting at the end "
      "(human) | speed, waiting at 0 (human) | train wall (s) | env steps | env-steps/s | "
      "sim / policy / update (s) |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
for f in sorted(root.glob("*/*/seed*/summary.json")):
    d = json.loads(f.read_text())
    e, h, t = d["eval"], d["human"], d["timing_s"]
    merge = "exited" in e
    m = (f"{e['exited']:.1f} ({h['exited']:.1f}) | {e['waiting_end']:.1f} "
         f"({h['waiting_end']:.1f}) | {e['speed_waiting_at_0']:.2f} "
         f"({h['speed_waiting_at_0']:.2f})") if merge else "– | – | –"
    print(f"| {d['benchmark']} | {d['algo']} | {d['seed']} | {d['mean_speed']:.2f} | "
          f"{d['human_mean_speed']:.2f} | {d['ratio']:.2f} | {m} | {d['train_wall_s']:.0f} | "
          f"{d['env_steps']:,} | {d['env_steps'] / d['train_wall_s']:,.0f} | "
          f"{t.get('sim', 0):.0f} / {t.get('policy', 0):.0f} / {t.get('update', 0):.1f} |")
