"""The ring's compiled step: one loop over the environments, one over the vehicles.

Every vehicle's next speed comes from the state at the start of the step (SUMO's update:
speeds first, then positions): a human's from Flow's IDM plus its noise, an RL car's from its
command (or from IDM, without a command), both then bounded below by 0 and above by the
speed limit and the failsafe (SUMO's safe speed with the emergency deceleration).
"""

from __future__ import annotations

from numba import njit

from ...sim import formulas
from ...sim.formulas import idm_free, idm_inter, safe_speed
from ...sim.jit_cache import module_cache_depends_on


@njit(cache=True, error_model="numpy")
def step_envs(x, v, is_rl, cmd, has_cmd, noise, length, dt, v0, th, a_max, sq, delta, s0,
              vlen, v_max, b_e, x_out, v_out, collided):
    """x, v (B, M) in ring order (vehicle m follows m + 1); cmd (B, M) RL accelerations,
    used where has_cmd (B, M); noise (B, M) the humans' acceleration noise. Writes the next
    positions and speeds into x_out, v_out and the rear-end collisions into collided (B,)."""
    B, M = x.shape
    for b in range(B):
        for m in range(M):
            lead = (m + 1) % M
            gap = (x[b, lead] - x[b, m]) % length - vlen  # a lone car follows itself
            if is_rl[b, m] and has_cmd[b, m]:
                acc = cmd[b, m]
            else:
                acc = a_max * (idm_free(v[b, m], v0, delta)
                               - idm_inter(v[b, m], v[b, lead], gap, s0, th, sq))
                acc += noise[b, m]
            vn = v[b, m] + acc * dt
            if vn < 0.0:
                vn = 0.0
            if vn > v_max:
                vn = v_max
            vs = safe_speed(gap, v[b, lead], b_e, dt)
            if vn > vs:
                vn = vs
            v_out[b, m] = vn
        collided[b] = False
        for m in range(M):
            x_out[b, m] = x[b, m] + v_out[b, m] * dt
        for m in range(M):
            lead = (m + 1) % M
            if (x_out[b, lead] - x_out[b, m]) % length - vlen < -1e-9:
                collided[b] = True
        for m in range(M):
            x_out[b, m] = x_out[b, m] % length


module_cache_depends_on(globals(), formulas)
