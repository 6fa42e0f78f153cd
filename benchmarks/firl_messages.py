"""What FIRL sends under each of its consensus graphs, measured, beside the paper's count.

The paper counts FIRL's communication overhead as N * N_para / tau: every agent uploads its
parameters to one central agent every tau updates. svmix's FIRL runs its consensus over a
graph (``--firl-graph``): ``complete`` is that central FedAvg, ``ring`` a fixed ring and
``v2v`` (the default) the V2V range graph G_t of the moment. Each learner counts the numbers it
actually sends; this script trains each variant briefly, reads the counts from the run's
summary.json and sets them beside the paper's formula and SVMIX's N * N_epoch * N_batch.

    python benchmarks/firl_messages.py [--scenarios figureeight1,merge1] [--episodes 20]
        [--runs-dir RUNS] [--out docs/results/firl-communication]

The counts are per update (one update = one segment), averaged over the run's updates; the
complete graph's measured count equals the formula only when the number of updates is a
multiple of tau (a round every tau updates), so the table gives the updates done as well.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GRAPHS = ("complete", "ring", "v2v")


def train(scenario: str, algo: str, graph: str | None, episodes: int, runs: Path) -> dict:
    """Train one short run (paper preset, seed 0) and return its summary.json."""
    sub = runs / (graph or algo)
    cmd = [sys.executable, "-m", "svmix", "train", "--scenario", scenario, "--algo", algo,
           "--episodes", str(episodes), "--eval-every", str(episodes), "--test-episodes", "1",
           "--runs-dir", str(sub), "--no-progress"]
    if graph:
        cmd += ["--firl-graph", graph]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
    summaries = list(sub.rglob("summary.json"))
    if len(summaries) != 1:
        raise SystemExit(f"expected one summary.json under {sub}, found {len(summaries)}")
    out = json.loads(summaries[0].read_text())
    out["_wall_s"] = time.perf_counter() - t0
    return out


def message_row(scenario: str, graph: str, n: int, firl: dict, svmix: dict) -> dict:
    """One table row from a FIRL run's and an SVMIX run's summary.json."""
    if not firl.get("comm_numbers_sent"):
        raise SystemExit(f"{scenario}: FIRL ({graph}) sent nothing: its run ended before its "
                         f"first consensus round (every tau = {firl.get('tau')} updates); "
                         "train more --episodes")
    per_update = float(firl["comm_overhead_per_update"])
    paper = n * firl["n_para"] / firl["tau"]
    sv = float(svmix["comm_overhead_per_update"])
    return {"scenario": scenario, "graph": graph, "N": n, "N_para": firl["n_para"],
            "tau": firl["tau"], "updates": round(firl["comm_numbers_sent"] / per_update),
            "sent": firl["comm_numbers_sent"], "per_update": per_update,
            "paper_formula": paper, "svmix": sv,
            "saving_vs_measured": 100.0 * (1.0 - sv / per_update),
            "saving_vs_paper": 100.0 * (1.0 - sv / paper)}


def rows_for(scenario: str, episodes: int, runs: Path) -> list[dict]:
    from svmix.registry import get_scenario
    n = get_scenario(scenario).num_agents
    sv = train(scenario, "svmix", None, episodes, runs / scenario)
    out = []
    for graph in GRAPHS:
        s = train(scenario, "firl", graph, episodes, runs / scenario)
        out.append({**message_row(scenario, graph, n, s, sv), "wall_s": s["_wall_s"]})
    return out


def markdown(rows: list[dict], episodes: int) -> str:
    lines = [f"Each FIRL variant and SVMIX trained {episodes} episodes (paper preset, seed 0); "
             "numbers sent per update, measured by the learner.", "",
             "| scenario | FIRL graph | N | N_para | tau | updates | numbers sent | per update "
             "(measured) | N·N_para/τ (the paper's count) | SVMIX per update | SVMIX's saving "
             "vs measured | vs the paper's count |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['scenario']} | {r['graph']} | {r['N']} | {r['N_para']:,} | "
                     f"{r['tau']} | {r['updates']} | {r['sent']:,} | {r['per_update']:,.1f} | "
                     f"{r['paper_formula']:,.1f} | {r['svmix']:,.0f} | "
                     f"{r['saving_vs_measured']:+.2f} % | {r['saving_vs_paper']:+.2f} % |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenarios", default="figureeight1,merge1")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--runs-dir", default=None, help="where the short runs go (default: a "
                   "temporary folder, removed afterwards)")
    p.add_argument("--out", default=None, help="folder for messages.md and messages.json")
    a = p.parse_args(argv)
    if a.episodes < 1:
        p.error(f"--episodes {a.episodes} is invalid: must be >= 1")
    sys.path.insert(0, str(ROOT))
    with tempfile.TemporaryDirectory() as tmp:
        runs = Path(a.runs_dir) if a.runs_dir else Path(tmp)
        rows = [r for sc in a.scenarios.split(",") for r in rows_for(sc.strip(), a.episodes,
                                                                       runs)]
    md = markdown(rows, a.episodes)
    print(md)
    if a.out:
        out = Path(a.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "messages.md").write_text(md)
        (out / "messages.json").write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
