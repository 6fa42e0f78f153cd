"""The benchmark families, one package each, behind one interface (ScenarioSpec).

Flow's `figureeight0/1/2` and `merge0/1/2` benchmarks, rebuilt because Flow no longer
installs; every number comes from Flow's code (its last commit) and SUMO 1.28. A scenario
object is the only thing the simulator, the MDP layer and the SUMO backend need to agree on;
svmix.registry freezes the benchmark versions built from these classes. Adding a family:
docs/adding-a-scenario.md.
"""

from __future__ import annotations

from .base import (FLOW_IDM, FLOW_JUNCTION_IDM, SUMO_IDM, IDMParams, Scenario, ScenarioSpec,
                   spec_of)
from .figure_eight import FigureEight
from .merge import MERGE_JUNCTION, Merge
from .ring import Ring

__all__ = ["FLOW_IDM", "FLOW_JUNCTION_IDM", "SUMO_IDM", "IDMParams", "Scenario", "ScenarioSpec",
           "spec_of", "FigureEight", "Merge", "MERGE_JUNCTION", "Ring"]
