"""The benchmarks as frozen, versioned IDs: ``figureeight1-v1``, ``merge1-v2``, ...

A version is the frozen set of every scenario field that changes the dynamics, the reward or
the observation (Gymnasium's convention, ``HalfCheetah-v5``): once results are published on a
version it never changes, and a new behaviour is a new version. The bare name (``merge1``)
means the latest version. Each registered version is pinned by a golden-trajectory test
(tests/test_versions.py).

Variants a user may study (RL vehicles not held at the crossing, Flow's relative observation,
the paper's distance penalty, ...) are named fields, listed in VARIANT_FIELDS; a run records
the variants it used next to the ID. Any other field may still be changed from Python
(``get_scenario("merge1", speed_dev=0.0)``), as Gymnasium's ``make`` takes keyword arguments;
such a scenario is reported as modified, never as the version itself.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from .scenarios import FigureEight, Merge, Ring, Scenario

#: field -> what it changes, for the docs and the CLI's error messages
VARIANT_FIELDS: dict[str, str] = {
    "rl_protected": "figure eight: false lets RL commands through the crossing unchecked "
                    "(SUMO's speed mode 1 holds them, as it holds humans, by default)",
    "start": "figure eight: 'flow' starts the vehicles where Flow's last commit placed them "
             "('clear': evenly spaced, clear of the crossing)",
    "obs_mode": "'relative' is Flow's observation (own speed, speed differences and gaps to "
                "the leader and follower) instead of the paper's (v, x, y) of three vehicles; "
                "figure eight: 'crossing' adds (v, x, y) of the agent's foe at its next "
                "crossing to the paper's",
    "reward": "merge: 'distance' is the paper's distance penalty (eq. 2 with C2 = "
              "desired_gap_m) instead of Flow's time-headway reward",
    "desired_gap_m": "C2 of the distance penalty (front to front), with reward='distance'",
    "penalty_coef": "alpha, the weight of the reward's penalty term",
    "horizon_steps": "L, steps per episode (shorter episodes for quick checks)",
    "comm_range_m": "the V2V range of the communication graph G_t (FIRL's consensus)",
}


def _figure_eight(name: str, num_rl: int, version: int = 1) -> FigureEight:
    return FigureEight(name=name, version=version, num_rl=num_rl,
                       rl_stops_dead_on_junction=version >= 2)


def _merge(name: str, version: int, rl_fraction: float, agents: int, reward: str) -> Merge:
    return Merge(name=name, version=version, rl_fraction=rl_fraction, agents=agents,
                 reward=reward)


#: every registered version, by ID, with one line on what it is
VERSIONS: dict[str, tuple[Scenario, str]] = {
    "figureeight0-v1": (_figure_eight("figureeight0", 1),
                        "1 RL + 13 human vehicles; SUMO 1.28's junction model under Flow's "
                        "speed mode 1; Flow's desired-velocity reward"),
    "figureeight1-v1": (_figure_eight("figureeight1", 7),
                        "7 RL + 7 human, alternating (the paper's); as figureeight0-v1"),
    "figureeight2-v1": (_figure_eight("figureeight2", 14),
                        "14 RL vehicles; as figureeight0-v1"),
    "figureeight0-v2": (_figure_eight("figureeight0", 1, 2),
                        "as figureeight0-v1, but an RL car under commands stops for a "
                        "junction foe on its internal lane within one step, as SUMO stops "
                        "it (v1: at most the emergency deceleration, so a same-step pair "
                        "collided where SUMO's does not)"),
    "figureeight1-v2": (_figure_eight("figureeight1", 7, 2),
                        "7 RL + 7 human, alternating (the paper's); as figureeight0-v2"),
    "figureeight2-v2": (_figure_eight("figureeight2", 14, 2),
                        "14 RL vehicles; as figureeight0-v2"),
    "merge0-v2": (_merge("merge0", 2, 0.1, 5, "flow"),
                  "10 % RL, N = 5; SUMO 1.28's merge (ramp priority, insertion, Flow's "
                  "start); Flow's merge reward (time-headway penalty of the RL vehicles)"),
    "merge1-v1": (_merge("merge1", 1, 0.25, 13, "distance"),
                  "25 % RL, N = 13, with the paper's distance penalty (C2 = 10 m); "
                  "dynamics as merge1-v2"),
    "merge1-v2": (_merge("merge1", 2, 0.25, 13, "flow"),
                  "25 % RL, N = 13 (the paper's); as merge0-v2"),
    "merge2-v2": (_merge("merge2", 2, 1.0 / 3.0, 17, "flow"),
                  "33 % RL, N = 17; as merge0-v2"),
    "merge0-queue-v1": (Merge(name="merge0-queue", version=1, rl_fraction=0.1, agents=5,
                              reward="flow", reward_counts_waiting=True),
                        "merge0-v2 whose speed term counts every vehicle waiting to enter "
                        "at speed 0 (holding vehicles out does not pay)"),
    "merge1-queue-v1": (Merge(name="merge1-queue", version=1, rl_fraction=0.25, agents=13,
                              reward="flow", reward_counts_waiting=True),
                        "merge1-v2 with the waiting vehicles in the speed term, as "
                        "merge0-queue-v1"),
    "merge2-queue-v1": (Merge(name="merge2-queue", version=1, rl_fraction=1.0 / 3.0,
                              agents=17, reward="flow", reward_counts_waiting=True),
                        "merge2-v2 with the waiting vehicles in the speed term, as "
                        "merge0-queue-v1"),
    "ring0-v1": (Ring(name="ring0", version=1),
                 "Flow's ring (Wu et al.; Sugiyama's 22 vehicles on 230 m): 21 noisy IDM "
                 "humans, 1 RL car bounded to +-1 m/s2, 750 warm-up steps; native only"),
}

#: versions that were registered once and are gone: ID -> (what it was, the last svmix
#: commit that had it). A run made on one is refused with this line.
REMOVED: dict[str, tuple[str, str]] = {}


def _latest() -> dict[str, str]:
    out: dict[str, str] = {}
    for vid, (sc, _) in VERSIONS.items():
        if sc.name not in out or sc.version > VERSIONS[out[sc.name]][0].version:
            out[sc.name] = vid
    return out


#: bare name -> the ID of its latest version
LATEST: dict[str, str] = _latest()
#: bare name -> the latest version's scenario
PRESETS: dict[str, Scenario] = {name: VERSIONS[vid][0] for name, vid in LATEST.items()}


def benchmark_names() -> list[str]:
    return sorted(LATEST)


def resolve(name: str) -> str:
    """The full versioned ID of ``name`` (a bare name means the latest version); a one-line
    ValueError naming the valid IDs for anything else."""
    if not isinstance(name, str):
        raise ValueError(f"scenario={name!r} is invalid: must be a benchmark ID such as "
                         f"{LATEST['figureeight1']}")
    if name in VERSIONS:
        return name
    if name in LATEST:
        return LATEST[name]
    if name in REMOVED:
        what, commit = REMOVED[name]
        raise ValueError(f"scenario {name!r} ({what}) was removed from svmix; svmix commit "
                         f"{commit} has it")
    base = name.rsplit("-v", 1)[0]
    if base in LATEST:
        valid = ", ".join(v for v in VERSIONS if VERSIONS[v][0].name == base)
        raise ValueError(f"scenario {name!r} has no such version: {base} has {valid} "
                         f"(the bare name {base} is {LATEST[base]})")
    raise ValueError(f"scenario {name!r} is unknown: must be one of "
                     f"{', '.join(benchmark_names())} (the latest version) or a versioned ID: "
                     f"{', '.join(VERSIONS)}")


def family(scenario: str) -> str:
    """The bare benchmark name of an ID: 'merge1-v2' -> 'merge1' ('merge1' -> 'merge1')."""
    base, sep, ver = scenario.rpartition("-v")
    return base if sep and ver.isdigit() else scenario


def same_benchmark(runs_scenario: str, wanted: str) -> bool:
    """Whether a run's scenario is the benchmark ``wanted``: the same ID, or, for a bare
    name, any version of it (a report groups runs by their own full ID)."""
    return runs_scenario == wanted or (family(wanted) == wanted
                                       and family(runs_scenario) == wanted)


def registered(name: str) -> Scenario:
    """The frozen scenario of a benchmark ID or bare name."""
    return VERSIONS[resolve(name)][0]


def get_scenario(scenario: str | Scenario, **overrides: Any) -> Scenario:
    """A benchmark by ID or bare name (or a scenario object), with fields replaced by
    ``overrides``. Replacing a field outside VARIANT_FIELDS makes a modified scenario
    (`modified_fields` lists what), which runs and reports never call by the version's ID."""
    if isinstance(scenario, str):
        base = registered(scenario)
    elif isinstance(scenario, Scenario):
        base = scenario
    else:
        raise ValueError(f"scenario={scenario!r} is invalid: must be a benchmark ID or a "
                         "FigureEight / Merge object")
    if not overrides:
        return base
    names = {f.name for f in dataclasses.fields(base)}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise ValueError(f"unknown {type(base).__name__} field(s) {', '.join(unknown)}: "
                         f"valid fields are {', '.join(sorted(names))}")
    for frozen in ("name", "version"):
        if frozen in overrides and overrides[frozen] != getattr(base, frozen):
            raise ValueError(f"{frozen} cannot be overridden: choose the benchmark ID instead "
                             f"(one of {', '.join(VERSIONS)})")
    for name in ("human", "junction_human"):
        if isinstance(overrides.get(name), dict):
            overrides = {**overrides,
                         name: dataclasses.replace(getattr(base, name), **overrides[name])}
    return dataclasses.replace(base, **overrides)


def check_variants(scenario: str, fields: dict[str, Any]) -> None:
    """A one-line ValueError unless every field is a variant that acts on ``scenario``."""
    sc = registered(scenario)
    own = {f.name for f in dataclasses.fields(sc)}
    for name in fields:
        if name not in VARIANT_FIELDS or name not in own:
            usable = ", ".join(f for f in VARIANT_FIELDS if f in own)
            raise ValueError(f"{name} is not a variant of {resolve(scenario)}: a benchmark "
                             f"version is frozen; its variants are {usable}")
        if name == "desired_gap_m" and fields.get("reward", sc.reward) != "distance":
            raise ValueError("desired_gap_m acts only with reward='distance' (add --set "
                             "reward=\"distance\")")


def _diff(sc: Scenario) -> dict[str, Any]:
    vid = f"{sc.name}-v{sc.version}"
    if vid not in VERSIONS:
        return {f.name: getattr(sc, f.name) for f in dataclasses.fields(sc)}
    base = VERSIONS[vid][0]
    return {f.name: getattr(sc, f.name) for f in dataclasses.fields(sc)
            if getattr(sc, f.name) != getattr(base, f.name)}


def benchmark_id(sc: Scenario) -> str:
    """The versioned ID a scenario object was made from (``figureeight`` for a hand-built one)."""
    vid = f"{sc.name}-v{sc.version}"
    return vid if vid in VERSIONS else sc.name


def variant_fields(sc: Scenario) -> dict[str, Any]:
    """The variant fields that differ from the version."""
    return {k: v for k, v in _diff(sc).items() if k in VARIANT_FIELDS}


def modified_fields(sc: Scenario) -> dict[str, Any]:
    """The non-variant fields that differ from the version (empty for the version itself)."""
    return {k: v for k, v in _diff(sc).items() if k not in VARIANT_FIELDS}


def label(sc: Scenario) -> str:
    """``merge1-v2``, ``merge1-v2 (reward='distance')``, or with modified fields marked."""
    parts = [f"{k}={v!r}" for k, v in variant_fields(sc).items() if k != "horizon_steps"]
    mod = modified_fields(sc)
    if mod:
        parts.append("modified: " + ", ".join(f"{k}={v!r}" for k, v in mod.items()))
    return benchmark_id(sc) + (f" ({'; '.join(parts)})" if parts else "")


# -- runs made before a version existed -------------------------------------------------

def _unrecorded_before_versions(name: str) -> dict[str, Any]:
    """Fields a run recorded before versions existed lacks, with the values it ran on: the
    merge's reward was the distance penalty (the figure eight's, with alpha = 0, is the speed
    term either way); the figure eight's RL cars braked on the junction as in v1."""
    out: dict[str, Any] = {"reward": "distance" if name.startswith("merge") else "flow",
                           "headway_time_s": 1.0}
    if name.startswith("merge"):
        out["reward_counts_waiting"] = False
    else:  # figure-eight runs then braked RL cars on the junction as v1 does
        out["rl_stops_dead_on_junction"] = False
    return out
#: fields that selected models svmix no longer has, with the values under which such a run
#: ran on today's model (None: the field acted only with a removed model, any value does)
_REMOVED_FIELDS: dict[str, tuple | None] = {
    "crossing": ("link_leader",), "junction_speeds": ("idm",), "rl_speed_cap": ("auto", "idm"),
    "tie_break": None, "occupied_zone_blocks": None, "junction_entry_m": None,
    "insertion": ("idm",), "rl_cap_includes_yield": (True,), "sumo_mode": ("flow",),
    "junction": ("flow",), "right_of_way": ("ramp",),
    # parameters no model reads any more (the priority crossing's gap acceptance, a ramp
    # driver's patience under main-road priority)
    "gap_acceptance_s": None, "merge_patience_s": None,
}


def version_of_recorded(recorded: dict[str, Any], commit: str | None = None) -> str:
    """The registered ID a run's config.yaml scenario section was made on.

    A run that records its version gets it back (or a one-line ValueError if that version is
    gone). A run made before versions existed is matched by its fields against every version
    of its benchmark; one that matches none ran on a development state svmix no longer has,
    and the error says which fields differ and which commit made the run."""
    name = recorded.get("name")
    made_by = f"svmix commit {commit[:12]}" if commit else "an svmix commit it did not record"
    if "version" in recorded:
        vid = f"{name}-v{recorded['version']}"
        if vid in VERSIONS:
            return vid
        what = REMOVED.get(vid, ("a version svmix no longer has",))[0]
        raise ValueError(f"the run was made on {vid} ({what}), which svmix no longer has; "
                         f"it was made by {made_by}: check that out to use the run")
    if name not in LATEST:
        raise ValueError(f"the run was made on scenario {name!r}, which svmix does not have; "
                         f"it was made by {made_by}")
    fields = {f.name for f in dataclasses.fields(registered(name))} - {"version"}
    rec = {**_unrecorded_before_versions(name), **recorded}
    best: tuple[int, str, list[str]] | None = None
    matches: list[tuple[int, str]] = []  # (variant fields it would set, ID)
    for vid, (sc, _) in VERSIONS.items():
        if sc.name != name:
            continue
        differ, variants = [], 0
        for f in sorted(fields):
            want = dataclasses.asdict(sc)[f] if dataclasses.is_dataclass(getattr(sc, f)) \
                else getattr(sc, f)
            same = f in rec and _plain(rec[f]) == _plain(want)
            if f in VARIANT_FIELDS:
                variants += f in rec and not same
            elif not same:
                differ.append(f"{f}={rec.get(f, '(absent)')!r}")
        extra = sorted(set(rec) - fields - {"version", "kind", "type", "name"})
        differ += [f"{f}={rec[f]!r}" for f in extra
                   if f not in _REMOVED_FIELDS or (_REMOVED_FIELDS[f] is not None
                                                   and rec[f] not in _REMOVED_FIELDS[f])]
        if not differ:
            matches.append((variants, vid))
        elif best is None or len(differ) < best[0]:
            best = (len(differ), vid, differ)
    if matches:  # the version it needs the fewest variants of (merge1-v1 for the distance
        return min(matches)[1]  # reward, not merge1-v2 with reward='distance')
    assert best is not None
    shown = ", ".join(best[2][:6]) + (", ..." if len(best[2]) > 6 else "")
    raise ValueError(f"the run was made on an unversioned development state of {name} "
                     f"({shown}; nearest version {best[1]}), which svmix no longer has; it "
                     f"was made by {made_by}: check that out to use the run")


def _plain(v: Any) -> Any:
    """A value as config.yaml holds it (tuples are lists there)."""
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    return v


def overrides_of_recorded(recorded: dict[str, Any], vid: str) -> dict[str, Any]:
    """The variant fields a recorded scenario set, against version ``vid``."""
    sc = VERSIONS[vid][0]
    return {f: recorded[f] for f in VARIANT_FIELDS
            if f in recorded and hasattr(sc, f) and _plain(recorded[f]) != _plain(getattr(sc, f))}


def version_table() -> list[dict[str, str]]:
    """[{id, latest, what}] for the docs and `svmix benchmarks`."""
    return [{"id": vid, "latest": "yes" if LATEST[sc.name] == vid else "",
             "what": what} for vid, (sc, what) in VERSIONS.items()]
