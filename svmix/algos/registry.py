"""Which learner serves each ``--algo``, its config, and its communication overhead.

Every registered mixer name is an algo of the value-decomposition learner (so a new mixer is
trainable as ``svmix train --algo <name>`` with no further wiring); on top of those come the
learners without a decomposition: ``ippo`` (independent PPO), ``firl`` (independent PPO with
federated consensus) and ``mappo`` (centralised critic, via the ``central`` mixer), and the
``idm`` baseline (no learner).
"""

from __future__ import annotations

import dataclasses
import inspect
from dataclasses import dataclass

from ..nn.mixers import MIXERS
from .firl import FIRL
from .ippo import IndependentPPO
from .mappo import MAPPO
from .vd_config import FIRL_GRAPHS, VD_ALGOS, LearnerFields, VDPPOConfig
from .vd_ppo import VDPPO

__all__ = ["OTHER_ALGOS", "algo_names", "LearnerConfig", "as_learner_config", "build_learner",
           "communication_overhead"]

#: learners that are not "the VD learner with mixer <algo>"; name -> class
_LEARNERS = {"ippo": IndependentPPO, "firl": FIRL, "mappo": MAPPO}
OTHER_ALGOS = (*_LEARNERS, "idm")


def algo_names() -> tuple[str, ...]:
    """All --algo choices, read from the mixer registry now (mixers registered late count)."""
    return (*sorted(MIXERS), *OTHER_ALGOS)


# Mixer constructor argument -> config field, where the names differ; any other argument is
# filled from the config field of the same name if there is one (else the mixer's default).
_MIXER_ARG_FIELD = {"normalise": "normalise_shift", "num_heads": "mgan_heads",
                    "width": "mgan_width"}
_NOT_KWARGS = ("self", "num_agents", "state_dim", "obs_dim")


@dataclass(frozen=True)
class LearnerConfig(LearnerFields):
    """LearnerFields, checked: every learner algo (the VD fields keep their meaning).

    ``algo`` may be any name of :func:`algo_names` except idm. ``mappo`` implies
    ``per_agent_ratio=True`` (MAPPO's per-agent clip) and is stored that way.
    """

    def __post_init__(self) -> None:
        learner_algos = tuple(a for a in algo_names() if a != "idm")
        if self.algo not in learner_algos:
            raise ValueError(f"algo={self.algo!r} is invalid: must be one of {learner_algos}")
        if not isinstance(self.tau, int) or self.tau < 1:
            raise ValueError(f"tau={self.tau!r} is invalid: must be an integer >= 1")
        if self.firl_graph not in FIRL_GRAPHS:
            raise ValueError(f"firl_graph={self.firl_graph!r} is invalid: must be one of "
                             f"{FIRL_GRAPHS}")
        # Reuse the base class's field checks as they are (and as they evolve): validate a
        # copy whose algo the base accepts, then keep its normalised values (e.g. hidden).
        base = {f.name: getattr(self, f.name) for f in dataclasses.fields(VDPPOConfig)}
        checked = VDPPOConfig(**{**base, "algo": VD_ALGOS[0]})
        for name in base:
            if name != "algo":
                object.__setattr__(self, name, getattr(checked, name))
        if self.algo == "mappo":
            object.__setattr__(self, "per_agent_ratio", True)

    def mixer_kwargs(self) -> dict:
        """The base mapping for the paper's mixers; for any other registered mixer, its
        constructor arguments filled from same-named config fields."""
        if self.algo in VD_ALGOS:
            return super().mixer_kwargs()
        cls = MIXERS.get(self.algo)
        if cls is None:
            return {}
        kw = {}
        for arg in inspect.signature(cls.__init__).parameters:
            field = _MIXER_ARG_FIELD.get(arg, arg)
            if arg not in _NOT_KWARGS and hasattr(self, field):
                kw[arg] = getattr(self, field)
        return kw


def as_learner_config(lc: VDPPOConfig) -> LearnerConfig:
    """A LearnerConfig with the same fields (a plain VDPPOConfig gets tau's default)."""
    if isinstance(lc, LearnerConfig):
        return lc
    return LearnerConfig.from_dict(dataclasses.asdict(lc))


def build_learner(lc: VDPPOConfig, num_agents: int, obs_dim: int, state_dim: int):
    lc = as_learner_config(lc)
    cls = _LEARNERS.get(lc.algo, VDPPO)
    return cls(lc, num_agents, obs_dim, state_dim)


def communication_overhead(policy, num_agents: int) -> dict:
    """Numbers exchanged per update, from the learner actually built.

    firl: what was actually sent (``numbers_sent``, counted by the learner) per update so
    far, with the nominal formula of its graph (complete: N*N_para/tau, the paper's; ring:
    2N*N_para/tau; v2v: 2|E_t|*N_para/tau, |E_t| the edges of G_t at each round); before
    any update the nominal value (v2v: its complete-graph upper bound N(N-1)*N_para/tau);
    value decomposition (every mixer, mappo included): N * N_epoch * N_batch (each epoch,
    every agent's value of every sample goes to the mixer; for mappo the central critic
    returns every agent's advantage of every sample instead, the same count; the state
    both need is not counted, as in the paper); ippo: 0 (nothing is exchanged);
    idm: {} (no learning).
    """
    n = num_agents
    if isinstance(policy, FIRL):
        formula, edges = {"complete": ("N*N_para/tau", 1),
                          "ring": ("2N*N_para/tau", 2 if n > 2 else n - 1),
                          "v2v": ("2|E_t|*N_para/tau", n - 1)}[policy.graph_kind]
        nominal = n * edges * policy.n_para / policy.tau
        measured = policy.numbers_sent / policy.updates_done if policy.updates_done else None
        return {"comm_overhead_per_update": measured if measured is not None else nominal,
                "comm_overhead_formula": formula, "comm_numbers_sent": policy.numbers_sent,
                "comm_counted": measured is not None, "firl_graph": policy.graph_kind,
                "n_para": policy.n_para, "tau": policy.tau}
    if isinstance(policy, IndependentPPO):
        return {"comm_overhead_per_update": 0, "comm_overhead_formula": "0 (independent)"}
    if isinstance(policy, VDPPO):
        c = policy.config
        return {"comm_overhead_per_update": n * c.epochs * c.batch_size,
                "comm_overhead_formula": "N*N_epoch*N_batch"}
    return {}
