"""The run folder: everything a training run leaves behind, written so that a crash loses little.

Layout of a run folder::

    config.json      resolved configuration, package versions, creation time
    metrics.csv      one row per iteration (steps, timings, hypervolume, sparsity, archive size)
    archive.json     the Pareto archive: preferences, objective vectors, step and iteration found
    policies.pt      weights of the meta-policy and of every archived policy
    checkpoint.pt    full training state, rewritten atomically after every iteration

:func:`read_run_files` and :func:`write_run_files` turn a run folder into ``{name: bytes}`` and
back, so a run can train in a scratch folder on another machine and ship its files home (the
bench grid's Ray backend does; no shared filesystem needed).

Every file is replaced atomically (write to a temporary file in the same folder, fsync, rename),
so a run killed with SIGKILL at any moment leaves the previous iteration's files intact: at most
one iteration is lost. Weights and checkpoints are plain ``torch.save`` dictionaries of tensors and
Python scalars; they load with ``torch.load(path, weights_only=True)``, which executes no code.
"""

from __future__ import annotations

import csv
import io
import json
import os
import platform
import tempfile
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import torch

CONFIG_FILE = "config.json"
METRICS_FILE = "metrics.csv"
ARCHIVE_FILE = "archive.json"
POLICIES_FILE = "policies.pt"
CHECKPOINT_FILE = "checkpoint.pt"

_PACKAGES = ("pgmm-algo", "mo-metrics", "mo-mujoco-envs", "torch", "numpy", "gymnasium", "mujoco")


class RunFolderError(ValueError):
    """A run folder is missing, incomplete or corrupt."""


def package_versions() -> dict[str, str]:
    """Versions of the packages that determine a run's results, plus Python's."""
    versions = {"python": platform.python_version()}
    for name in _PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Replace ``path`` with ``data`` so that readers see the old or the new file, never a mix."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_torch_save(path: Path, obj: Any) -> None:
    buffer = io.BytesIO()
    torch.save(obj, buffer)
    atomic_write_bytes(path, buffer.getvalue())


def load_torch(path: Path, *, what: str) -> Any:
    """Load a file written by :func:`atomic_torch_save` without executing code."""
    path = Path(path)
    if not path.is_file():
        raise RunFolderError(f"{what}: {path} does not exist")
    try:
        return torch.load(path, weights_only=True, map_location="cpu")
    except Exception as exc:  # a truncated or foreign file: say which one
        raise RunFolderError(f"{what}: {path} is corrupt or not a pgmm file ({exc})") from exc


@dataclass
class RunFolder:
    """A training run's folder; create it with :meth:`create`, reopen it with :meth:`open`."""

    path: Path

    def __post_init__(self) -> None:
        self.path = Path(self.path)

    @classmethod
    def create(cls, path: str | os.PathLike[str], config: Mapping[str, Any]) -> RunFolder:
        """Make a new run folder; refuses one that already holds a run."""
        folder = Path(path)
        if (folder / CONFIG_FILE).exists() or (folder / CHECKPOINT_FILE).exists():
            raise RunFolderError(
                f"out: {folder} already holds a run; continue it with `pgmm train --resume "
                f"{folder}` or choose another --out"
            )
        folder.mkdir(parents=True, exist_ok=True)
        record = {
            "config": dict(config),
            "versions": package_versions(),
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        }
        atomic_write_text(folder / CONFIG_FILE, json.dumps(record, indent=2, sort_keys=True) + "\n")
        return cls(folder)

    @classmethod
    def open(cls, path: str | os.PathLike[str]) -> RunFolder:
        """Open an existing run folder, checking that its config is readable."""
        folder = Path(path)
        if not folder.is_dir():
            raise RunFolderError(f"run: {folder} is not a folder")
        run = cls(folder)
        run.config()  # fail early on a missing or corrupt config
        return run

    def config(self) -> dict[str, Any]:
        """The configuration the run was created with."""
        file = self.path / CONFIG_FILE
        if not file.is_file():
            raise RunFolderError(f"run: {self.path} has no {CONFIG_FILE}; is it a pgmm run folder?")
        try:
            record = json.loads(file.read_text(encoding="utf-8"))
            return dict(record["config"])
        except (json.JSONDecodeError, KeyError, TypeError) as exc:
            raise RunFolderError(f"run: {file} is corrupt ({exc})") from exc

    def update_config(self, config: Mapping[str, Any]) -> None:
        """Record a changed configuration (e.g. a larger budget on resume), keeping the rest."""
        file = self.path / CONFIG_FILE
        record = json.loads(file.read_text(encoding="utf-8"))
        if record.get("config") == dict(config):
            return
        record["config"] = dict(config)
        record["versions"] = package_versions()
        atomic_write_text(file, json.dumps(record, indent=2, sort_keys=True) + "\n")

    @property
    def has_checkpoint(self) -> bool:
        return (self.path / CHECKPOINT_FILE).is_file()

    def save_checkpoint(self, state: Mapping[str, Any]) -> None:
        atomic_torch_save(self.path / CHECKPOINT_FILE, dict(state))

    def load_checkpoint(self) -> dict[str, Any]:
        state = load_torch(self.path / CHECKPOINT_FILE, what="checkpoint")
        if not isinstance(state, dict) or "iteration" not in state:
            raise RunFolderError(
                f"checkpoint: {self.path / CHECKPOINT_FILE} is not a pgmm checkpoint"
            )
        return state

    def save_policies(self, policies: Mapping[str, Any]) -> None:
        atomic_torch_save(self.path / POLICIES_FILE, dict(policies))

    def load_policies(self) -> dict[str, Any]:
        return load_torch(self.path / POLICIES_FILE, what="policies")

    def save_archive(self, archive_record: Mapping[str, Any]) -> None:
        text = json.dumps(archive_record, indent=1)
        atomic_write_text(self.path / ARCHIVE_FILE, text + "\n")

    def load_archive(self) -> dict[str, Any]:
        file = self.path / ARCHIVE_FILE
        if not file.is_file():
            raise RunFolderError(f"run: {self.path} has no {ARCHIVE_FILE} (no iteration finished)")
        try:
            return json.loads(file.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise RunFolderError(f"run: {file} is corrupt ({exc})") from exc

    def save_metrics(self, rows: Sequence[Mapping[str, Any]]) -> None:
        """Rewrite metrics.csv from all rows so far (kept in the checkpoint, so resume agrees)."""
        if not rows:
            return
        out = io.StringIO()
        writer = csv.DictWriter(out, fieldnames=list(rows[0].keys()), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
        atomic_write_text(self.path / METRICS_FILE, out.getvalue())

    def load_metrics(self) -> list[dict[str, float]]:
        file = self.path / METRICS_FILE
        if not file.is_file():
            return []
        with file.open(newline="", encoding="utf-8") as f:
            return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def read_run_files(path: str | os.PathLike[str]) -> dict[str, bytes]:
    """The files of a run folder, ``{relative path: content}``; ``{}`` if there is no folder.

    Subfolders are included (``tensorboard/events...``, as a ``/``-separated path); the hidden
    temporary files an atomic write leaves while it runs are not.
    """
    folder = Path(path)
    if not folder.is_dir():
        return {}
    files = {}
    for entry in sorted(folder.rglob("*")):
        rel = entry.relative_to(folder)
        if entry.is_file() and not any(part.startswith(".") for part in rel.parts):
            files[rel.as_posix()] = entry.read_bytes()
    return files


def write_run_files(
    path: str | os.PathLike[str], files: Mapping[str, bytes], *, last: Sequence[str] = ()
) -> None:
    """Write files read by :func:`read_run_files` into ``path``, each atomically.

    ``config.json`` goes first and ``checkpoint.pt`` second (the other files are rebuilt from
    the checkpoint on resume, so a crash midway leaves a resumable folder); the names in
    ``last`` go last (a marker that the rest is complete).
    """
    folder = Path(path)
    for name in files:
        parts = name.split("/")
        if not name or any(p in ("", ".", "..") or p.startswith(".") for p in parts):
            raise RunFolderError(
                f"run files: expected relative paths inside the run folder, got {name!r}"
            )
    folder.mkdir(parents=True, exist_ok=True)
    first = [n for n in (CONFIG_FILE, CHECKPOINT_FILE) if n in files]
    tail = [n for n in last if n in files]
    middle = sorted(set(files) - set(first) - set(tail))
    for name in first + middle + tail:
        target = folder / name
        target.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(target, files[name])
