"""PG-Meta-MORL and baselines on a batched multi-objective PPO core.

The names below are the public API; each is imported from its module when first used, so
``import pgmm`` (and ``pgmm --help``, ``pgmm envs``) does not import torch or the physics.

Examples
--------
>>> import pgmm
>>> pgmm.algorithm_names()
['meta-morl', 'moead', 'nsga2', 'pg-meta-morl', 'pgmorl', 'ra']
>>> settings = pgmm.settings_from_tables("ra", {"run": {"total_steps": "5e5"}})
>>> settings.run.total_steps, settings.algorithm
(500000, RAConfig(num_tasks=None))
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from pgmm.adaptation import AdaptationResult, adapt, adapt_run, evaluate_run
    from pgmm.algorithms import ALGORITHMS, AlgorithmInfo, algorithm_names
    from pgmm.archive import ArchiveEntry, ParetoArchive
    from pgmm.bench import BenchPlan, make_plan, run_bench
    from pgmm.config import (
        AlgorithmConfig,
        MetaMORLConfig,
        MOEADConfig,
        NSGA2Config,
        PGMetaMORLConfig,
        PGMORLConfig,
        PPOConfig,
        RAConfig,
        RunConfig,
    )
    from pgmm.nets import StackedPolicy
    from pgmm.plotting import plot_run
    from pgmm.render import render_run
    from pgmm.report import write_report
    from pgmm.runs import RunFolder, RunFolderError
    from pgmm.settings import Settings, settings_from_tables
    from pgmm.trainer import TrainResult, train
    from pgmm.workbench import TrainingDivergedError, Workbench

__version__ = "0.1.0"

__all__ = [
    "ALGORITHMS",
    "AdaptationResult",
    "AlgorithmConfig",
    "AlgorithmInfo",
    "ArchiveEntry",
    "BenchPlan",
    "MOEADConfig",
    "MetaMORLConfig",
    "NSGA2Config",
    "PGMORLConfig",
    "PGMetaMORLConfig",
    "PPOConfig",
    "ParetoArchive",
    "RAConfig",
    "RunConfig",
    "RunFolder",
    "RunFolderError",
    "Settings",
    "StackedPolicy",
    "TrainResult",
    "TrainingDivergedError",
    "Workbench",
    "__version__",
    "adapt",
    "adapt_run",
    "algorithm_names",
    "evaluate_run",
    "make_plan",
    "plot_run",
    "render_run",
    "run_bench",
    "settings_from_tables",
    "train",
    "write_report",
]

# Where each public name lives (the modules above, as TYPE_CHECKING imports them).
_MODULES = {
    "adaptation": ("AdaptationResult", "adapt", "adapt_run", "evaluate_run"),
    "algorithms": ("ALGORITHMS", "AlgorithmInfo", "algorithm_names"),
    "archive": ("ArchiveEntry", "ParetoArchive"),
    "bench": ("BenchPlan", "make_plan", "run_bench"),
    "config": (
        "AlgorithmConfig",
        "MOEADConfig",
        "MetaMORLConfig",
        "NSGA2Config",
        "PGMORLConfig",
        "PGMetaMORLConfig",
        "PPOConfig",
        "RAConfig",
        "RunConfig",
    ),
    "nets": ("StackedPolicy",),
    "plotting": ("plot_run",),
    "render": ("render_run",),
    "report": ("write_report",),
    "runs": ("RunFolder", "RunFolderError"),
    "settings": ("Settings", "settings_from_tables"),
    "trainer": ("TrainResult", "train"),
    "workbench": ("TrainingDivergedError", "Workbench"),
}
_MODULE_OF = {name: module for module, names in _MODULES.items() for name in names}


def __getattr__(name: str) -> Any:
    if name not in _MODULE_OF:
        raise AttributeError(f"module 'pgmm' has no attribute {name!r}")
    value = getattr(import_module(f"pgmm.{_MODULE_OF[name]}"), name)
    globals()[name] = value  # looked up once
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
