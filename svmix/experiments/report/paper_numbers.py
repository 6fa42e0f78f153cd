"""The paper's published numbers, printed beside ours in the report.

Table rows are (mean, std) of test utility after 30, 60, ..., 210 training episodes.
"""

from __future__ import annotations

PAPER_EPISODES = (30, 60, 90, 120, 150, 180, 210)

PAPER_TABLES: dict[str, dict[str, list[tuple[float, float]]]] = {
    "figureeight": {
        "FIRL": [(0.136, 0.060), (0.156, 0.049), (0.173, 0.033), (0.183, 0.026),
                 (0.187, 0.023), (0.187, 0.023), (0.185, 0.010)],
        "QMIX": [(0.134, 0.065), (0.174, 0.043), (0.192, 0.025), (0.206, 0.027),
                 (0.218, 0.025), (0.205, 0.029), (0.217, 0.038)],
        "MGAN": [(0.157, 0.020), (0.180, 0.023), (0.193, 0.009), (0.206, 0.020),
                 (0.210, 0.017), (0.205, 0.024), (0.217, 0.027)],
        "SVMIX": [(0.171, 0.016), (0.186, 0.009), (0.195, 0.020), (0.183, 0.019),
                  (0.207, 0.015), (0.218, 0.018), (0.216, 0.016)],
    },
    "merge": {
        "FIRL": [(0.308, 0.031), (0.375, 0.050), (0.508, 0.054), (0.473, 0.037),
                 (0.512, 0.050), (0.562, 0.050), (0.531, 0.044)],
        "QMIX": [(0.325, 0.047), (0.458, 0.096), (0.410, 0.090), (0.450, 0.100),
                 (0.471, 0.056), (0.526, 0.091), (0.437, 0.146)],
        "MGAN": [(0.382, 0.112), (0.466, 0.071), (0.473, 0.052), (0.446, 0.046),
                 (0.447, 0.009), (0.497, 0.089), (0.461, 0.097)],
        "SVMIX": [(0.320, 0.099), (0.474, 0.098), (0.454, 0.068), (0.505, 0.051),
                  (0.465, 0.072), (0.549, 0.063), (0.540, 0.037)],
    },
}

# Communication overhead per update: FIRL N*N_para/tau, value decomposition
# N*N_epoch*N_batch; SVMIX's saving is quoted relative to FIRL.
PAPER_OVERHEAD = {"FIRL": 8157.1, "value decomposition": 7168.0, "saving_vs_firl_pct": -12.13}

# Seeds per scenario in the paper's protocol.
PAPER_SEEDS = {"figureeight": 10, "merge": 5}


def paper_family(scenario: str) -> str | None:
    """'figureeight1' -> 'figureeight'; the paper's tables are for its Figure Eight / Merge."""
    for fam in PAPER_TABLES:
        if scenario.lower().startswith(fam):
            return fam
    return None
