"""Importing the packages changes no process-wide state; training changes it only while it runs.

Warning filters, torch's thread pool and matplotlib's backend belong to the program that uses
the packages: imports and constructors leave them alone, figures draw on their own Agg canvas
without pyplot, and ``train`` applies ``PPOConfig.torch_threads`` only for its own duration.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import torch

from pgmm.config import PPOConfig, RAConfig, RunConfig
from pgmm.trainer import Settings, train
from pgmm.workbench import Workbench

ROOT = Path(__file__).resolve().parents[2]

_IMPORT_EVERYTHING = textwrap.dedent(
    """
    import importlib, pkgutil, sys, warnings

    import gymnasium, matplotlib, mujoco, scipy.optimize, torch  # their own filters come first

    torch.set_num_threads(3)
    filters = list(warnings.filters)
    for package in ("mo_metrics", "mo_mujoco_envs", "pgmm"):
        root = importlib.import_module(package)
        for info in pkgutil.walk_packages(root.__path__, package + "."):
            # ray_backend imports ray, an optional extra; __main__ runs the command line
            if info.name not in ("pgmm.ray_backend", "pgmm.__main__"):
                importlib.import_module(info.name)
    assert warnings.filters == filters, "an import changed the warning filters"
    assert torch.get_num_threads() == 3, "an import changed torch's threads"

    from pgmm.plotting import figure_png, quality_figure

    png = figure_png(quality_figure([{"learning_steps": 1, "hypervolume": 2, "sparsity": 3}]))
    assert png.startswith(b"\\x89PNG")
    assert "matplotlib.pyplot" not in sys.modules, "a figure imported pyplot"
    assert matplotlib.get_backend() == "svg", "a figure chose a backend"
    print("clean")
    """
)


def test_imports_and_figures_leave_global_state_alone():
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(
            str(ROOT / "packages" / p / "src")
            for p in ("mo-metrics", "mo-mujoco-envs", "pgmm-algo")
        ),
    }
    env["MPLBACKEND"] = "svg"  # the program's choice, which figures must keep
    done = subprocess.run(
        [sys.executable, "-c", _IMPORT_EVERYTHING],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "clean"


def test_torch_threads_apply_while_training_and_are_restored():
    torch.set_num_threads(1)
    ppo = PPOConfig(
        steps_per_task=64, num_envs=2, update_epochs=1, num_minibatches=2, torch_threads=2
    )
    run = RunConfig(env_id="mo-ToyPointMass-v0", total_steps=256)
    bench = Workbench(run, ppo)
    bench.close()
    assert torch.get_num_threads() == 1  # a constructor does not touch the pool

    during: list[int] = []
    settings = Settings(algo="ra", run=run, ppo=ppo, algorithm=RAConfig(num_tasks=2))
    train(
        settings,
        None,
        progress="none",
        on_iteration=lambda row: during.append(torch.get_num_threads()),
    )
    assert during  # at least one iteration ran
    assert set(during) == {2}
    assert torch.get_num_threads() == 1
