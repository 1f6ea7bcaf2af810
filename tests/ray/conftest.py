"""Fixtures of the Ray tests: one real Ray cluster on 127.0.0.1 for the whole session."""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest
import ray  # noqa: F401  (the `ray` tox env installs the extra; without it, fail, do not skip)

from tests.ray.cluster import Cluster, start_cluster, stop_cluster


@pytest.fixture(scope="session")
def ray_cluster() -> Iterator[Cluster]:
    """A 2-CPU Ray head node on 127.0.0.1, stopped (only it) at the end, also after a failure."""
    # A short path: Ray's socket paths live under it and must stay below the OS limit.
    temp_dir = Path(tempfile.mkdtemp(prefix="pgmm-ray-"))
    try:
        yield start_cluster(temp_dir)
    finally:
        stop_cluster(temp_dir)
        shutil.rmtree(temp_dir, ignore_errors=True)
