"""The algorithms ``pgmm`` trains, by name: each one's config class and learner class.

The registry imports no learner (nor torch): the command line lists the algorithms and their
options from it, and a learner's module is imported when it is first asked for.
"""

from __future__ import annotations

from importlib import import_module

from pgmm.config import (
    MetaMORLConfig,
    MOEADConfig,
    NSGA2Config,
    PGMetaMORLConfig,
    PGMORLConfig,
    RAConfig,
)

__all__ = ["algorithm_names", "config_class", "learner_class"]

# name -> (config class, "module:class" of the learner under pgmm.algorithms)
_REGISTRY: dict[str, tuple[type, str]] = {
    "pg-meta-morl": (PGMetaMORLConfig, "pg_meta_morl:PGMetaMORL"),
    "ra": (RAConfig, "ra:RadialAlgorithm"),
    "moead": (MOEADConfig, "moead:MOEAD"),
    "meta-morl": (MetaMORLConfig, "meta_morl:MetaMORL"),
    "pgmorl": (PGMORLConfig, "pgmorl:PGMORL"),
    "nsga2": (NSGA2Config, "nsga2:NSGA2"),
}


def algorithm_names() -> list[str]:
    """The registered names, sorted."""
    return sorted(_REGISTRY)


def _entry(name: str) -> tuple[type, str]:
    if name not in _REGISTRY:
        raise ValueError(f"--algo: unknown algorithm {name!r}; expected one of {algorithm_names()}")
    return _REGISTRY[name]


def config_class(name: str) -> type:
    """The config dataclass of algorithm ``name``."""
    return _entry(name)[0]


def learner_class(name: str) -> type:
    """The learner class of algorithm ``name`` (imports its module)."""
    module, cls = _entry(name)[1].split(":")
    return getattr(import_module(f"pgmm.algorithms.{module}"), cls)
