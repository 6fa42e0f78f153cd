"""The cells of a sweep: (scenario x algo x seed x hyperparameters), from the command line or a
YAML file, each one an ordinary `svmix train` run folder.

A grid file is either one grid or several under `grids:` whose cells are united (duplicates,
same run folder, kept once). That is what the paper's SGNN study needs: p, K and F are each
varied with the other two held, which is not one cartesian product.

    runs_dir: runs                  # optional, --runs-dir wins
    episodes: 300
    scenarios: [figureeight1]
    algos: [svmix, qmix]
    seeds: 0-4                      # or [0, 1, 2], or 3 (a count: 0..2)
    set: {keep_prob: [0.1, 0.3]}    # swept: every combination, named in the run folder
    fixed: {eval_every: 10}         # passed to every cell, not part of the folder name
    grids:                          # optional: sub-grids, each overriding the keys above
      - {set: {keep_prob: [0.1, 0.5]}}
"""

from __future__ import annotations

import itertools
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

GRID_KEYS = {"runs_dir", "episodes", "scenarios", "algos", "seeds", "set", "fixed", "grids"}


@dataclass(frozen=True)
class RunSpec:
    """One cell of a sweep. `params` are the swept hyperparameters (they name the folder),
    `fixed` the ones passed unchanged to every cell."""

    scenario: str
    algo: str
    seed: int
    episodes: int
    params: tuple[tuple[str, Any], ...] = ()
    fixed: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        from ...registry import resolve  # run folders are named by the full versioned ID
        object.__setattr__(self, "scenario", resolve(self.scenario))

    @property
    def run_name(self) -> str:
        """Folder name under <scenario>/: the algo alone for a plain cell, else
        `svmix-keep_prob=0.5+order=3`, which `parse_run_name` reads back."""
        if not self.params:
            return self.algo
        return self.algo + "-" + "+".join(f"{k}={_fmt(v)}" for k, v in self.params)

    @property
    def key(self) -> str:
        """Run folder relative to the runs dir: what the manifest and the report key on."""
        return f"{self.scenario}/{self.run_name}/seed{self.seed}"

    def hyperparameters(self) -> dict[str, Any]:
        return {**dict(self.fixed), **dict(self.params)}

    def to_dict(self) -> dict[str, Any]:
        return {"key": self.key, "scenario": self.scenario, "algo": self.algo,
                "seed": self.seed, "episodes": self.episodes, "run_name": self.run_name,
                "params": dict(self.params), "fixed": dict(self.fixed)}


def _fmt(v: Any) -> str:
    return repr(v) if isinstance(v, float) else str(v)


def parse_run_name(name: str) -> tuple[str, dict[str, Any]]:
    """Inverse of RunSpec.run_name: 'svmix-keep_prob=0.5+order=3' -> ('svmix', {...})."""
    if "-" not in name:
        return name, {}
    algo, rest = name.split("-", 1)
    params: dict[str, Any] = {}
    for pair in rest.split("+"):
        if "=" not in pair:
            return name, {}  # not one of ours: keep the folder name as the label
        k, v = pair.split("=", 1)
        params[k] = parse_value(v)
    return algo, params


def parse_value(text: str) -> Any:
    """'3' -> 3, '0.5' -> 0.5, 'true' -> True, anything else stays a string."""
    t = text.strip()
    if t.lower() in ("true", "false"):
        return t.lower() == "true"
    for conv in (int, float):
        try:
            return conv(t)
        except ValueError:
            pass
    return t


def parse_seeds(spec: Any) -> list[int]:
    """'0-4' -> [0..4]; '0,2,5' -> [0,2,5]; 3 (an int) -> [0,1,2]; a list stays a list."""
    if isinstance(spec, bool):
        raise ValueError(f"seeds: expected a range, list or count, got {spec!r}")
    if isinstance(spec, int):
        if spec < 1:
            raise ValueError(f"seeds: a count must be >= 1, got {spec}")
        return list(range(spec))
    if isinstance(spec, (list, tuple)):
        return [int(s) for s in spec]
    seeds: list[int] = []
    for part in str(spec).split(","):
        part = part.strip()
        m = re.fullmatch(r"(\d+)-(\d+)", part)
        if m:
            lo, hi = int(m.group(1)), int(m.group(2))
            if hi < lo:
                raise ValueError(f"seeds: empty range {part!r}")
            seeds.extend(range(lo, hi + 1))
        elif part.isdigit():
            seeds.append(int(part))
        else:
            raise ValueError(f"seeds: cannot read {part!r} (use 0-4 or 0,1,2)")
    return seeds


def parse_list(spec: Any) -> list[str]:
    if isinstance(spec, (list, tuple)):
        return [str(s) for s in spec]
    return [s.strip() for s in str(spec).split(",") if s.strip()]


def parse_assignments(items: Iterable[str]) -> dict[str, list[Any]]:
    """['keep_prob=0.1,0.3', 'order=3'] -> {'keep_prob': [0.1, 0.3], 'order': [3]}."""
    out: dict[str, list[Any]] = {}
    for item in items:
        if "=" not in item:
            raise ValueError(f"--set/--fix: expected NAME=V1,V2, got {item!r}")
        k, v = item.split("=", 1)
        k = k.strip().replace("-", "_")
        if not k:
            raise ValueError(f"--set/--fix: missing name in {item!r}")
        out[k] = [parse_value(x) for x in v.split(",") if x.strip()]
        if not out[k]:
            raise ValueError(f"--set/--fix: no values for {k!r}")
    return out


@dataclass
class Grid:
    """One cartesian grid; `cells()` expands it in a stable order (scenario, algo, params,
    seed) so that a sweep's first workers start on different methods' first seeds."""

    scenarios: list[str]
    algos: list[str]
    seeds: list[int]
    episodes: int
    sets: dict[str, list[Any]] = field(default_factory=dict)
    fixed: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.scenarios:
            raise ValueError("scenarios: none given")
        from ...registry import resolve  # run folders are named by the full versioned ID
        self.scenarios = [resolve(s) for s in self.scenarios]  # a misspelt one fails here
        if not self.algos:
            raise ValueError("algos: none given")
        if not self.seeds:
            raise ValueError("seeds: none given")
        if int(self.episodes) < 0:
            raise ValueError(f"episodes: must be >= 0, got {self.episodes}")
        clash = set(self.sets) & set(self.fixed)
        if clash:
            raise ValueError(f"set/fixed: {sorted(clash)} given both as swept and fixed")

    def cells(self) -> list[RunSpec]:
        names = sorted(self.sets)
        combos = list(itertools.product(*(self.sets[n] for n in names))) or [()]
        fixed = tuple(sorted(self.fixed.items()))
        out = []
        for scen, algo, combo, seed in itertools.product(
                self.scenarios, self.algos, combos, self.seeds):
            out.append(RunSpec(scen, algo, int(seed), int(self.episodes),
                               tuple(zip(names, combo)), fixed))
        return out


def unite(grids: Iterable[Grid]) -> list[RunSpec]:
    """All cells of several grids, each run folder once (first occurrence wins)."""
    seen: dict[str, RunSpec] = {}
    for g in grids:
        for c in g.cells():
            seen.setdefault(c.key, c)
    return list(seen.values())


def grids_from_mapping(cfg: dict[str, Any], defaults: dict[str, Any] | None = None
                       ) -> list[Grid]:
    """Grids from a parsed YAML mapping; `defaults` (from the command line) fill gaps."""
    if not isinstance(cfg, dict):
        raise ValueError("grid file: expected a mapping at the top level")
    unknown = set(cfg) - GRID_KEYS
    if unknown:
        raise ValueError(f"grid file: unknown keys {sorted(unknown)} (known: {sorted(GRID_KEYS)})")
    base = {**(defaults or {}), **{k: v for k, v in cfg.items() if k != "grids"}}
    subs = cfg.get("grids") or [{}]
    if not isinstance(subs, list):
        raise ValueError("grid file: 'grids' must be a list of mappings")
    out = []
    for i, sub in enumerate(subs):
        if not isinstance(sub, dict) or set(sub) - (GRID_KEYS - {"grids", "runs_dir"}):
            raise ValueError(f"grid file: grids[{i}] must be a mapping of grid keys")
        merged = {**base, **sub}
        # `fixed` merges key by key, so a sub-grid can add a flag without repeating the rest.
        merged["fixed"] = {**(base.get("fixed") or {}), **(sub.get("fixed") or {})}
        out.append(_grid(merged, where=f"grids[{i}]" if "grids" in cfg else "grid"))
    return out


def _grid(m: dict[str, Any], where: str) -> Grid:
    for need in ("scenarios", "algos", "seeds", "episodes"):
        if m.get(need) in (None, "", []):
            raise ValueError(f"{where}: '{need}' is required")
    sets = {}
    for k, v in (m.get("set") or {}).items():
        sets[k] = list(v) if isinstance(v, (list, tuple)) else [v]
    return Grid(parse_list(m["scenarios"]), parse_list(m["algos"]), parse_seeds(m["seeds"]),
                int(m["episodes"]), sets, dict(m.get("fixed") or {}))


def load_grid_file(path: str | Path, defaults: dict[str, Any] | None = None
                   ) -> tuple[list[Grid], dict[str, Any]]:
    """(grids, the raw mapping) from a YAML grid file."""
    import yaml
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"grid file not found: {p}")
    cfg = yaml.safe_load(p.read_text()) or {}
    return grids_from_mapping(cfg, defaults), cfg
