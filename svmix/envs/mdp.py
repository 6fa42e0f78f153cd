"""The paper's MDP on top of a kernel: observations, global state, reward terms, graphs.

Pure functions of the kernel's arrays; shapes use B envs, M vehicle slots, N agent slots.
"""

from __future__ import annotations

import numpy as np

from ..scenarios import FigureEight, Scenario

_EPS32 = float(np.finfo(np.float32).eps)  # C1 in eq. (2)


def obs_dim(sc: Scenario) -> int:
    return 9 if sc.obs_mode == "paper" else 5


def state_dim(sc: Scenario) -> int:
    if isinstance(sc, FigureEight):
        return 3 * sc.num_vehicles
    return sc.num_agents * obs_dim(sc)


def _gather(arr: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """arr (B, M[, k]) at slot indices idx (B, K) -> (B, K[, k]); -1 gives zeros."""
    safe = np.maximum(idx, 0)
    out = np.take_along_axis(arr, safe if arr.ndim == 2 else safe[..., None], axis=1)
    mask = idx >= 0
    return np.where(mask if arr.ndim == 2 else mask[..., None], out, 0.0)


def vehicle_features(k) -> np.ndarray:
    """(B, M, 3): normalised (v, x, y) of every slot; zeros for empty slots."""
    sc = k.scenario
    f = np.concatenate([(k.v / sc.speed_limit_mps)[..., None], k.xy / k.half_extent], axis=-1)
    return np.where(k.alive[..., None], f, 0.0)


def observations(k, feats: np.ndarray | None = None) -> np.ndarray:
    """(B, N, d) float32. Paper mode: (v, x, y) of the vehicle ahead, the agent's own, and the
    vehicle behind, normalised (speeds by the speed limit, positions by the network's half
    extent) and zero-padded for missing neighbours or empty agent slots. Relative mode (Flow):
    own speed, leader speed difference, leader gap, follower speed difference, follower gap."""
    sc = k.scenario
    me = k.agent_vehicle
    present = me >= 0
    ahead = np.where(present, _gather(k.leader, me).astype(np.int64), -1)
    behind = np.where(present, _gather(k.follower, me).astype(np.int64), -1)
    ahead = np.where(present & (_gather(k.leader, me) >= 0), ahead, -1)
    behind = np.where(present & (_gather(k.follower, me) >= 0), behind, -1)
    if sc.obs_mode == "paper":
        feats = vehicle_features(k) if feats is None else feats
        obs = np.concatenate([_gather(feats, ahead), _gather(feats, me), _gather(feats, behind)],
                             axis=-1)
    else:
        vmax = sc.speed_limit_mps
        length = getattr(k.road, "length", 1.0)
        v_me = _gather(k.v, me)
        v_a, v_b = _gather(k.v, ahead), _gather(k.v, behind)
        gap_a = np.where(ahead >= 0, _gather(k.gap, me), 0.0)
        gap_b = np.where(behind >= 0, _gather(k.gap, behind), 0.0)
        obs = np.stack([v_me / vmax, np.where(ahead >= 0, (v_a - v_me) / vmax, 0.0),
                        gap_a / length, np.where(behind >= 0, (v_me - v_b) / vmax, 0.0),
                        gap_b / length], axis=-1)
        obs = np.where(present[..., None], obs, 0.0)
    return np.clip(obs, -1.0, 1.0).astype(np.float32)


def global_state(k, obs: np.ndarray, feats: np.ndarray | None = None) -> np.ndarray:
    """(B, S) float32. Figure Eight: (v, x, y) of all M vehicles. Merge: the N observations
    concatenated (zeros for empty slots), as in the paper."""
    if isinstance(k.scenario, FigureEight):
        feats = vehicle_features(k) if feats is None else feats
        return np.clip(feats.reshape(k.num_envs, -1), -1.0, 1.0).astype(np.float32)
    return obs.reshape(k.num_envs, -1)


def reward_terms(k, collided: np.ndarray) -> dict[str, np.ndarray]:
    """Eq. (2) as named terms, each (B,): `speed` (Flow's desired-velocity term, clipped at
    0), `headway_penalty` (alpha * D), and their difference `reward`, 0 on a collision."""
    sc = k.scenario
    vd = sc.desired_speed_mps
    n = k.alive.sum(axis=1)
    cost = np.sqrt(np.sum(np.where(k.alive, (vd - k.v) ** 2, 0.0), axis=1))
    max_cost = vd * np.sqrt(n)
    speed = np.where(n > 0, np.maximum(max_cost - cost, 0.0) / (max_cost + _EPS32), 0.0)
    if sc.penalty_coef > 0:
        lead_xy = _gather(k.xy, k.leader)
        dist = np.linalg.norm(lead_xy - k.xy, axis=-1)
        close = np.where(k.alive & (k.leader >= 0),
                         np.maximum(sc.desired_gap_m - dist, 0.0), 0.0)
        penalty = sc.penalty_coef * close.sum(axis=1)
    else:
        penalty = np.zeros_like(speed)
    reward = np.where(collided, 0.0, speed - penalty)
    return {"reward": reward, "speed": speed, "headway_penalty": penalty}


def agent_graph(mask: np.ndarray) -> np.ndarray:
    """(B, N, N) bool: G+, the complete graph over present agents (no self loops)."""
    n = mask.shape[-1]
    return mask[:, :, None] & mask[:, None, :] & ~np.eye(n, dtype=bool)


def v2v_graph(k, mask: np.ndarray) -> np.ndarray:
    """(B, N, N) bool: G_t, present agents within the communication range of each other."""
    pos = _gather(k.xy, k.agent_vehicle)
    d = np.linalg.norm(pos[:, :, None, :] - pos[:, None, :, :], axis=-1)
    return agent_graph(mask) & (d <= k.scenario.comm_range_m)


# -- fast paths ---------------------------------------------------------------------------------
# The functions above are the definition; the classes below compute the same outputs (the
# observation, state and graphs bit for bit; the speed term of the reward up to the summation
# order of its sum of squares, i.e. to ~1e-16) directly from a kernel's internal
# vehicle-major arrays, with indices precomputed, so that a VecEnv step costs a few dozen NumPy
# calls instead of a few hundred. VecEnv uses one when `fast_path(kernel)` offers it.


def _clip(a: np.ndarray) -> np.ndarray:
    """np.clip(a, -1, 1, out=a) with two ufunc calls (np.clip's dispatch costs more than
    the work on small arrays)."""
    np.maximum(a, -1.0, out=a)
    return np.minimum(a, 1.0, out=a)


class _FigureEightFast:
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


class _MergeFast:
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


def fast_path(k):
    """An object with observe / rewards / graphs for this kernel, or None (use the generic
    functions)."""
    from ..sim.figure_eight import FigureEightKernel
    sc = k.scenario
    from ..sim.merge import MergeKernel
    if type(k) is FigureEightKernel and sc.obs_mode == "paper" and k.num_slots > 1:
        return _FigureEightFast(k)
    if type(k) is MergeKernel and sc.obs_mode == "paper":
        return _MergeFast(k)
    return None
