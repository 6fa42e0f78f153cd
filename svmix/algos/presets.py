"""Named hyperparameter presets for every learner (DESIGN convention 14).

``paper`` is the paper as written: per-agent parameters theta_i, the joint PPO
ratio, N_batch = 256, N_epoch = 4 full-batch steps, the paper's segment advantage (no GAE),
no value or advantage normalisation, the unnormalised SGNN shift S = A + I, a plain Gaussian
policy whose samples the environment clips, and the paper's table values (gamma 0.99,
epsilon 0.2, F 32, K 3, p 0.7, tau 10). They are :class:`LearnerConfig`'s defaults, so
``paper`` resolves to exactly what the learner did before presets existed. FIRL's paper
preset consents over the V2V graph G_t (the paper's "consensus on a specified graph");
``--firl-graph complete`` is the earlier FedAvg.

``tuned`` switches on the ingredients of standard PPO practice (MAPPO, CleanRL), each one
a config field that can be switched back on its own (``INGREDIENTS``):

================  ==========================  ==========  =========================
ingredient        field                       paper       tuned
================  ==========================  ==========  =========================
sharing           share_parameters            False       True (not firl)
minibatches       minibatches                 1           4 (of ~64 rows)
gae               advantage (gae_lambda)      nstep       gae (lambda 0.95)
value_norm        value_norm                  False       True (ValueNorm)
adv_norm          normalise_advantages        False       True
per_agent_ratio   per_agent_ratio             False       True
sgnn_norm         normalise_shift             False       True (svmix only acts on it)
squash            action_dist                 gaussian    tanh (in [low, high])
bootstrap         bootstrap_truncation        False       True (horizon = time limit)
================  ==========================  ==========  =========================

Every other value is the paper's in both presets (learning rates, widths, clip, gamma, the
data budget N_epoch * N_batch = 1,024 samples per segment, each seen N_epoch times). FIRL
keeps per-agent parameters under ``tuned``: its consensus mixes the agents' own parameters,
which one shared set would make meaningless. ``agent_id_input`` (slot one-hot) is available
but off in both presets: figure eight's agents are interchangeable on the ring.

Where the values come from: the ``tuned`` column is standard practice (no value here was
picked on a test seed); CHANGELOG.md summarises what an ablation of the ingredients found.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from .registry import LearnerConfig

__all__ = ["PRESETS", "INGREDIENTS", "preset_overrides", "resolve"]

PRESETS = ("paper", "tuned")

#: ablation name -> (config field, paper value, tuned value)
INGREDIENTS: dict[str, tuple[str, Any, Any]] = {
    "sharing": ("share_parameters", False, True),
    "minibatches": ("minibatches", 1, 4),
    "gae": ("advantage", "nstep", "gae"),
    "value_norm": ("value_norm", False, True),
    "adv_norm": ("normalise_advantages", False, True),
    "per_agent_ratio": ("per_agent_ratio", False, True),
    "sgnn_norm": ("normalise_shift", False, True),
    "squash": ("action_dist", "gaussian", "tanh"),
    # The horizon is a time limit, not a terminal state: the time step is not in the
    # observation, so a 0 target at step 1,500 is a drop the critic cannot predict, and on the
    # figure eight it blurs the one real terminal (a collision). Bootstrapping V_tot of the last
    # observation there removed SVMIX's and MGAN's test collisions (CHANGELOG.md).
    "bootstrap": ("bootstrap_truncation", False, True),
}

# Per-algo exceptions to the tuned column, and why.
_TUNED_EXCEPTIONS: dict[str, dict[str, Any]] = {
    "firl": {"share_parameters": False},  # consensus mixes per-agent parameters
}


def preset_overrides(name: str, algo: str) -> dict[str, Any]:
    """The fields a preset sets away from LearnerConfig's defaults (the paper's), for algo."""
    if name not in PRESETS:
        raise ValueError(f"preset={name!r} is invalid: must be one of {PRESETS}")
    if name == "paper":
        return {}
    out = {field: tuned for field, _, tuned in INGREDIENTS.values()}
    out["gae_lambda"] = 0.95
    out.update(_TUNED_EXCEPTIONS.get(algo, {}))
    return out


def resolve(name: str, algo: str, overrides: dict[str, Any] | None = None) -> LearnerConfig:
    """LearnerConfig of preset ``name`` for ``algo``; ``overrides`` (explicit flags) win over
    single values. ``idm`` has no learner: it resolves as svmix (the config is not used).

    Raises ValueError with a one-line message for an unknown preset or field."""
    overrides = dict(overrides or {})
    names = {f.name for f in dataclasses.fields(LearnerConfig)}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise ValueError(f"unknown learner setting(s) {unknown}")
    learner_algo = "svmix" if algo == "idm" else algo
    values = {**preset_overrides(name, learner_algo), **overrides}
    values.update(algo=learner_algo, preset=name)
    return LearnerConfig(**values)
