"""Issue 10's parity targets, and whether a native-against-SUMO comparison meets them.

The targets: native within 5 % of Flow-faithful SUMO on speeds and U (held here to every
relative figure, the flows and the wave measure included), within 0.05 on the crossing
alternation. With ten seeds a figure's seed-to-seed spread is often wider than the target
(the random policy's crossing speeds vary by ±30 % between episodes), so a point estimate
outside the target says little on its own: each comparison carries a 95 % bootstrap CI of
the ratio (or the difference), and a missed target is marked "within noise" when that CI
still contains equality.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from .stats import two_sample_bootstrap_ci

#: relative tolerance on the ratio native / SUMO
RELATIVE_TOLERANCE = 0.05
#: absolute tolerance on the alternation difference
ALTERNATION_TOLERANCE = 0.05
#: figures compared by their difference, with an absolute tolerance
ABSOLUTE = {"alternation": ALTERNATION_TOLERANCE}
#: figures without a target (rates of rare events: compared by their difference)
UNTARGETED = ("collided",)

MET, MISSED, MISSED_NOISE, NO_TARGET = "met", "missed", "missed, within noise", "-"


def _finite(rows: Sequence[dict[str, Any]], key: str) -> np.ndarray:
    vals = [r.get(key) for r in rows]
    a = np.asarray([float(v) for v in vals if v is not None], dtype=float)
    return a[np.isfinite(a)]


def compare_figure(key: str, native: Sequence[dict[str, Any]], other: Sequence[dict[str, Any]],
                   seed: int = 0) -> dict[str, Any]:
    """Native against another backend on one figure, from per-episode rows: the ratio of
    means (or, for the alternation, the collision rate and a U whose episodes on the other
    backend differ in sign, the difference), its 95 % stratified
    bootstrap CI (episodes redrawn per backend), the target and the verdict."""
    a, b = _finite(native, key), _finite(other, key)
    out: dict[str, Any] = {"kind": None, "point": None, "ci": None, "tolerance": None,
                           "verdict": NO_TARGET}
    if a.size == 0 or b.size == 0:
        return out
    mb = float(b.mean())
    # a U whose SUMO episodes differ in sign crosses 0: a ratio would mean nothing there
    crosses_zero = key.startswith("utility") and not (np.all(b > 0) or np.all(b < 0))
    if key in ABSOLUTE or key in UNTARGETED or crosses_zero:
        kind, equal = "difference", 0.0
        point, lo, hi = two_sample_bootstrap_ci(a, b, lambda x, y: float(x.mean() - y.mean()),
                                                seed=seed)
        tol = ABSOLUTE.get(key)
    elif mb == 0.0:
        return out
    else:
        kind, equal = "ratio", 1.0
        point, lo, hi = two_sample_bootstrap_ci(
            a, b, lambda x, y: float(x.mean() / y.mean()) if y.mean() else float("nan"),
            seed=seed)
        tol = RELATIVE_TOLERANCE
    out.update(kind=kind, point=point, ci=[lo, hi], tolerance=tol)
    if key in UNTARGETED or tol is None:
        return out
    if abs(point - equal) <= tol:
        out["verdict"] = MET
    else:
        out["verdict"] = MISSED_NOISE if lo <= equal <= hi else MISSED
    return out


def compare_backends(native: dict[str, list[dict[str, Any]]],
                     other: dict[str, list[dict[str, Any]]], keys: Sequence[str]
                     ) -> dict[str, dict[str, dict[str, Any]]]:
    """compare_figure for every policy present in both and every key: {policy: {key: ...}}."""
    return {pol: {key: compare_figure(key, native[pol], other[pol]) for key in keys}
            for pol in native if pol in other}
