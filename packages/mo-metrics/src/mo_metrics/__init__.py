"""Multi-objective quality indicators for MORL, numpy only.

Every function takes objective vectors as rows of an array-like (never modified), treats
objectives as maximised unless told otherwise (``maximise=``), and raises ``ValueError`` naming
the offending argument on bad input.
"""

from mo_metrics.dominance import is_nondominated, pareto_front, pareto_rank
from mo_metrics.hypervolume import hypervolume, hypervolume_contributions
from mo_metrics.indicators import (
    cardinality,
    epsilon_additive,
    epsilon_multiplicative,
    expected_utility,
    igd,
    igd_plus,
    maximum_utility_loss,
    sparsity,
)
from mo_metrics.weights import random_weights, uniform_weights

__version__ = "0.1.0"

__all__ = [
    "__version__",
    "cardinality",
    "epsilon_additive",
    "epsilon_multiplicative",
    "expected_utility",
    "hypervolume",
    "hypervolume_contributions",
    "igd",
    "igd_plus",
    "is_nondominated",
    "maximum_utility_loss",
    "pareto_front",
    "pareto_rank",
    "random_weights",
    "sparsity",
    "uniform_weights",
]
