"""The merge kernel's scenario constants: one float64 vector, indexed by the names below, so
that one compiled kernel serves every merge scenario."""

from __future__ import annotations

import numpy as np

(DT, BE, LV, ZS, MX, END, RAMP0, VMAX, AMIN, AMAX, NOISE,
 IA, IB, IV0, IT, IS0, IDELTA, ISQ, COS, SIN, SUBSTEPS, LBFAC, GAP_ACC,
 RJV, RJL, MJ) = range(26)
NPARAM = 26
# inflow streams, (S, 4) float64: period, on ramp, is RL, depart speed
S_PERIOD, S_RAMP, S_RL, S_DEP = 0, 1, 2, 3


def params(sc, road, zone_start: float) -> np.ndarray:
    """The constants of scenario `sc` on `road`, the merge zone starting at `zone_start`."""
    p = sc.human
    out = np.zeros(NPARAM)
    out[[DT, BE, LV, ZS, MX, END, RAMP0, VMAX, AMIN, AMAX]] = (
        sc.sim_dt_s, sc.emergency_decel_mps2, sc.vehicle_length_m, zone_start, road.merge_x,
        road.length, road.ramp_start, sc.speed_limit_mps, sc.rl_accel_min_mps2,
        sc.rl_accel_max_mps2)
    out[NOISE] = np.sqrt(sc.sim_dt_s) * sc.human_noise_std  # as the NumPy kernel groups it
    out[[IA, IB, IV0, IT, IS0, IDELTA]] = (p.accel_mps2, p.decel_mps2, p.v0_mps,
                                           p.time_headway_s, p.min_gap_m, p.delta)
    out[ISQ] = 2.0 * np.sqrt(p.accel_mps2 * p.decel_mps2)
    out[[COS, SIN, SUBSTEPS]] = road.cos, road.sin, sc.sim_substeps
    # 1 / (2 b_e), rounded down a little: only used in a conservative bound (failsafe_slack)
    out[LBFAC] = (1.0 - 1e-12) / (2.0 * sc.emergency_decel_mps2)
    out[GAP_ACC] = sc.main_yield_gap_s
    # Flow's junction: the ramp's internal lane (its length and speed limit) and the main
    # road's stretch from its yield line to the merge point
    out[RJV], out[RJL] = sc.ramp_junction_speed_mps, sc.ramp_junction_m
    out[MJ] = road.junction_m
    return out
