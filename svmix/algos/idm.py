"""The IDM baseline (the paper's "optimal baseline"): no learning, every vehicle human.

``env.step(None)`` drives every RL vehicle with the human IDM controller (its failsafe and
right of way included), so the policy only has to answer None.
"""

from __future__ import annotations

import numpy as np

__all__ = ["IDMPolicy"]


class IDMPolicy:
    """Stateless policy object with the learner's acting and bookkeeping interface."""

    def act(self, obs: np.ndarray, deterministic: bool = True) -> tuple[None, None]:
        return None, None

    def parameter_counts(self) -> dict[str, int]:
        return {"actor_per_agent": 0, "critic_per_agent": 0, "agent_total": 0, "mixer": 0}

    def checkpoint_state(self) -> dict:
        return {}

    def load_checkpoint_state(self, d: dict) -> None:
        pass
