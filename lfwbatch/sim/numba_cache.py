"""Where numba keeps the compiled model: a cache folder keyed by the package's sources.

numba's on-disk cache checks only the file that defines a function, not the files whose
functions it inlined, so an edited or upgraded ``valve.py`` would leave ``model.rhs``
compiled from the old equations. Keying the whole cache by a hash of every source file
makes any change start a fresh cache (about 20 s of compilation once), in
``$XDG_CACHE_HOME/lfwbatch/numba-<hash>`` (``~/.cache`` by default). A ``NUMBA_CACHE_DIR``
set by the user wins.

Configured by :mod:`lfwbatch.sim` on import, where the compiled code is first needed, so
importing :mod:`lfwbatch` itself sets nothing process-wide.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path


def cache_dir() -> str:
    """The numba cache folder for this version of the package's sources."""
    digest = hashlib.sha256()
    root = Path(__file__).resolve().parents[1]
    for path in sorted(root.rglob("*.py")):
        digest.update(str(path.relative_to(root)).encode())
        digest.update(path.read_bytes())
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return str(base / "lfwbatch" / f"numba-{digest.hexdigest()[:16]}")


def configure() -> None:
    """Point numba's cache at :func:`cache_dir` unless ``NUMBA_CACHE_DIR`` is set.

    The variable is inherited by worker processes, which therefore share the folder.
    """
    if "NUMBA_CACHE_DIR" in os.environ:
        return
    os.environ["NUMBA_CACHE_DIR"] = cache_dir()
    if "numba" in sys.modules:  # imported before us: its config has already read the variable
        sys.modules["numba"].config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]


def numba_module():
    """numba, imported after :func:`configure` (its cache folder is read on import), for
    modules outside :mod:`lfwbatch.sim` that compile with ``cache=True``."""
    configure()
    import numba

    return numba
