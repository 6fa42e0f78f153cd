"""Packing a sweep's cells into jobs: one `svmix population` process per group of cells that
can share one batched population, one `svmix train` process for every other cell.

Cells share a job when they agree on scenario, algo and every hyperparameter except the
per-member ones (seeds, learning rates, clip, entropy coefficient, the SGNN's p: the fields a
population lets its members differ in). SUMO cells (one simulation per process), IDM cells
(no learner to batch) and cells whose folder is not a folder stay single `svmix train` jobs.
Nothing here runs anything.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .grid import RunSpec

#: the population's max members by default (beyond it a batch stops getting cheaper per member
#: on a small CPU, and a crash loses more at once)
MAX_DEFAULT_POPULATION = 16

#: train switches that concern the process, not the member: dropped from a member's argv
#: (the population has no progress bar in a sweep and writes no TensorBoard events)
DROPPED_SWITCHES = ("no_progress", "no_tensorboard", "json")
#: train options that are the population process's: part of the job key, passed to it once
PROCESS_OPTIONS = ("threads", "checkpoint_every", "keep_checkpoints")
#: train options that make no sense in a member: such a cell runs alone
SOLO_ONLY = ("seeds", "population", "dry_run", "resume", "overwrite")


def per_member_fields() -> tuple[str, ...]:
    # Imported here: the learner pulls in torch, which the sweep's own process never needs
    # unless it packs cells.
    from ...algos.population.learner import PER_MEMBER_FIELDS
    return tuple(PER_MEMBER_FIELDS)


def population_key(spec: RunSpec, run_dir: Path | None = None,
                   member_fields: tuple[str, ...] | None = None) -> tuple | None:
    """What cells must share to be one population, or None for a cell that runs alone."""
    hp = spec.hyperparameters()
    if spec.algo == "idm" or str(hp.get("backend", "native")) == "sumo":
        return None
    if any(k in hp for k in SOLO_ONLY):
        return None
    if run_dir is not None and run_dir.exists() and not run_dir.is_dir():
        return None  # its own `svmix train` reports it; it must not block a population
    fields = per_member_fields() if member_fields is None else member_fields
    shared = tuple(sorted((k, str(v)) for k, v in hp.items()
                          if k not in fields and k not in DROPPED_SWITCHES))
    return (spec.scenario, spec.algo, shared)


def member_argv(train_args: list[str]) -> list[str]:
    """A cell's `svmix train` arguments without the process's switches and options."""
    drop = {"--" + k.replace("_", "-") for k in DROPPED_SWITCHES}
    takes_value = {"--" + k.replace("_", "-") for k in PROCESS_OPTIONS}
    out, skip = [], False
    for a in train_args:
        if skip:
            skip = False
        elif a in drop:
            continue
        elif a in takes_value:
            skip = True
        else:
            out.append(a)
    return out


def process_args(spec: RunSpec) -> list[str]:
    """The population command's own options from a cell's hyperparameters (--threads ...)."""
    hp = spec.hyperparameters()
    out: list[str] = []
    for k in PROCESS_OPTIONS:
        if k in hp and hp[k] not in (None, False):
            out += ["--" + k.replace("_", "-"), str(hp[k])]
    return out


def default_population(cells: int, workers: int) -> int:
    """Spread the cells over the workers: ceil(cells / workers), at most 16, at least 1."""
    if cells <= 0:
        return 1
    return max(1, min(MAX_DEFAULT_POPULATION, math.ceil(cells / max(1, workers))))


def split_even(items: list, size: int) -> list[list]:
    """`items` in ceil(n / size) consecutive chunks of near-equal length (10 by 4: 4, 3, 3,
    not 4, 4, 2), so that parallel jobs end at about the same time."""
    n = len(items)
    if n == 0:
        return []
    k = math.ceil(n / max(1, size))
    base, extra = divmod(n, k)
    out, a = [], 0
    for i in range(k):
        b = a + base + (1 if i < extra else 0)
        out.append(items[a:b])
        a = b
    return out


@dataclass
class Job:
    """One subprocess of the sweep: a population of `rows` (>= 1) or a single cell."""

    rows: list[dict[str, Any]]
    population: bool
    key: tuple | None = None
    extra: list[str] = field(default_factory=list)  # population command options

    @property
    def name(self) -> str:
        first = self.rows[0]["spec"].key.replace("/", "__")
        return f"pop-{first}+{len(self.rows) - 1}" if self.population else first


def pack(rows: list[dict[str, Any]], size: int) -> list[Job]:
    """Jobs for the rows to run (`rows` as `sweep.plan` makes them, finished ones left out).

    `size` 1: one single-cell job per row, in order (the sweep without populations). Else
    rows of one key form populations of at most `size` members (a grid's seeds of one method
    pack together), rows that cannot share keep their own job, and the jobs come longest
    first. A key with a single row is still a population of one (a solo
    population trains exactly as `svmix train`), except that nothing is gained, so it runs
    as `svmix train`."""
    if size <= 1:
        return [Job([r], population=False) for r in rows]
    fields = per_member_fields()
    groups: dict[tuple, list[dict[str, Any]]] = {}
    order: list[tuple | int] = []
    for i, r in enumerate(rows):
        key = population_key(r["spec"], r["run_dir"], fields)
        if key is None:
            order.append(i)
            continue
        if key not in groups:
            groups[key] = []
            order.append(key)
        groups[key].append(r)
    jobs: list[Job] = []
    for item in order:
        if isinstance(item, int):
            jobs.append(Job([rows[item]], population=False))
            continue
        for chunk in split_even(groups[item], size):
            if len(chunk) == 1:
                jobs.append(Job(chunk, population=False))
            else:
                jobs.append(Job(chunk, population=True, key=item,
                                extra=process_args(chunk[0]["spec"])))
    # Longest first (episodes summed over members; stable, so a grid's order stays among
    # equals): the workers' last jobs are then the short ones, and they finish together.
    return sorted(jobs, key=lambda j: -sum(r["spec"].episodes for r in j.rows))
