"""Every figure pgmm draws: ``pgmm plot`` (the front and HV / sparsity over env steps, as a PNG),
the figures ``pgmm report`` embeds and those of ``pgmm bench`` (Fig. 4 and Fig. 5).

Every figure is a :class:`matplotlib.figure.Figure` on its own Agg canvas (:func:`new_figure`):
no pyplot, so no backend is selected and no global figure registry is touched.
"""

from __future__ import annotations

import io
import itertools
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from pgmm.archive import ParetoArchive
from pgmm.runs import RunFolder

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def _objective_names(run: RunFolder) -> tuple[str, ...]:
    from pgmm.envs import env_dims

    return env_dims(run.config()["run"]["env_id"]).objective_names


def new_figure(**kwargs: Any) -> Figure:
    """A figure (``Figure(**kwargs)``) drawn by Agg, whatever backend the process uses."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(**kwargs)
    FigureCanvasAgg(figure)
    return figure


def plot_run(run: RunFolder, out: str | Path) -> Path:
    """Write a two-panel PNG: the archive's objective vectors (2-D or 3-D) and HV/S curves."""
    archive = ParetoArchive.from_json_dict(run.load_archive())
    names = _objective_names(run)
    metrics = run.load_metrics()
    objectives = archive.objectives
    m = archive.reward_dim
    fig = new_figure(figsize=(11, 4.5))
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
    return out


# --- figures of `pgmm report` ---------------------------------------------------------------------


def figure_png(fig: Figure, *, dpi: int = 110) -> bytes:
    """The figure as PNG bytes."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    return buffer.getvalue()


def _projections(m: int) -> list[tuple[int, int]]:
    return [(0, 1)] if m == 2 else list(itertools.combinations(range(m), 2))


def front_figure(
    objectives: Any,
    names: Sequence[str],
    labels: Sequence[str],
    *,
    highlight: Sequence[int] = (),
    title: str = "",
) -> Figure:
    """The front with every point labelled; ``highlight``ed points in orange, bold.

    Two objectives: one scatter; more: one scatter per pair of objectives.
    """
    points = np.asarray(objectives, dtype=np.float64).reshape(-1, len(names))
    pairs = _projections(len(names))
    fig = new_figure(figsize=(8.4 if len(pairs) == 1 else 4.6 * len(pairs), 4.8))
    axes = fig.subplots(1, len(pairs))
    axes = np.atleast_1d(axes)
    marked = set(int(i) for i in highlight)
    plain = [i for i in range(len(points)) if i not in marked]
    for ax, (a, b) in zip(axes, pairs, strict=True):
        ax.scatter(points[plain, a], points[plain, b], s=18, color="tab:blue", zorder=2)
        if marked:
            sel = sorted(marked)
            ax.scatter(
                points[sel, a],
                points[sel, b],
                s=60,
                color="tab:orange",
                zorder=3,
                edgecolors="black",
                linewidths=0.6,
            )
        ax.margins(0.12)
        ax.set_xlabel(names[a])
        ax.set_ylabel(names[b])
        ax.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    # labels last: their placement needs the final axes positions and limits
    for ax, (a, b) in zip(axes, pairs, strict=True):
        ax.set_autoscale_on(False)
        _label_points(ax, points[:, a], points[:, b], labels, marked)
    return fig


_LABEL_SIZE = 7.5  # points


def _label_points(ax: Any, xs: Any, ys: Any, labels: Sequence[str], marked: set[int]) -> None:
    """Label every point where its text overlaps no earlier label and no point, if it can.

    Greedy placement in display space: points are taken in order of x, each label tries
    positions around its point at growing distances and takes the first free one (the least
    crowded otherwise); a label placed away from its point gets a thin leader line.
    """
    fig = ax.figure
    to_px = fig.dpi / 72.0
    centres = ax.transData.transform(np.column_stack([xs, ys]))
    taken: list[tuple[float, float, float, float]] = []
    dot = 4.0 * to_px  # half-size of a point's marker, in pixels
    directions = [(1, 1), (1, -1), (-1, 1), (-1, -1), (1, 0), (-1, 0), (0, 1), (0, -1)]
    for i in np.argsort(xs, kind="stable"):
        w = len(labels[i]) * _LABEL_SIZE * 0.62 * to_px
        h = _LABEL_SIZE * 1.25 * to_px
        best, best_cost = (4.0, 4.0), np.inf
        for radius in (5.0, 12.0, 20.0, 30.0, 42.0):
            for dx, dy in directions:
                ox, oy = dx * radius, dy * radius
                x0 = centres[i, 0] + ox * to_px - (w if dx < 0 else (w / 2 if dx == 0 else 0))
                y0 = centres[i, 1] + oy * to_px - (h if dy < 0 else (h / 2 if dy == 0 else 0))
                box = (x0, y0, x0 + w, y0 + h)
                cost = sum(_overlap(box, t) for t in taken) + sum(
                    _overlap(box, (cx - dot, cy - dot, cx + dot, cy + dot)) for cx, cy in centres
                )
                if cost < best_cost:
                    best, best_cost = (ox, oy), cost
                    anchor = (x0, y0)
            if best_cost == 0:
                break
        x0, y0 = anchor
        taken.append((x0, y0, x0 + w, y0 + h))
        far = max(abs(best[0]), abs(best[1])) > 6
        ax.annotate(
            labels[i],
            (xs[i], ys[i]),
            textcoords="offset points",
            xytext=best,
            ha="left" if best[0] > 0 else ("right" if best[0] < 0 else "center"),
            va="bottom" if best[1] > 0 else ("top" if best[1] < 0 else "center"),
            fontsize=_LABEL_SIZE,
            fontweight="bold" if i in marked else "normal",
            color="tab:orange" if i in marked else "0.25",
            arrowprops={"arrowstyle": "-", "color": "0.6", "lw": 0.5} if far else None,
        )


def _overlap(a: tuple[float, ...], b: tuple[float, ...]) -> float:
    """Area shared by two boxes (x0, y0, x1, y1)."""
    return max(0.0, min(a[2], b[2]) - max(a[0], b[0])) * max(0.0, min(a[3], b[3]) - max(a[1], b[1]))


def _steps_axis(ax: Any) -> None:
    from matplotlib.ticker import EngFormatter

    ax.xaxis.set_major_formatter(EngFormatter(sep=""))


def quality_figure(metrics: Sequence[Mapping[str, float]]) -> Figure:
    """Hypervolume and sparsity of the archive over learning steps, one panel each."""
    fig = new_figure(figsize=(10, 3.4))
    left, right = fig.subplots(1, 2)
    steps = np.array([row["learning_steps"] for row in metrics], dtype=np.float64)
    for ax, key, color in ((left, "hypervolume", "tab:blue"), (right, "sparsity", "tab:red")):
        if len(steps):
            ax.plot(steps, [row[key] for row in metrics], "o-", ms=3, lw=1.2, color=color)
        else:
            ax.text(0.5, 0.5, "no iteration finished", ha="center", transform=ax.transAxes)
        ax.set_xlabel("learning env steps")
        _steps_axis(ax)
        ax.set_title(key + (" (lower is better)" if key == "sparsity" else ""))
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def point_figure(objectives: Any, index: int, names: Sequence[str]) -> Figure:
    """A small front with one point marked: where the policy beside it sits."""
    points = np.asarray(objectives, dtype=np.float64).reshape(-1, len(names))
    a, b = 0, 1
    fig = new_figure(figsize=(2.6, 2.2))
    ax = fig.subplots()
    ax.scatter(points[:, a], points[:, b], s=10, color="0.6")
    ax.scatter(
        points[index, a],
        points[index, b],
        s=70,
        color="tab:orange",
        marker="*",
        edgecolors="black",
        linewidths=0.5,
        zorder=3,
    )
    ax.set_xlabel(names[a], fontsize=8)
    ax.set_ylabel(names[b], fontsize=8)
    ax.tick_params(labelsize=7)
    ax.margins(0.15)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def fronts_figure(fronts: Mapping[str, Any], names: Sequence[str], title: str) -> Figure:
    """Several algorithms' fronts in one figure (one colour each), projected pairwise for m > 2."""
    pairs = _projections(len(names))
    fig = new_figure(figsize=(8.4 if len(pairs) == 1 else 4.6 * len(pairs), 4.8))
    axes = fig.subplots(1, len(pairs))
    axes = np.atleast_1d(axes)
    plotted = False
    for n, (label, front) in enumerate(fronts.items()):
        points = np.asarray(front, dtype=np.float64)
        if points.size == 0:
            continue
        plotted = True
        for ax, (a, b) in zip(axes, pairs, strict=True):
            # open markers of different shapes: algorithms that found the same point all show
            ax.scatter(
                points[:, a],
                points[:, b],
                s=30,
                marker="os^DvP*X"[n % 8],
                facecolors="none",
                edgecolors=f"C{n % 10}",
                linewidths=1.1,
                label=label,
            )
    for ax, (a, b) in zip(axes, pairs, strict=True):
        ax.set_xlabel(names[a])
        ax.set_ylabel(names[b])
        ax.grid(alpha=0.3)
        if not plotted:
            ax.text(
                0.5, 0.5, "no non-negative objective vectors", ha="center", transform=ax.transAxes
            )
    if plotted:
        axes[0].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


# --- figures of `pgmm bench` ----------------------------------------------------------------------


def plot_fronts(
    fronts: Mapping[str, Any], names: Sequence[str], env_id: str, out: str | Path
) -> Path:
    """Fig. 4: the non-dominated objective vectors of each algorithm, one colour each, as a PNG.

    ``fronts`` maps an algorithm's label to its ``(n, m)`` points (empty: not drawn); three
    objectives are drawn in 3-D.
    """
    from mpl_toolkits.mplot3d import Axes3D  # the "3d" projection's class

    m = next((f.shape[1] for f in fronts.values() if f.size), 2)
    fig = new_figure(figsize=(6, 5))
    ax = fig.add_subplot(111, projection="3d") if m == 3 else fig.add_subplot(111)
    plotted = 0
    for label, front in fronts.items():
        if not front.size:
            continue
        plotted += 1
        if isinstance(ax, Axes3D):  # m == 3
            ax.scatter(front[:, 0], front[:, 1], front[:, 2], s=10, label=label)
        else:
            ax.scatter(front[:, 0], front[:, 1], s=12, label=label)
    ax.set_xlabel(names[0])
    ax.set_ylabel(names[1])
    if isinstance(ax, Axes3D):
        ax.set_zlabel(names[2])
    ax.set_title(f"{env_id}: non-dominated objective vectors")
    if plotted:
        ax.legend()
    else:
        ax.text(
            0.5,
            0.5,
            "no non-negative objective vectors yet",
            ha="center",
            transform=ax.transAxes,
        )
    out = Path(out)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    return out


def plot_adaptation(curves: Mapping[str, Any], env_id: str, out: str | Path) -> Path:
    """Fig. 5: mean HV over seeds per adaptation iteration, a band of ± one std, as a PNG.

    ``curves`` is what :func:`pgmm.bench.adaptation_curves` returns.
    """
    fig = new_figure(figsize=(6, 4))
    ax = fig.add_subplot(111)
    for label in ("meta-policy", "random"):
        mean = np.asarray(curves[label]["mean"])
        std = np.asarray(curves[label]["std"])
        steps = np.arange(len(mean))
        ax.plot(steps, mean, marker="o", ms=3, label=f"init: {label}")
        ax.fill_between(steps, mean - std, mean + std, alpha=0.2)
    ax.set_xlabel("adaptation iteration")
    ax.set_ylabel("hypervolume of the adapted policies")
    ax.set_title(f"{env_id}: adapting to new preferences ({len(curves['seeds'])} seeds)")
    ax.legend()
    out = Path(out)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    return out
