"""MAPPO: PPO agents with one shared centralised critic V(s_t) (the field's standard).

Built on the value-decomposition learner unchanged: the "central" mixer
(:class:`svmix.nn.mixers.CentralCritic`) ignores the per-agent values and maps the state
(with the agent mask) to a value, so V_tot = V(s_t) and the learner's returns, detached
bootstrap and 1/2 A^2 value loss are exactly MAPPO's critic update. As in MAPPO, each actor
takes its own PPO-clip ratio pi_i / pi_i,old (``per_agent_ratio=True``) with the shared
advantage A_t = G_t - V(s_t) (one global reward, so one advantage for everyone).

Under the ``paper`` preset it keeps the paper's learner rather than MAPPO's paper: n-step
segment returns (no GAE), no value or advantage normalisation, no entropy bonus, so the
comparison is about the critic, not the tricks; ``--preset tuned`` adds MAPPO's own
ingredients (GAE, ValueNorm, minibatches, parameter sharing, ...) as for every learner. The per-agent critics the base learner builds are never used (the
central mixer does not read V_i, so they get no gradient); they are left in place so the
learner is reused as is, and are excluded from the parameter counts.
"""

from __future__ import annotations

import dataclasses

from ..nn.agents import parameter_count_per_agent
from .vd_ppo import VDPPO

__all__ = ["MAPPO", "CENTRAL_MIXER"]

CENTRAL_MIXER = "central"


class MAPPO(VDPPO):
    def __init__(self, config, num_agents: int, obs_dim: int, state_dim: int) -> None:
        inner = dataclasses.replace(config, algo=CENTRAL_MIXER, per_agent_ratio=True)
        super().__init__(inner, num_agents, obs_dim, state_dim)

    def parameter_counts(self) -> dict[str, int]:
        actor = parameter_count_per_agent(self.actor)
        return {"actor_per_agent": actor, "critic_per_agent": 0, "agent_total": actor,
                "mixer": sum(p.numel() for p in self.mixer.parameters())}
