"""Fast path of the MDP for the native merge kernel (see svmix.envs.mdp): compiled gathers
and sums over the kernel's env-major arrays (svmix.sim.merge_mdp)."""

from __future__ import annotations

import numpy as np

from ..sim import merge_mdp
from . import mdp
from .mdp import _EPS32


class MergeFast:
    """Merge, paper observations. `observe` also builds both graphs (they need the same
    agent positions); `graphs` hands them out for the mask `observe` returned last."""

    def __init__(self, k):
        self._mask = None
        self._g = self._close = None
        self._parallel = k._parallel

    def observe(self, k):
        sc = k.scenario
        B, N = k.num_envs, k.num_agents
        obs = np.empty((B, N, 9), np.float32)
        mask = np.empty((B, N), bool)
        # fresh arrays each call: callers keep earlier observations and graphs
        g = np.empty((B, N, N), bool)
        close = np.empty((B, N, N), bool)
        run = merge_mdp.observe_parallel if self._parallel else merge_mdp.observe_serial
        run(k._F, k._I, k._xy, k.agent_vehicle, sc.speed_limit_mps, k.half_extent,
            sc.comm_range_m ** 2, obs, mask, g, close)
        self._mask, self._g, self._close = mask, g, close
        return obs, obs.reshape(B, -1), mask

    def rewards(self, k, collided):
        sc = k.scenario
        out = np.empty((k.num_envs, 4))
        merge_mdp.rewards(k._F, k._I, k._Z, k._xy, k._P, sc.desired_speed_mps,
                          float(sc.penalty_coef), sc.desired_gap_m, _EPS32,
                          np.ascontiguousarray(collided, bool), out)
        return {"reward": out[:, 0], "speed": out[:, 1], "headway_penalty": out[:, 2]}, out[:, 3]

    def graphs(self, k, mask):
        if mask is not self._mask:  # not the mask `observe` returned: the definition
            return mdp.agent_graph(mask), mdp.v2v_graph(k, mask)
        return self._g, self._close
