"""Read run folders (and sweep manifests) into plain records for the report.

Everything comes from the files: a run is a folder holding config.yaml or metrics.csv, found
by globbing; a sweep's manifest adds the runs it expected, so a run that never produced a
folder is named too. Labels come from the manifest, then config.yaml, then the path.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ..runs import external_library, is_finished
from ..sweep.runner import MANIFEST, SWEEP_DIR, VARIANTS_DIR
from ..sweep.grid import parse_run_name

METRIC_FLOATS = ("utility", "mean_speed", "collided", "length", "speed_term", "headway_penalty",
                 "exited", "waiting_end", "conflict_collision", "rear_end_collision")

# Hyperparameter aliases: the report's short names (paper notation) -> keys we may meet in
# a manifest's params or in config.yaml's learner section.
PARAM_ALIASES = {"p": ("keep_prob",), "K": ("order",), "F": ("num_filters", "filters")}

# --algo names that are one method: the mixer registry registers VMIX as both "vmix" and
# "qmix" (the paper's name); the report shows them as one method, qmix.
ALGO_ALIASES = {"vmix": "qmix"}

# The paper's protocol: a run with other values is flagged in the report.
PROTOCOL = {"episodes": 300, "eval_every": 10, "test_episodes": 5, "num_envs": 1,
            "horizon": None}


def canonical(variant: str) -> str:
    """'vmix' -> 'qmix', 'vmix-keep_prob=0.5' -> 'qmix-keep_prob=0.5'."""
    algo, sep, rest = variant.partition("-")
    return ALGO_ALIASES.get(algo, algo) + sep + rest


@dataclass
class Run:
    rel: str                      # folder relative to the runs dir
    scenario: str
    algo: str
    seed: int | None
    variant: str                  # algo, or algo-<params> for a hyperparameter cell
    params: dict[str, Any] = field(default_factory=dict)
    config: dict[str, Any] = field(default_factory=dict)
    summary: dict[str, Any] = field(default_factory=dict)
    metrics: list[dict[str, float]] = field(default_factory=list)
    finished: bool = False
    exists: bool = True
    expected_evals: int | None = None
    expected_tests: int | None = None
    note: str | None = None
    sweep_error: str | None = None  # what the last sweep said about this run, if it failed
    writer: str | None = None  # who is writing this run folder right now (its lock's holder)

    @property
    def evaluations(self) -> list[int]:
        return sorted({int(r["episode"]) for r in self.metrics})

    def problems(self) -> list[str]:
        """Why this run is not complete ([] for a complete run)."""
        why = f" (last sweep: {self.sweep_error})" if self.sweep_error else ""
        if not self.exists:
            return [f"missing: expected by the sweep manifest, no run folder{why}"]
        out = [f"last sweep: {self.sweep_error}"] if self.sweep_error and not self.finished \
            else []
        if self.writer:
            out.append(f"still being written ({self.writer}): the numbers are those of its "
                       "last completed files")
        if not self.metrics:
            out.append("no test results (metrics.csv missing or empty)")
        if not self.finished:
            out.append("unfinished: no summary.json" if external_library(self.config)
                       else "unfinished: no checkpoints/final.pt")
        n = len(self.evaluations)
        if self.expected_evals is not None and self.metrics and n < self.expected_evals:
            out.append(f"unfinished: {n} of {self.expected_evals} evaluations")
        if self.expected_tests and self.metrics:
            short = [e for e in self.evaluations
                     if sum(1 for r in self.metrics if int(r["episode"]) == e)
                     < self.expected_tests]
            if short:
                out.append(f"evaluations with fewer than {self.expected_tests} test "
                           f"episodes: {short[:5]}{'...' if len(short) > 5 else ''}")
        return out

    def departures(self) -> list[str]:
        """How this run's config departs from the paper's protocol ([] if it does not)."""
        if not self.exists:
            return []
        proto = self.config.get("protocol")
        if not isinstance(proto, dict):
            return ["no config.yaml protocol section: protocol unknown"]
        out = []
        if proto.get("horizon") is not None:
            out.append(f"horizon {proto['horizon']} steps (protocol: the scenario's L)")
        for key, want in PROTOCOL.items():
            if key != "horizon" and key in proto and proto[key] != want:
                out.append(f"{key} {proto[key]} (protocol: {want})")
        # a benchmark variant (--set) is another MDP than the benchmark the run names
        scen = self.config.get("scenario")
        variants = scen.get("variants") if isinstance(scen, dict) else None
        if isinstance(variants, dict):
            out += [f"variant {k}={v} (protocol: {self.scenario} as registered)"
                    for k, v in sorted(variants.items())]
        return out

    def param(self, short: str) -> Any:
        """A hyperparameter by its paper name (p, K, F): the swept value, else config."""
        for key in PARAM_ALIASES.get(short, (short,)):
            if key in self.params:
                return self.params[key]
        learner = self.config.get("learner") or {}
        for key in PARAM_ALIASES.get(short, (short,)):
            if key in learner:
                return learner[key]
        return None


def expected_evaluations(episodes: int | None, eval_every: int | None) -> int | None:
    """Tests before training, after every eval_every episodes and once at the end."""
    if episodes is None or not eval_every:
        return None
    return 1 + episodes // eval_every + (1 if episodes % eval_every else 0)


def read_metrics(path: Path) -> list[dict[str, float]]:
    if not path.is_file():
        return []
    rows = []
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            try:
                row = {"episode": int(float(r["episode"])),
                       "test_index": int(float(r.get("test_index", 0) or 0))}
                for k in METRIC_FLOATS:
                    v = r.get(k, "")
                    row[k] = float(v) if v not in ("", None) else float("nan")
            except (KeyError, ValueError):
                continue  # a torn last line of a run killed mid-write
            rows.append(row)
    return rows


def _load_yaml(path: Path) -> dict[str, Any]:
    try:
        d = yaml.safe_load(path.read_text()) if path.is_file() else {}
        return d if isinstance(d, dict) else {}
    except (OSError, yaml.YAMLError):
        return {}


def _load_json(path: Path) -> dict[str, Any]:
    try:
        d = json.loads(path.read_text()) if path.is_file() else {}
        return d if isinstance(d, dict) else {}
    except (OSError, json.JSONDecodeError):
        return {}


def load_manifest(runs_dir: Path) -> dict[str, dict[str, Any]]:
    return _load_json(runs_dir / MANIFEST).get("runs", {})


def load_sweep_errors(runs_dir: Path) -> dict[str, str]:
    """{cell key: 'failed after 2 attempts: exit 2 (last log line)'} from the last sweep."""
    out = {}
    for r in _load_json(runs_dir / SWEEP_DIR / "last-summary.json").get("runs", []):
        if r.get("status") in ("failed", "interrupted"):
            tail = [ln for ln in (r.get("log_tail") or "").splitlines() if ln.strip()]
            out[r["key"]] = (f"{r['status']} after {r.get('attempts', 0)} attempt(s): "
                             f"{r.get('error')}" + (f" — {tail[-1][:160]}" if tail else ""))
    return out


def _from_path(rel: str) -> tuple[str | None, str | None, int | None, str | None]:
    """(scenario, variant, seed, algo) guessed from <scenario>/<name>/seed<k> or
    variants/<name>/<scenario>/<algo>/seed<k>."""
    parts = rel.split("/")
    seed = None
    if parts and parts[-1].startswith("seed") and parts[-1][4:].isdigit():
        seed = int(parts[-1][4:])
    if len(parts) >= 5 and parts[-5] == VARIANTS_DIR:
        return parts[-3], parts[-4], seed, parts[-2]
    if len(parts) >= 3:
        return parts[-3], parts[-2], seed, None
    return None, parts[-2] if len(parts) >= 2 else None, seed, None


def discover(runs_dir: str | Path) -> list[Run]:
    """Every run folder under runs_dir plus every manifest entry without one, sorted."""
    root = Path(runs_dir)
    if not root.is_dir():
        raise FileNotFoundError(f"runs dir not found: {root}")
    manifest = load_manifest(root)
    folders = set()
    for name in ("config.yaml", "metrics.csv"):
        for f in root.rglob(name):
            rel = f.parent.relative_to(root).as_posix()
            parts = rel.split("/")
            # a run moved aside by --overwrite waits in a hidden .<name>.replaced folder
            if parts[0] == SWEEP_DIR or "checkpoints" in parts or any(
                    p.startswith(".") for p in parts):
                continue
            folders.add(rel)
    errors = load_sweep_errors(root)
    runs = [_load_run(root, rel, manifest.get(rel)) for rel in sorted(folders)]
    for r in runs:
        r.sweep_error = errors.get((manifest.get(r.rel) or {}).get("key", ""))
    for rel, entry in sorted(manifest.items()):
        if rel not in folders:
            runs.append(Run(rel=rel, scenario=entry["scenario"],
                            algo=ALGO_ALIASES.get(entry["algo"], entry["algo"]),
                            seed=entry.get("seed"),
                            variant=canonical(entry.get("run_name", entry["algo"])),
                            params=dict(entry.get("params") or {}), exists=False,
                            note=entry.get("note"), sweep_error=errors.get(entry.get("key"))))
    runs.sort(key=lambda r: (r.scenario, r.variant, r.seed if r.seed is not None else -1))
    return runs


def _load_run(root: Path, rel: str, entry: dict[str, Any] | None) -> Run:
    d = root / rel
    cfg = _load_yaml(d / "config.yaml")
    proto = cfg.get("protocol") or {}
    scen_cfg = cfg.get("scenario") if isinstance(cfg.get("scenario"), dict) else {}
    p_scen, p_variant, p_seed, p_algo = _from_path(rel)
    entry = entry or {}
    algo = entry.get("algo") or proto.get("algo") or cfg.get("algo") or p_algo or p_variant
    scenario = (entry.get("scenario") or proto.get("scenario") or scen_cfg.get("name")
                or (cfg.get("scenario") if isinstance(cfg.get("scenario"), str) else None)
                or p_scen or "unknown")
    seed = entry.get("seed", proto.get("seed", cfg.get("seed", p_seed)))
    variant = entry.get("run_name") or p_variant or algo
    params = dict(entry.get("params") or {})
    if not params and variant and "-" in variant:
        v_algo, params = parse_run_name(variant)
    episodes = entry.get("episodes", proto.get("episodes"))
    eval_every = (entry.get("fixed") or {}).get("eval_every", proto.get("eval_every"))
    tests = (entry.get("fixed") or {}).get("test_episodes", proto.get("test_episodes"))
    return Run(rel=rel, scenario=str(scenario), algo=ALGO_ALIASES.get(str(algo), str(algo)),
               seed=int(seed) if seed is not None else None, variant=canonical(str(variant)),
               params=params, config=cfg, summary=_load_json(d / "summary.json"),
               metrics=read_metrics(d / "metrics.csv"),
               finished=is_finished(d, cfg),
               expected_evals=expected_evaluations(
                   int(episodes) if episodes is not None else None,
                   int(eval_every) if eval_every else None),
               expected_tests=int(tests) if tests else None, note=entry.get("note"),
               writer=_writer(d))


def _writer(d: Path) -> str | None:
    from .. import run_lock
    who = run_lock.holder(d)
    return run_lock.describe(who) if who is not None else None
