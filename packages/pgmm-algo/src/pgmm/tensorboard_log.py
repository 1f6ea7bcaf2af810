"""TensorBoard scalars of a training run: every column of ``metrics.csv``, once per iteration.

Written through ``torch.utils.tensorboard``, which needs the ``tensorboard`` package
(``pip install 'pgmm-algo[tensorboard]'``); whoever has it installed to look at runs gets the
logs by default, in ``RUN/tensorboard``, and nobody else pays for it. The x axis is the learning
steps used; a column ``name`` becomes the tag ``<group>/<name>``: ``front/`` (hypervolume,
sparsity, archive size), ``time/`` (wall time, steps per second, time per phase) or
``progress/`` (iteration, evaluation steps; any other column). The run's configuration is logged
once as the text ``config``.

A resumed run rewrites its whole history from the checkpoint into a new event file that purges
everything logged before (TensorBoard's ``purge_step``): the logs then hold each iteration
exactly once, even when the killed process had not flushed its last scalars, or had logged
iterations that the checkpoint does not have.
"""

from __future__ import annotations

import importlib.util
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = ["TensorBoardLog", "resolve_log_dir", "scalar_tag", "tensorboard_installed"]

LOG_FOLDER = "tensorboard"
_GROUPS = {
    "hypervolume": "front",
    "sparsity": "front",
    "archive_size": "front",
    "wall_seconds": "time",
    "steps_per_second": "time",
}


def tensorboard_installed() -> bool:
    """Whether ``torch.utils.tensorboard`` can write (the ``tensorboard`` package is present)."""
    return importlib.util.find_spec("tensorboard") is not None


def scalar_tag(column: str) -> str:
    """The TensorBoard tag of a ``metrics.csv`` column.

    Examples
    --------
    >>> scalar_tag("hypervolume"), scalar_tag("update_seconds"), scalar_tag("eval_steps")
    ('front/hypervolume', 'time/update_seconds', 'progress/eval_steps')
    """
    group = _GROUPS.get(column, "time" if column.endswith("_seconds") else "progress")
    return f"{group}/{column}"


def resolve_log_dir(
    option: bool | str | Path | None, run_path: Path | None, *, installed: bool
) -> Path | None:
    """Where a run's TensorBoard logs go, or None for no logs.

    ``option``: None (the default: ``RUN/tensorboard`` if tensorboard is installed and the run
    has a folder, else nothing), False (none), True (``RUN/tensorboard``, which must be possible)
    or a folder.

    Examples
    --------
    >>> resolve_log_dir(None, Path("runs/a"), installed=True).as_posix()
    'runs/a/tensorboard'
    >>> resolve_log_dir(None, Path("runs/a"), installed=False) is None
    True
    >>> resolve_log_dir("tb/a", None, installed=True).as_posix()
    'tb/a'
    """
    if option is False:
        return None
    if option is None:
        return run_path / LOG_FOLDER if installed and run_path is not None else None
    if not installed:
        raise ValueError(
            "tensorboard: the tensorboard package is not installed "
            "(pip install 'pgmm-algo[tensorboard]')"
        )
    if option is True:
        if run_path is None:
            raise ValueError(
                "tensorboard: True logs into the run folder, and there is none; give a folder"
            )
        return run_path / LOG_FOLDER
    if isinstance(option, str | Path) and str(option):
        return Path(option)
    raise ValueError(f"tensorboard: expected a folder, True, False or None, got {option!r}")


class TensorBoardLog:
    """Writes metric rows as scalars; ``history`` (a resumed run's rows) is rewritten first."""

    def __init__(
        self,
        log_dir: str | Path,
        *,
        history: Sequence[Mapping[str, float]] = (),
        config: Mapping[str, Any] | None = None,
    ) -> None:
        from torch.utils.tensorboard import SummaryWriter

        self.log_dir = Path(log_dir)
        purge = int(history[0]["learning_steps"]) if history else None
        self._writer = SummaryWriter(log_dir=str(self.log_dir), purge_step=purge)
        if config is not None:
            text = json.dumps(dict(config), indent=2, sort_keys=True)
            # TensorBoard renders text as Markdown: indent four spaces for a code block.
            self._writer.add_text("config", "    " + text.replace("\n", "\n    "), 0)
        for row in history:
            self._add(row)
        self._writer.flush()

    def _add(self, row: Mapping[str, float]) -> None:
        step = int(row["learning_steps"])
        for column, value in row.items():
            if column != "learning_steps":
                self._writer.add_scalar(scalar_tag(column), float(value), step)

    def write(self, row: Mapping[str, float]) -> None:
        """Log one iteration's row and flush, so a killed run loses nothing it had saved."""
        self._add(row)
        self._writer.flush()

    def close(self) -> None:
        self._writer.close()


def open_log(
    option: bool | str | Path | None,
    run_path: Path | None,
    *,
    history: Sequence[Mapping[str, float]] = (),
    config: Mapping[str, Any] | None = None,
) -> TensorBoardLog | None:
    """A :class:`TensorBoardLog` where :func:`resolve_log_dir` says, or None."""
    log_dir = resolve_log_dir(option, run_path, installed=tensorboard_installed())
    if log_dir is None:
        return None
    return TensorBoardLog(log_dir, history=history, config=config)
