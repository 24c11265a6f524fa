"""Shared fixtures: a synthetic contract-conformant weld (tests/weldfactory.py) and its files."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from lfwbatch.io.recording import write_weld
from lfwbatch.io.weld import Weld
from tests.weldfactory import make_weld


@pytest.fixture
def weld() -> Weld:
    """The default synthetic weld: blisk-a recipe, 50 Hz, 1.5 mm, 2048 Hz, all channels."""
    return make_weld()


@pytest.fixture
def weld_factory() -> Callable[..., Weld]:
    """:func:`weldfactory.make_weld`, for tests that need other durations or channels."""
    return make_weld


@pytest.fixture
def weld_parquet(tmp_path: Path, weld: Weld) -> Path:
    """The default weld written as ``tmp_path/parquet/weld.parquet``."""
    return write_weld(weld, tmp_path / "parquet" / "weld.parquet")


@pytest.fixture
def weld_csv(tmp_path: Path, weld: Weld) -> Path:
    """The default weld written as ``tmp_path/csv/weld.csv`` with its sidecar ``weld.json``."""
    return write_weld(weld, tmp_path / "csv" / "weld.csv")
