"""Flow's figure eight: a closed loop that crosses itself once (figureeight0/1/2)."""

from .params import FigureEight
from .spec import FigureEightSpec

#: the family's pieces, handed out through svmix.scenarios.base.spec_of
FigureEight.spec = FigureEightSpec()

__all__ = ["FigureEight"]
