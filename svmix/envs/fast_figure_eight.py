"""Fast path of the MDP for the native figure-eight kernel (see svmix.envs.mdp)."""

from __future__ import annotations

import numpy as np

from .mdp import _EPS32, _clip, agent_graph


class FigureEightFast:
    """Figure eight, paper observations: leaders and followers are fixed slots, every vehicle
    is always present, so the observation is one gather of precomputed feature rows."""

    def __init__(self, k):
        sc = k.scenario
        M, N, B = k.num_slots, k.num_agents, k.num_envs
        me = k.agent_vehicle[0]
        ahead, behind = k.leader[0, me], k.follower[0, me]
        veh = np.stack([ahead, me, behind], axis=1)  # (N, 3)
        self._obs_rows = (3 * veh[:, :, None] + np.arange(3)).reshape(-1)  # (9N,)
        # features in float32 (the division is done in float64 and rounded once, as in
        # the generic path's cast), so that the transposing gathers move half the bytes
        self._feat = np.empty((M, 3, B), np.float32)
        self._agents = me
        self._graph = np.broadcast_to(agent_graph(np.ones((1, N), bool)), (B, N, N))
        self._graph_nnb = ~np.eye(N, dtype=bool)[:, :, None]
        self._mask = np.ones((B, N), bool)
        self._M = M

    def observe(self, k):
        sc = k.scenario
        f = self._feat
        np.divide(k._v, sc.speed_limit_mps, out=f[:, 0])
        np.divide(k._xy.transpose(1, 0, 2), k.half_extent, out=f[:, 1:])
        flat = f.reshape(-1, k.num_envs)  # row 3 m + c: feature c of vehicle m
        B, N = k.num_envs, k.num_agents
        obs = np.empty((B, 9 * N), np.float32)
        obs[...] = flat[self._obs_rows].T
        _clip(obs)
        state = np.empty((B, 3 * self._M), np.float32)
        state[...] = flat.T
        _clip(state)
        return obs.reshape(B, N, 9), state, self._mask.copy()

    def rewards(self, k, collided):
        sc = k.scenario
        vd = sc.desired_speed_mps
        dv = vd - k._v
        cost = np.sqrt(np.einsum("mb,mb->b", dv, dv))
        max_cost = vd * np.sqrt(float(self._M))
        speed = np.maximum(max_cost - cost, 0.0) / (max_cost + _EPS32)
        if sc.penalty_coef > 0:
            xy = k._xy
            d = xy[:, k._lead_cols] - xy
            dist = np.sqrt(d[0] * d[0] + d[1] * d[1])
            penalty = sc.penalty_coef * np.maximum(sc.desired_gap_m - dist, 0.0).sum(axis=0)
        else:
            penalty = np.zeros_like(speed)
        reward = np.where(collided, 0.0, speed - penalty)
        mean_speed = k._v.sum(axis=0) / self._M
        return {"reward": reward, "speed": speed, "headway_penalty": penalty}, mean_speed

    def graphs(self, k, mask):
        pos = k._xy[:, self._agents]  # (2, N, B)
        d = pos[:, :, None] - pos[:, None]
        dist = np.sqrt(d[0] * d[0] + d[1] * d[1])  # (N, N, B)
        close = dist <= k.scenario.comm_range_m
        close &= self._graph_nnb
        return self._graph.copy(), close.transpose(2, 0, 1)
