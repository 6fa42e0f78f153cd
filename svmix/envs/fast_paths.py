"""Which compiled fast path of the MDP a kernel gets (see svmix.envs.mdp).

The functions in mdp.py are the definition. The classes in fast_figure_eight.py and
fast_merge.py compute the same outputs (the observation, state and graphs bit for bit; the
speed term of the reward up to the summation order of its sum of squares, i.e. to ~1e-16)
directly from a kernel's internal arrays, so that a VecEnv step costs a few calls instead of
a few hundred. They take what they need from mdp.py, which imports neither of them; this
module picks one.
"""

from __future__ import annotations


def fast_path(k):
    """An object with observe / rewards / graphs / outputs for this kernel, or None (use
    the generic functions of mdp.py)."""
    from ..sim.figure_eight import FigureEightKernel
    from ..sim.merge import MergeKernel
    sc = k.scenario
    if type(k) is FigureEightKernel and sc.obs_mode in ("paper", "crossing") and \
            k.num_slots > 1:
        from .fast_figure_eight import FigureEightCrossingFast, FigureEightFast
        return FigureEightFast(k) if sc.obs_mode == "paper" else FigureEightCrossingFast(k)
    if type(k) is MergeKernel and sc.obs_mode == "paper":
        from .fast_merge import MergeFast
        return MergeFast(k)
    return None
