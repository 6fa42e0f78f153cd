"""Flow's ring: one lane round a circle, human drivers whose stop-and-go wave one RL car may
damp (Wu et al.'s WaveAttenuationPOEnv; Sugiyama et al. 2008)."""

from .params import Ring
from .spec import RingSpec

#: the family's pieces, handed out through svmix.scenarios.base.spec_of
Ring.spec = RingSpec()

__all__ = ["Ring"]
