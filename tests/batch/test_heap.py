"""The heap keeps a weld's freed arrays for the next one: no fresh pages per weld."""

import ctypes
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _glibc() -> bool:
    try:
        return sys.platform.startswith("linux") and hasattr(ctypes.CDLL(None), "mallopt")
    except OSError:
        return False


pytestmark = pytest.mark.skipif(not _glibc(), reason="glibc's malloc")

#: Page faults of the third of three "welds" (20 arrays of 2 MB made and freed) in a
#: process that first runs PRELUDE.
ROUNDS = """
import resource, sys
import numpy as np
exec(sys.argv[1])
def weld():
    arrays = [np.ones(250_000) for _ in range(20)]
    del arrays
weld(); weld()
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
weld()
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""
KEEP = "from lfwbatch.batch.heap import keep_freed_memory; keep_freed_memory()"
#: A child started by a process that called it (a loky worker of the CLI).
CHILD = (
    f"{KEEP}; import subprocess; "
    "print(subprocess.run([sys.executable, '-c', sys.argv[2], ''], capture_output=True, "
    "text=True).stdout); sys.exit()"
)


def faults(prelude: str, **env: str) -> int:
    clean = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_")}
    done = subprocess.run(
        [sys.executable, "-c", ROUNDS, prelude, ROUNDS], capture_output=True, text=True,
        check=True, cwd=ROOT, env={**clean, "PYTHONPATH": str(ROOT), **env},
    )  # fmt: skip
    return int(done.stdout.split()[-1])


def test_freed_arrays_are_reused_in_this_process_and_its_workers():
    assert faults("") > 5000  # glibc's default gives the 40 MB back and faults it in again
    assert faults(KEEP) < 100
    assert faults(CHILD) < 100


def test_a_setting_of_the_user_is_kept():
    assert faults(KEEP, MALLOC_TRIM_THRESHOLD_="4096") > 5000
    assert faults(KEEP, GLIBC_TUNABLES="glibc.malloc.trim_threshold=4096") > 5000
    assert faults(CHILD, GLIBC_TUNABLES="glibc.malloc.trim_threshold=4096") > 5000


def test_the_cli_keeps_freed_memory_for_its_workers(monkeypatch):
    """``lfwbatch`` (the console script and ``python -m lfwbatch.cli``) sets it first."""
    import lfwbatch.batch.heap as heap
    from lfwbatch import cli

    called = []
    monkeypatch.setattr(heap, "keep_freed_memory", lambda: called.append(True))
    monkeypatch.setattr(sys, "argv", ["lfwbatch", "--version"])
    with pytest.raises(SystemExit) as done:
        cli.main()
    assert done.value.code == 0 and called == [True]
