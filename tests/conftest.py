"""Shared fixtures: a synthetic contract-conformant weld (tests/weldfactory.py) and its files."""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Iterator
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


class Pipes:
    """Named pipes that nothing may open: a thread opens the write end of each whenever a
    reader waits on it, which lets the reader go on (at end of file) instead of hanging,
    and records the pipe's name in ``opened``."""

    def __init__(self) -> None:
        self.paths: list[Path] = []
        self.opened: set[str] = set()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, daemon=True)

    def make(self, path: Path) -> Path:
        os.mkfifo(path)
        self.paths.append(path)
        if not self._thread.is_alive():
            self._thread.start()
        return path

    def _watch(self) -> None:
        while not self._stop.wait(0.01):
            for path in self.paths:
                try:
                    fd = os.open(path, os.O_WRONLY | os.O_NONBLOCK)
                except OSError:  # no reader waits (ENXIO), or the pipe is gone
                    continue
                os.close(fd)
                self.opened.add(path.name)

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()


@pytest.fixture
def pipes() -> Iterator[Pipes]:
    """:class:`Pipes`: make named pipes with ``pipes.make(path)``, then check
    ``pipes.opened`` (a test of code that opens one fails instead of hanging)."""
    watcher = Pipes()
    yield watcher
    watcher.stop()
