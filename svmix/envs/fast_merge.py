"""Fast path of the MDP for the native merge kernel (see svmix.envs.mdp): compiled gathers
and sums over the kernel's env-major arrays (svmix.sim.merge_mdp), with the values of the
generic functions (bit for bit, except the summation order of the reward's sums)."""

from __future__ import annotations

import numpy as np

from ..sim import merge_mdp
from . import mdp
from .mdp import _EPS32


class MergeFast:
    """Merge, paper observations. `observe` also builds both graphs (they need the same
    agent positions); `graphs` hands them out for the mask `observe` returned last.
    Every call returns fresh arrays: callers (rollout buffers) keep earlier ones."""

    def __init__(self, k):
        sc = k.scenario
        self._mask = self._g = self._close = None
        self._obs_consts = (float(sc.speed_limit_mps), float(k.half_extent),
                            float(sc.comm_range_m) ** 2)
        self._rew_consts = (float(sc.desired_speed_mps), float(sc.penalty_coef),
                            float(sc.desired_gap_m), _EPS32)

    def _buffers(self, k):
        B, N = k.num_envs, k.num_agents
        return (np.empty((B, N, 9), np.float32), np.empty((B, N), bool),
                np.empty((B, N, N), bool), np.empty((B, N, N), bool))

    def observe(self, k):
        obs, mask, g, close = self._buffers(k)
        merge_mdp.observe(k._F, k._I, k._xy, k.agent_vehicle, *self._obs_consts,
                          obs, mask, g, close)
        self._mask, self._g, self._close = mask, g, close
        return obs, obs.reshape(k.num_envs, -1), mask

    def rewards(self, k, collided):
        out = np.empty((k.num_envs, 4))
        merge_mdp.rewards(k._F, k._I, k._Z, k._xy, k._P, *self._rew_consts,
                          np.ascontiguousarray(collided, bool), out)
        return {"reward": out[:, 0], "speed": out[:, 1], "headway_penalty": out[:, 2]}, out[:, 3]

    def outputs(self, k, collided):
        """(obs, state, mask, reward terms, mean speed, agent graph, V2V graph) in one call."""
        obs, mask, g, close = self._buffers(k)
        out = np.empty((k.num_envs, 4))
        merge_mdp.outputs(k._F, k._I, k._Z, k._xy, k._P, k.agent_vehicle, *self._obs_consts,
                          *self._rew_consts, np.ascontiguousarray(collided, bool),
                          obs, mask, g, close, out)
        self._mask, self._g, self._close = mask, g, close
        terms = {"reward": out[:, 0], "speed": out[:, 1], "headway_penalty": out[:, 2]}
        return obs, obs.reshape(k.num_envs, -1), mask, terms, out[:, 3], g, close

    def graphs(self, k, mask):
        if mask is not self._mask:  # not the mask `observe` returned: the definition
            return mdp.agent_graph(mask), mdp.v2v_graph(k, mask)
        return self._g, self._close
