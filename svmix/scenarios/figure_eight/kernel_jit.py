"""The compiled figure-eight step: one loop over the environments, one over the vehicles.

NumPy spends 2–3 µs per array call however small the array, and a figure-eight step is a
few hundred such calls: at B = 1 that, not the arithmetic, was the whole cost. Compiled with
numba, the rules (formulas.py: IDM, the exact discrete failsafe; figure_eight_link_jit.py:
SUMO's junction model at the crossing) run as scalar code. The rules the step shares, and
the layout of the parameter array P, are in figure_eight_rules.py.
No fastmath: every operation is the IEEE operation the per-vehicle reference
(tests/reference_sim.py) performs, so trajectories agree with it to rounding.

Environments are independent: `step_envs` steps a range of them, so that large batches can
be split over threads (threads.py) with the results of one serial call.

numba caches a compiled function by its own file only; the end of this module adds the
files compiled into it (module_cache_depends_on), so that editing them recompiles the step.
"""

from __future__ import annotations

from numba import njit

from . import link_jit as figure_eight_link_jit, rules as figure_eight_rules
from ...sim import formulas
from .link_jit import _env_substep_link
from .rules import _env_geometry
from ...sim.jit_cache import module_cache_depends_on


@njit(cache=True)
def _env_step(b, x, v, tin, cmd, use_cmd, noise, use_noise, nsub, P, lead, rl_cols, protect,
              lane_j, lane_n, acc, lim, gap, xy, rear, conflict):
    """One MDP step (nsub simulation steps) of env b; collisions of any substep count."""
    rr = False
    cc = False
    for s in range(nsub):
        _env_substep_link(b, x, v, tin, cmd, use_cmd, noise[s if use_noise else 0],
                          use_noise, P, lead, rl_cols, protect, lane_j, lane_n, acc, lim)
        r, c = _env_geometry(b, x, lead, gap, xy, P)
        rr |= r
        cc |= c
    rear[b] = rr
    conflict[b] = cc


@njit(cache=True, nogil=True)
def step_envs(lo, hi, x, v, tin, cmd, use_cmd, noise, use_noise, nsub, P, lead, rl_cols,
              protect, lane_j, lane_n, acc, lim, gap, xy, rear, conflict):
    """Step envs lo..hi-1. Arrays (B, M) unless noted: x, v, tin are updated in place;
    cmd (B, N); noise (nsub, B, M) standard normals; protect (M,) bool; gap and xy (B, M, 2)
    and rear, conflict (B,) are outputs; the rest are scratch. Without the GIL: see
    threads.py."""
    for b in range(lo, hi):
        _env_step(b, x, v, tin, cmd, use_cmd, noise, use_noise, nsub, P, lead, rl_cols,
                  protect, lane_j, lane_n, acc, lim, gap, xy, rear, conflict)


@njit(cache=True)
def geometry(x, lead, gap, xy, rear, conflict, P):
    """Gaps, positions and collision flags of every env from x (after writing x outside)."""
    for b in range(x.shape[0]):
        rear[b], conflict[b] = _env_geometry(b, x, lead, gap, xy, P)


module_cache_depends_on(globals(), formulas, figure_eight_rules, figure_eight_link_jit)
