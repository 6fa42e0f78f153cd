"""The paper's experiments as sweep grids, full size or reduced (`--quick`).

Kept apart from the command so that the grids can be read, tested and reused (e.g. written
out as a YAML file for `svmix sweep --config`).
"""

from __future__ import annotations

from dataclasses import dataclass

from .grid import Grid, RunSpec, unite

PAPER_ALGOS = ("svmix", "qmix", "mgan", "firl", "idm")
EXTENDED_ALGOS = ("vdn", "ippo", "mappo")
SCENARIOS = ("figureeight1", "merge1")


def family(scenario: str) -> str:
    """'figureeight1-v1' -> 'figureeight1' (sizes and notes are per experiment, not version)."""
    from ... import registry
    return registry.VERSIONS[scenario][0].name if scenario in registry.VERSIONS else scenario


def check_scenario(text: str) -> str:
    """An experiment's name or a versioned ID of one, as given; a one-line ValueError
    naming the choices otherwise."""
    if text in SCENARIOS:
        return text
    from ... import registry
    try:
        vid = registry.resolve(text)
    except ValueError as exc:
        raise ValueError(f"--scenario: {exc}") from None
    if family(vid) not in SCENARIOS:
        raise ValueError(f"--scenario {text}: the paper's experiments run on "
                         f"{' and '.join(SCENARIOS)} (any of their versions) or all")
    return vid


@dataclass(frozen=True)
class Size:
    """How big each experiment is. `horizon` None keeps the scenario's own horizon L."""

    seeds: dict[str, int]
    episodes: int
    eval_every: int = 10
    test_episodes: int = 5
    horizon: int | None = None
    study_seeds: int = 5


FULL = Size(seeds={"figureeight1": 10, "merge1": 5}, episodes=300)

# The paper's protocol (horizon, tests every 10 episodes, 5 test episodes) cut to 3 seeds and
# the first 60 episodes, the paper's first two table columns. A figureeight1 run of 60
# episodes takes ~75 s on one core, so the 4 learners x 3 seeds take ~8 min on 2 workers.
QUICK = Size(seeds={"figureeight1": 3, "merge1": 2}, episodes=60, eval_every=10,
             test_episodes=5, horizon=None, study_seeds=2)

QUICK_NOTE = "reduced run (svmix reproduce --quick): {seeds} seeds, {episodes} episodes, " \
             "{tests} test episodes per evaluation, horizon {horizon}"


def departs_from_protocol(size: Size, scenarios: list[str], study: bool = False) -> bool:
    """Whether ``size`` differs from the paper's protocol for these experiments (asking for
    the protocol's own seed count or episodes is not a reduced run)."""
    if any(size.seeds.get(family(s)) != FULL.seeds.get(family(s)) for s in scenarios):
        return True
    if study and size.study_seeds != FULL.study_seeds:
        return True
    return any(getattr(size, f) != getattr(FULL, f)
               for f in ("episodes", "eval_every", "test_episodes", "horizon"))


def override_note(size: Size, scenarios: list[str], study: bool = False) -> str:
    """The label of a run whose size was set by hand: each departure from the protocol with the
    protocol's value, called *reduced* only if every departure is a reduction, *extended* if
    every one is an increase (a larger budget), *off the paper's protocol* otherwise."""
    changes: list[tuple[str, int]] = []  # (text, sign: -1 smaller, +1 larger, 0 other)
    for s in scenarios:
        mine, paper = size.seeds.get(family(s)), FULL.seeds.get(family(s))
        if mine is not None and paper is not None and mine != paper:
            changes.append((f"{mine} seeds on {s} (protocol: {paper})", -1 if mine < paper else 1))
    if study and size.study_seeds != FULL.study_seeds:
        changes.append((f"{size.study_seeds} seeds per study setting (protocol: "
                        f"{FULL.study_seeds})", -1 if size.study_seeds < FULL.study_seeds else 1))
    if size.episodes != FULL.episodes:
        changes.append((f"{size.episodes} episodes (protocol: {FULL.episodes})",
                        -1 if size.episodes < FULL.episodes else 1))
    if size.test_episodes != FULL.test_episodes:
        changes.append((f"{size.test_episodes} test episodes per evaluation (protocol: "
                        f"{FULL.test_episodes})", -1 if size.test_episodes < FULL.test_episodes else 1))
    if size.eval_every != FULL.eval_every:
        changes.append((f"tests every {size.eval_every} episodes (protocol: {FULL.eval_every})", 0))
    if size.horizon is not None:
        changes.append((f"horizon {size.horizon} (protocol: the scenario's)", -1))
    signs = {sign for _, sign in changes}
    kind = ("reduced run" if signs == {-1} else "extended run" if signs == {1}
            else "off the paper's protocol")
    return f"{kind} (svmix reproduce with overrides): " + ", ".join(t for t, _ in changes)


def quick_note(size: Size, scenarios: list[str]) -> str:
    seeds = "/".join(str(size.seeds.get(family(s), max(size.seeds.values())))
                     for s in scenarios)
    return QUICK_NOTE.format(seeds=seeds, episodes=size.episodes, tests=size.test_episodes,
                             horizon=size.horizon or "as in the paper")


def _fixed(size: Size) -> dict:
    fixed = {"eval_every": size.eval_every, "test_episodes": size.test_episodes,
             "no_progress": True}
    if size.horizon:
        fixed["horizon"] = size.horizon
    return fixed


def parse_algos(text: str) -> list[str]:
    """'vdn, ippo' -> ['vdn', 'ippo'], each one of the experiment's methods, no repeats."""
    known = PAPER_ALGOS + EXTENDED_ALGOS
    algos = [a.strip() for a in text.split(",") if a.strip()]
    if not algos:
        raise ValueError("--algos is empty; give a comma list such as vdn,ippo,mappo")
    unknown = [a for a in algos if a not in known]
    if unknown:
        raise ValueError(f"--algos: unknown method(s) {', '.join(unknown)}; "
                         f"the experiment's methods are {', '.join(known)}")
    return list(dict.fromkeys(algos))


def paper_cells(scenarios: list[str], size: Size, extended: bool = False,
                algos: list[str] | None = None) -> list[RunSpec]:
    """The paper's main experiment: every method on every scenario, that scenario's seeds."""
    algos = list(algos or (PAPER_ALGOS + (EXTENDED_ALGOS if extended else ())))
    grids = [Grid([s], algos, list(range(size.seeds[family(s)])), size.episodes, {},
                  _fixed(size)) for s in scenarios]
    return unite(grids)


def sgnn_study_cells(size: Size, scenario: str = "figureeight1") -> list[RunSpec]:
    """The paper's SGNN study: p, K, F each varied with the other two held (p=0.7, K=3, F=32).

    All three are in every cell's name, so the shared cell p=0.7, K=3, F=32 is one set of
    runs, not three."""
    seeds = list(range(size.study_seeds))
    base = {"keep_prob": [0.7], "order": [3], "filters": [32]}
    studies = {"keep_prob": [0.1, 0.3, 0.5, 0.7, 0.9], "order": [2, 3, 4, 5, 6],
               "filters": [16, 32, 48, 64, 80]}
    grids = [Grid([scenario], ["svmix"], seeds, size.episodes, {**base, name: vals},
                  _fixed(size)) for name, vals in studies.items()]
    return unite(grids)
