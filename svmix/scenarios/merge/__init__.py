"""Flow's on-ramp merge: an open road fed by inflows, with a ramp (merge0/1/2)."""

from .params import MERGE_JUNCTION, Merge
from .spec import MergeSpec

#: the family's pieces, handed out through svmix.scenarios.base.spec_of
Merge.spec = MergeSpec()

__all__ = ["MERGE_JUNCTION", "Merge"]
