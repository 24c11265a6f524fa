"""`lfwbatch --help` and `--version` start without the numerical stack.

numpy, scipy, numba, polars, pyarrow, matplotlib and joblib take seconds to import (numba
and scipy most); a command imports them inside its function, when it runs. This test
would fail the day a command module imports one of them at its top (the start-up time
itself is measured by benchmarks/cli_times.py, not here).
"""

from __future__ import annotations

import json
import subprocess
import sys

HEAVY = ("numpy", "scipy", "numba", "polars", "pyarrow", "matplotlib", "joblib", "jinja2")

PROBE = """
import json, sys
from lfwbatch.cli import _register, app, common
_register()
code = common.run(app)
print(json.dumps(sorted(m for m in {heavy} if m in sys.modules)), file=sys.stderr)
"""


def _heavy_after(*args: str) -> list[str]:
    probe = PROBE.format(heavy=repr(HEAVY))
    done = subprocess.run(
        [sys.executable, "-c", probe, *args], capture_output=True, text=True, check=False
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stderr.strip().splitlines()[-1])


def test_help_and_version_import_none_of_the_numerical_stack():
    assert _heavy_after("--help") == []
    assert _heavy_after("--version") == []
    assert _heavy_after("diagnose", "--help") == []


def test_importing_lfwbatch_sets_nothing_process_wide():
    probe = (
        "import os, lfwbatch, sys; print('NUMBA_CACHE_DIR' in os.environ, 'numba' in sys.modules)"
    )
    done = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True,
        env={"PATH": "/usr/bin:/bin"},
    )  # fmt: skip
    assert done.stdout.split() == ["False", "False"]
