"""Fast path of the MDP for the native merge kernel (see svmix.envs.mdp)."""

from __future__ import annotations

import numpy as np

from .mdp import _EPS32, _clip


class MergeFast:
    """Merge, paper observations: gathers from the kernel's vehicle-major arrays, whose
    sentinel row M (x = inf, v = 0, xy = 0) stands for a missing neighbour or an empty agent
    slot, so zero padding comes for free; sums run over the K rows in use only."""

    def __init__(self, k):
        B, N = k.num_envs, k.num_agents
        self._cols = np.arange(B)
        self._graph_off = ~np.eye(N, dtype=bool)

    def observe(self, k):
        sc = k.scenario
        M, B, N = k.num_slots, k.num_envs, k.num_agents
        me = k.agent_vehicle
        mask = me >= 0
        # (slot, env) flat indices, agent-major (N, B): long inner loops for NumPy
        mi = np.where(mask.T, me.T, M) * B + self._cols
        veh = np.empty((3, N, B), np.intp)
        veh[0] = k._lead.take(mi)  # the sentinel's leader / follower is itself
        veh[1] = mi // B
        veh[2] = k._fol.take(mi)
        fi = veh * B + self._cols  # (3, N, B)
        obs = np.empty((B, N, 3, 3))
        np.divide(k._v.take(fi), sc.speed_limit_mps, out=obs[..., 0].transpose(2, 1, 0))
        xy = k._xy.reshape(2, -1)
        for c in (0, 1):
            np.divide(xy[c].take(fi), k.half_extent, out=obs[..., c + 1].transpose(2, 1, 0))
        out = _clip(obs.reshape(B, N, 9).astype(np.float32))
        self._me = fi[1]
        return out, out.reshape(B, -1), mask

    def rewards(self, k, collided):
        sc = k.scenario
        B = k.num_envs
        j = k._j  # the vehicles present, flat (slot, env) indices
        env = j % B
        _, v, _, _, _, lead, lead_slot = k._cj
        vd = sc.desired_speed_mps
        n = np.bincount(env, minlength=B)
        dv = vd - v
        cost = np.sqrt(np.bincount(env, dv * dv, minlength=B))
        max_cost = vd * np.sqrt(n)
        with np.errstate(invalid="ignore", divide="ignore"):
            speed = np.where(n > 0, np.maximum(max_cost - cost, 0.0) / (max_cost + _EPS32), 0.0)
        if sc.penalty_coef > 0:
            xy = k._xy.reshape(2, -1)
            dx = xy[0].take(lead) - xy[0].take(j)
            dy = xy[1].take(lead) - xy[1].take(j)
            has = lead_slot < k.num_slots
            close = np.maximum(sc.desired_gap_m - np.sqrt(dx * dx + dy * dy), 0.0) * has
            penalty = sc.penalty_coef * np.bincount(env, close, minlength=B)
        else:
            penalty = np.zeros_like(speed)
        reward = np.where(collided, 0.0, speed - penalty)
        mean_speed = np.where(n > 0, np.bincount(env, v, minlength=B) / np.maximum(n, 1), 0.0)
        return {"reward": reward, "speed": speed, "headway_penalty": penalty}, mean_speed

    def graphs(self, k, mask):
        mt = mask.T
        g = mt[:, None] & mt[None] & self._graph_off[:, :, None]  # (N, N, B)
        xy = k._xy.reshape(2, -1)
        px, py = xy[0].take(self._me), xy[1].take(self._me)  # (N, B), zeros for empty slots
        dx = px[:, None] - px[None]
        dy = py[:, None] - py[None]
        dx *= dx
        dy *= dy
        dx += dy
        # squared distance against the squared range: the same test as ||d|| <= range
        # except within an ulp of the boundary
        close = dx <= k.scenario.comm_range_m ** 2
        close &= g
        # (B, N, N) views of the agent-major arrays: the values and shapes of the generic
        # functions, without two strided copies
        return g.transpose(2, 0, 1), close.transpose(2, 0, 1)
