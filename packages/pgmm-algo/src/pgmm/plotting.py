"""``pgmm plot``: the front in objective space and HV / sparsity over env steps, as a PNG."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pgmm.archive import ParetoArchive
from pgmm.runs import RunFolder


def _objective_names(run: RunFolder) -> tuple[str, ...]:
    from pgmm.envs import env_dims

    return env_dims(run.config()["run"]["env_id"]).objective_names


def plot_run(run: RunFolder, out: str | Path) -> Path:
    """Write a two-panel PNG: the archive's objective vectors (2-D or 3-D) and HV/S curves."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    archive = ParetoArchive.from_json_dict(run.load_archive())
    names = _objective_names(run)
    metrics = run.load_metrics()
    objectives = archive.objectives
    m = archive.reward_dim
    fig = plt.figure(figsize=(11, 4.5))
    if m == 3:
        ax = fig.add_subplot(1, 2, 1, projection="3d")
        if len(objectives):
            ax.scatter(objectives[:, 0], objectives[:, 1], objectives[:, 2], s=14)
        ax.set_zlabel(names[2])
    else:
        ax = fig.add_subplot(1, 2, 1)
        if len(objectives):
            order = np.argsort(objectives[:, 0])
            ax.plot(objectives[order, 0], objectives[order, 1], "o-", ms=4, lw=0.8)
        ax.grid(alpha=0.3)
    ax.set_xlabel(names[0])
    ax.set_ylabel(names[1])
    ax.set_title(f"Pareto archive ({len(archive)} policies)")

    left = fig.add_subplot(1, 2, 2)
    if metrics:
        steps = np.array([row["learning_steps"] for row in metrics])
        left.plot(steps, [row["hypervolume"] for row in metrics], color="tab:blue")
        left.set_ylabel("hypervolume", color="tab:blue")
        right = left.twinx()
        right.plot(steps, [row["sparsity"] for row in metrics], color="tab:red")
        right.set_ylabel("sparsity", color="tab:red")
    left.set_xlabel("learning env steps")
    left.set_title("quality over training")
    fig.tight_layout()
    out = Path(out)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
