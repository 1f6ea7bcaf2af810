"""The algorithms ``pgmm`` trains: each one's name, config class, label and learner class.

The registry imports no learner (nor torch): the command line lists the algorithms and their
options from it, and a learner's module is imported when it is first asked for. A learner is
built as ``learner_class(name)(workbench, config)`` (:func:`pgmm.trainer.build`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from importlib import import_module
from typing import TYPE_CHECKING, Any, Protocol

from pgmm.config import (
    AlgorithmConfig,
    MetaMORLConfig,
    MOEADConfig,
    NSGA2Config,
    PGMetaMORLConfig,
    PGMORLConfig,
    RAConfig,
)

if TYPE_CHECKING:
    from pgmm.archive import ParetoArchive
    from pgmm.workbench import Workbench


class Algorithm(Protocol):
    """What :func:`pgmm.trainer.train` drives: a learner of this package."""

    archive: ParetoArchive
    iteration: int

    def iteration_cost(self) -> int: ...
    def iterate(self) -> None: ...
    def state_dict(self) -> dict[str, Any]: ...
    def load_state_dict(self, state: dict[str, Any]) -> None: ...
    def meta_policy_state(self) -> dict[str, Any] | None: ...


# A learner class, called with a workbench and a config of its algorithm's config class.
Learner = Callable[["Workbench", AlgorithmConfig], Algorithm]

__all__ = [
    "ALGORITHMS",
    "Algorithm",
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
    config_class: type[AlgorithmConfig]
    """Its config dataclass (:mod:`pgmm.config`)."""
    learner: str
    """``"module:Class"`` of its learner under :mod:`pgmm.algorithms`."""

    def learner_class(self) -> Learner:
        """The learner class (imports its module, and so torch)."""
        module, cls = self.learner.split(":")
        learner: Learner = getattr(import_module(f"{__name__}.{module}"), cls)
        return learner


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


def config_class(name: str) -> type[AlgorithmConfig]:
    """The config dataclass of algorithm ``name``."""
    return algorithm(name).config_class


def learner_class(name: str) -> Learner:
    """The learner class of algorithm ``name`` (imports its module)."""
    return algorithm(name).learner_class()


def algorithm_label(name: str) -> str:
    """How tables and figures name algorithm ``name`` (the name itself if it is unknown, as in
    a bench folder made by a version of pgmm that had it)."""
    return ALGORITHMS[name].label if name in ALGORITHMS else name
