"""The algorithms ``pgmm`` trains: each one's name, config class, label and learner class.

The registry imports no learner (nor torch): the command line lists the algorithms and their
options from it, and a learner's module is imported when it is first asked for. A learner is
built as ``learner_class(name)(workbench, config)`` (:func:`pgmm.trainer.build`).
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import import_module

from pgmm.config import (
    MetaMORLConfig,
    MOEADConfig,
    NSGA2Config,
    PGMetaMORLConfig,
    PGMORLConfig,
    RAConfig,
)

__all__ = [
    "ALGORITHMS",
    "AlgorithmInfo",
    "algorithm",
    "algorithm_label",
    "algorithm_names",
    "config_class",
    "learner_class",
]


@dataclass(frozen=True)
class AlgorithmInfo:
    """One registered algorithm."""

    name: str
    """What ``--algo`` takes and run folders record."""
    label: str
    """How tables and figures name it (the paper's spelling)."""
    config_class: type
    """Its config dataclass (:mod:`pgmm.config`)."""
    learner: str
    """``"module:Class"`` of its learner under :mod:`pgmm.algorithms`."""

    def learner_class(self) -> type:
        """The learner class (imports its module, and so torch)."""
        module, cls = self.learner.split(":")
        return getattr(import_module(f"{__name__}.{module}"), cls)


# In the column order of the paper's Table I, with the two algorithms it does not compare last.
ALGORITHMS: dict[str, AlgorithmInfo] = {
    info.name: info
    for info in (
        AlgorithmInfo("ra", "RA", RAConfig, "ra:RadialAlgorithm"),
        AlgorithmInfo("moead", "MOEA/D", MOEADConfig, "moead:MOEAD"),
        AlgorithmInfo("meta-morl", "Meta-MORL", MetaMORLConfig, "meta_morl:MetaMORL"),
        AlgorithmInfo("pg-meta-morl", "PG-Meta-MORL", PGMetaMORLConfig, "pg_meta_morl:PGMetaMORL"),
        AlgorithmInfo("pgmorl", "PGMORL", PGMORLConfig, "pgmorl:PGMORL"),
        AlgorithmInfo("nsga2", "NSGA-II", NSGA2Config, "nsga2:NSGA2"),
    )
}


def algorithm_names() -> list[str]:
    """The registered names, sorted."""
    return sorted(ALGORITHMS)


def algorithm(name: str, *, argument: str = "algo") -> AlgorithmInfo:
    """The registered algorithm ``name``; a ``ValueError`` naming ``argument`` if there is none."""
    if name not in ALGORITHMS:
        raise ValueError(
            f"{argument}: unknown algorithm {name!r}; expected one of {algorithm_names()}"
        )
    return ALGORITHMS[name]


def config_class(name: str) -> type:
    """The config dataclass of algorithm ``name``."""
    return algorithm(name).config_class


def learner_class(name: str) -> type:
    """The learner class of algorithm ``name`` (imports its module)."""
    return algorithm(name).learner_class()


def algorithm_label(name: str) -> str:
    """How tables and figures name algorithm ``name`` (the name itself if it is unknown, as in
    a bench folder made by a version of pgmm that had it)."""
    return ALGORITHMS[name].label if name in ALGORITHMS else name
