"""Idle loky workers are stopped at once by release_workers, and a later batch gets new ones."""

from __future__ import annotations

import os
import time
from pathlib import Path

from lfwbatch.batch.loop import release_workers, run_parallel


def _pid(_item: str) -> int:
    time.sleep(0.2)  # long enough for both workers to take one
    return os.getpid()


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_released_workers_are_gone_and_the_next_batch_starts_new_ones():
    first = set(run_parallel(["a", "b", "c", "d"], _pid, (), jobs=2))
    assert os.getpid() not in first and all(_alive(p) for p in first)
    release_workers()
    deadline = time.monotonic() + 10.0
    while any(_alive(p) for p in first) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(_alive(p) for p in first)  # killed, not left running idle
    second = set(run_parallel(["e", "f"], _pid, (), jobs=2))
    assert second and not second & first
