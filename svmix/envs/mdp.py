"""The paper's MDP on top of a kernel: observations, global state, reward terms, graphs.

Pure functions of the kernel's arrays; shapes use B envs, M vehicle slots, N agent slots.
"""

from __future__ import annotations

import numpy as np

from ..scenarios.base import Scenario, spec_of

_EPS32 = float(np.finfo(np.float32).eps)  # C1 in eq. (2)


def obs_dim(sc: Scenario) -> int:
    return {"paper": 9, "crossing": 12}.get(sc.obs_mode, 5)


def state_dim(sc: Scenario) -> int:
    """S, the length of the global state (the family's: ScenarioSpec.state_dim)."""
    return spec_of(sc).state_dim(sc)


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
    own speed, leader speed difference, leader gap, follower speed difference, follower gap.
    Crossing mode (figure eight): the paper's, then (v, x, y) of the agent's crossing foe
    (:func:`crossing_foe`)."""
    sc = k.scenario
    me = k.agent_vehicle
    present = me >= 0
    ahead = np.where(present, _gather(k.leader, me).astype(np.int64), -1)
    behind = np.where(present, _gather(k.follower, me).astype(np.int64), -1)
    ahead = np.where(present & (_gather(k.leader, me) >= 0), ahead, -1)
    behind = np.where(present & (_gather(k.follower, me) >= 0), behind, -1)
    if sc.obs_mode in ("paper", "crossing"):
        feats = vehicle_features(k) if feats is None else feats
        parts = [_gather(feats, ahead), _gather(feats, me), _gather(feats, behind)]
        if sc.obs_mode == "crossing":
            parts.append(_gather(feats, crossing_foe(k)))
        obs = np.concatenate(parts, axis=-1)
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


def crossing_foe(k) -> np.ndarray:
    """(B, N) slot of each agent's foe at the crossing it reaches next, -1 for an empty agent
    slot (figure eight).

    The loop crosses itself once, from two approaches. A vehicle's distance to an approach
    is what its front still travels until its rear clears that approach's conflict zone. The
    agent's next approach is the nearer of the two; its foe is the vehicle whose distance to
    the other approach is closest to the agent's own distance to its approach (itself
    excluded): at like speeds, the one that reaches the crossing with it, which it must let
    through or beat. Neither the ahead nor the behind slot of the paper's observation can
    hold that vehicle, which comes from the other loop of the eight."""
    zone, major_start, minor_start = k.road.crossing_zone(k.scenario)
    length = k.road.length
    to_major = np.mod(major_start + zone - k.x, length)  # (B, M)
    to_minor = np.mod(minor_start + zone - k.x, length)
    me = k.agent_vehicle
    present = me >= 0
    mine_major, mine_minor = _gather(to_major, me), _gather(to_minor, me)
    next_major = mine_major <= mine_minor  # (B, N)
    mine = np.where(next_major, mine_major, mine_minor)
    other = np.abs(np.where(next_major[..., None], to_minor[:, None, :], to_major[:, None, :])
                   - mine[..., None])
    slots = np.arange(k.num_slots)
    excluded = (slots[None, None, :] == me[..., None]) | ~k.alive[:, None, :]
    other = np.where(excluded, np.inf, other)
    foe = np.argmin(other, axis=-1)
    ok = present & np.isfinite(np.min(other, axis=-1))
    return np.where(ok, foe, -1)


def global_state(k, obs: np.ndarray, feats: np.ndarray | None = None) -> np.ndarray:
    """(B, S) float32, the family's (ScenarioSpec.global_state). Figure Eight: (v, x, y) of
    all M vehicles (:func:`vehicles_state`). Merge: the N observations concatenated (zeros
    for empty slots), as in the paper."""
    return spec_of(k.scenario).global_state(k, obs, feats)


def vehicles_state(k, feats: np.ndarray | None = None) -> np.ndarray:
    """(B, 3 M) float32: (v, x, y) of every vehicle slot, normalised and clipped to [-1, 1]."""
    feats = vehicle_features(k) if feats is None else feats
    return np.clip(feats.reshape(k.num_envs, -1), -1.0, 1.0).astype(np.float32)


def reward_terms(k, collided: np.ndarray,
                 waiting: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The reward as named terms, each (B,): `speed` (Flow's desired-velocity term, clipped at
    0), `headway_penalty` (>= 0) and `reward`, 0 on a collision. reward="flow": Flow's
    reward, speed - penalty floored at 0, the penalty over the controlled RL vehicles' time
    headways; reward="distance": the paper's speed - alpha * D (see Scenario.reward).
    With reward_counts_waiting (merge), the speed term also counts the ``waiting`` (B,)
    vehicles due to enter but not yet in the network as vehicles at speed 0."""
    sc = k.scenario
    vd = sc.desired_speed_mps
    n = k.alive.sum(axis=1)
    cost = np.sqrt(np.sum(np.where(k.alive, (vd - k.v) ** 2, 0.0), axis=1))
    if getattr(sc, "reward_counts_waiting", False):
        if waiting is None:
            raise ValueError(f"{sc.name}: reward_counts_waiting needs the waiting counts")
        w = np.asarray(waiting, dtype=np.int64)
        n = n + w
        cost = np.sqrt(np.sum(np.where(k.alive, (vd - k.v) ** 2, 0.0), axis=1) + w * vd * vd)
    max_cost = vd * np.sqrt(n)
    speed = np.where(n > 0, np.maximum(max_cost - cost, 0.0) / (max_cost + _EPS32), 0.0)
    if sc.penalty_coef > 0 and sc.reward == "flow":
        penalty = sc.penalty_coef * time_headway_shortfall(k)
        reward = np.where(collided, 0.0, np.maximum(speed - penalty, 0.0))
        return {"reward": reward, "speed": speed, "headway_penalty": penalty}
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


def time_headway_shortfall(k) -> np.ndarray:
    """(B,) >= 0: Flow's merge cost, -sum over the controlled RL vehicles with a leader and
    v > 0 of min((h / v - t_min) / t_min, 0), h the bumper-to-bumper gap; each term is at
    most 1 (a zero headway)."""
    t_min = k.scenario.headway_time_s
    me = k.agent_vehicle
    present = me >= 0
    v = _gather(k.v, me)
    has_leader = present & (_gather(k.leader.astype(np.float64), me) >= 0)
    counted = has_leader & (v > 0)
    gap = np.where(counted, _gather(np.where(np.isfinite(k.gap), k.gap, 0.0), me), 0.0)
    t = np.maximum(gap / np.where(counted, v, 1.0), 0.0)
    short = np.where(counted, np.minimum((t - t_min) / t_min, 0.0), 0.0)
    return -short.sum(axis=1)


def agent_graph(mask: np.ndarray) -> np.ndarray:
    """(B, N, N) bool: G+, the complete graph over present agents (no self loops)."""
    n = mask.shape[-1]
    return mask[:, :, None] & mask[:, None, :] & ~np.eye(n, dtype=bool)


def v2v_graph(k, mask: np.ndarray) -> np.ndarray:
    """(B, N, N) bool: G_t, present agents within the communication range of each other."""
    pos = _gather(k.xy, k.agent_vehicle)
    d = np.linalg.norm(pos[:, :, None, :] - pos[:, None, :, :], axis=-1)
    return agent_graph(mask) & (d <= k.scenario.comm_range_m)
