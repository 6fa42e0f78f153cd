"""Which compiled fast path of the MDP a kernel gets (see svmix.envs.mdp).

The functions in mdp.py are the definition. The classes in fast_figure_eight.py and
fast_merge.py (handed out by each scenario family's spec) compute the same outputs (the observation, state and graphs bit for bit; the
speed term of the reward up to the summation order of its sum of squares, i.e. to ~1e-16)
directly from a kernel's internal arrays, so that a VecEnv step costs a few calls instead of
a few hundred. They take what they need from mdp.py, which imports neither of them; this
module asks the family for one.
"""

from __future__ import annotations

from ..scenarios.base import spec_of


def fast_path(k):
    """An object with observe / rewards / graphs / outputs for this kernel, or None (use
    the generic functions of mdp.py): the scenario family's (ScenarioSpec.fast_path)."""
    return spec_of(k.scenario).fast_path(k)
