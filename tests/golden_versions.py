"""Records each registered benchmark version's golden trajectory, for test_versions.py.

A version is frozen: the same seeds and actions must give the same outputs, bit for bit, for
as long as the version is registered. Each run drives one version with random actions
(Gaussian, wider than the action bounds, so that commands get clipped and vehicles collide),
auto-resets, partial and seeded resets and an env without auto-reset, exactly as
tests/env_step_reference.py does, and keeps the same compact fingerprint.

Regenerate one version (only when that version is new: a registered version never changes):
    python tests/golden_versions.py tests/fixtures/golden_versions.npz merge1-v2
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from env_step_reference import record_run  # noqa: E402

#: version ID -> number of envs of its golden run
GOLDEN = {
    "figureeight0-v1": 3,
    "figureeight1-v1": 3,
    "figureeight2-v1": 3,
    "figureeight0-v2": 3,
    "figureeight1-v2": 3,
    "figureeight2-v2": 3,
    "merge1-v1": 3,
    "merge0-v2": 3,
    "merge1-v2": 3,
    "merge2-v2": 3,
    "merge0-queue-v1": 3,
    "merge1-queue-v1": 3,
    "merge2-queue-v1": 3,
    "ring0-v1": 3,
}
STEPS = 300


def record(version: str, fused: bool = True) -> dict[str, np.ndarray]:
    return record_run(version, GOLDEN[version], {}, steps=STEPS, fused=fused)


if __name__ == "__main__":
    out = Path(sys.argv[1])
    arrays = dict(np.load(out)) if out.exists() else {}
    for version in sys.argv[2:] or GOLDEN:
        arrays = {k: v for k, v in arrays.items() if not k.startswith(version + "/")}
        arrays.update({f"{version}/{k}": v for k, v in record(version).items()})
    np.savez_compressed(out, **arrays)
