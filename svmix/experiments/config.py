"""The paper's protocol as data: a run's config (:class:`ProtocolConfig`), how its envs and
learner are built, its test seeds and test episodes, IDM's score on the same traffic, and
the config.yaml it records (and reads back, on any benchmark version svmix still has)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..algos.idm import IDMPolicy
from ..algos.rollout import evaluate
from ..algos import registry
from ..algos.registry import LearnerConfig
from ..algos.vd_config import VDPPOConfig
from ..envs.vec import make_vec_env
from .. import registry as benchmarks

__all__ = ["ALGOS", "ProtocolConfig", "build_env", "build_policy", "eval_seed", "run_tests",
           "idm_reference", "resolved_config", "configs_from_dict"]

#: --algo choices when this module was imported; validation reads the registry live, so a
#: mixer registered later is accepted too.
ALGOS = registry.algo_names()


@dataclass(frozen=True)
class ProtocolConfig:
    """What is trained where, and how it is evaluated (the paper's defaults, Section V)."""

    scenario: str = "figureeight1"
    algo: str = "svmix"
    seed: int = 0
    episodes: int = 300  #: N_episode training episodes
    num_envs: int = 1  #: B episodes in parallel per round (the paper: 1)
    eval_every: int = 10  #: training episodes between evaluations
    test_episodes: int = 5  #: test episodes per evaluation (actions mu_i)
    horizon: int | None = None  #: override the scenario's horizon L (quick runs)
    backend: str = "native"  #: simulator: "native" or "sumo" (svmix[sumo])
    #: the benchmark's variant fields this run sets (``svmix train --set FIELD=VALUE``)
    scenario_overrides: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            raise ValueError(f"seed={self.seed!r} is invalid: must be an integer >= 0")
        if self.algo not in registry.algo_names():
            raise ValueError(f"algo={self.algo!r} is invalid: must be one of "
                             f"{registry.algo_names()}")
        for name in ("episodes", "num_envs", "eval_every", "test_episodes"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < (0 if name == "episodes" else 1):
                raise ValueError(f"{name}={v!r} is invalid: must be an integer >= "
                                 f"{0 if name == 'episodes' else 1}")
        if self.backend not in ("native", "sumo"):
            raise ValueError(f"backend={self.backend!r} is invalid: must be 'native' or 'sumo'")
        if self.horizon is not None and self.horizon < 1:
            raise ValueError(f"horizon={self.horizon!r} is invalid: must be >= 1")
        if not isinstance(self.scenario_overrides, dict):
            raise ValueError(f"scenario_overrides={self.scenario_overrides!r} is invalid: "
                             "must be a mapping of scenario fields to values")
        # the full versioned ID, so that run folders, configs and reports name it
        object.__setattr__(self, "scenario", benchmarks.resolve(self.scenario))
        benchmarks.check_variants(self.scenario, self.scenario_overrides)
        benchmarks.get_scenario(self.scenario, **self.overrides())  # a bad value fails here

    def overrides(self) -> dict[str, Any]:
        """The scenario fields this run changes (the horizon last: --horizon wins)."""
        out = dict(self.scenario_overrides)
        if self.horizon is not None:
            out["horizon_steps"] = int(self.horizon)
        return out


def build_env(pc: ProtocolConfig, num_envs: int, seed: int | None, **kw: Any):
    """The run's env; ``kw`` (make_vec_env arguments, scenario fields included) wins over
    the run's own scenario overrides."""
    return make_vec_env(pc.scenario, num_envs=num_envs, seed=seed, backend=pc.backend,
                        **{**pc.overrides(), **kw})


def build_policy(pc: ProtocolConfig, lc: VDPPOConfig, env):
    """The learner the registry gives for ``lc.algo`` (IDMPolicy for idm)."""
    if pc.algo == "idm":
        return IDMPolicy()
    return registry.build_learner(lc, env.num_agents, env.obs_dim, env.state_dim)


def eval_seed(seed: int, index: int) -> int:
    """Seed of the test env at evaluation ``index`` of the run seeded ``seed``."""
    return int(np.random.SeedSequence([seed, index, 0x7E57]).generate_state(1)[0])


def run_tests(policy, eval_env, seed: int, index: int) -> list[dict]:
    """The protocol's test episodes at evaluation ``index`` of the run seeded ``seed``: every
    env of ``eval_env`` once, on that evaluation's traffic, with ``policy.act``'s
    deterministic actions (anything with svmix's learners' ``act`` method: a third-party
    policy is tested on the same traffic this way)."""
    eval_env.kernel.seed(eval_seed(seed, index))
    return evaluate(lambda obs: policy.act(obs, deterministic=True)[0], eval_env)


def idm_reference(pc: ProtocolConfig, eval_env, evals: int) -> dict:
    """The IDM baseline on the test traffic of a run's first and last evaluations (every
    vehicle on IDM): the reference line of its curve, recorded in summary.json."""
    indices = sorted({0, max(evals - 1, 0)})
    recs = []
    for i in indices:
        eval_env.kernel.seed(eval_seed(pc.seed, i))
        recs += evaluate(lambda obs: None, eval_env)
    u = np.array([r["utility"] for r in recs])
    return {"utility_mean": float(u.mean()), "utility_std": float(u.std()),
            "episodes": len(recs), "evaluations": indices}


def resolved_config(pc: ProtocolConfig, lc: VDPPOConfig, env, policy=None) -> dict:
    """The run's config.yaml; with ``policy``, also its communication accounting (and, for
    firl, the ``firl`` section with tau and the counted N_para)."""
    cfg = {"protocol": dataclasses.asdict(pc)}
    if pc.algo != "idm":
        cfg["learner"] = dataclasses.asdict(lc)
    cfg["scenario"] = {"id": pc.scenario, "label": benchmarks.label(env.scenario),
                       "variants": benchmarks.variant_fields(env.scenario),
                       "type": type(env.scenario).__name__,
                       **dataclasses.asdict(env.scenario)}
    cfg["env"] = {"num_agents": env.num_agents, "obs_dim": env.obs_dim,
                  "state_dim": env.state_dim, "horizon": env.horizon}
    if policy is not None:
        cfg["parameter_counts"] = policy.parameter_counts()
        comm = registry.communication_overhead(policy, env.num_agents)
        if comm:
            cfg["communication"] = comm
        if "n_para" in comm:
            cfg["firl"] = {"tau": comm["tau"], "n_para": comm["n_para"]}
    return cfg


def protocol_of_config(cfg: dict) -> dict:
    """The protocol section of a run config, naming the benchmark version it ran on: the one
    it records, or, for a run made before versions existed, the version its recorded fields
    match (with the variants it set). A one-line ValueError when that version is gone."""
    proto = dict(cfg["protocol"])
    recorded = cfg.get("scenario")
    if not isinstance(recorded, dict):
        return proto
    commit = (cfg.get("provenance") or {}).get("git_commit")
    fields = {k: v for k, v in recorded.items() if k not in ("id", "label", "variants")}
    vid = benchmarks.version_of_recorded(fields, commit)
    proto["scenario"] = vid
    if "id" not in recorded:  # made before versions: its variants from its fields
        proto["scenario_overrides"] = {**benchmarks.overrides_of_recorded(fields, vid),
                                       **(proto.get("scenario_overrides") or {})}
        proto["scenario_overrides"].pop("horizon_steps", None)  # --horizon records it
    return proto


def configs_from_dict(cfg: dict) -> tuple[ProtocolConfig, LearnerConfig]:
    pc = ProtocolConfig(**protocol_of_config(cfg))
    lc = LearnerConfig.from_dict(cfg.get("learner", {"algo": "svmix"}))
    return pc, lc
