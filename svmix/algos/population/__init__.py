"""Population training: many independent learners of one shape, batched in one process.

See :class:`.learner.PopulationLearner` (the batched learner), :mod:`.rollout` (lock-step
rounds and evaluation) and :func:`svmix.experiments.population.train_population` (the
protocol, one ordinary run folder per member)."""

from .learner import PER_MEMBER_FIELDS, PopulationLearner, shape_key
from .rollout import population_evaluate, population_round

__all__ = ["PER_MEMBER_FIELDS", "PopulationLearner", "shape_key", "population_round",
           "population_evaluate"]
