"""lfwbatch: model-based monitoring of linear friction welders (LF60 in-plane axis)."""

import hashlib
import os
import sys
from pathlib import Path

__version__ = "0.1.0"


def _numba_cache_dir() -> str:
    """A numba cache folder keyed by the package's sources.

    numba's on-disk cache checks only the file that defines a function, not the files whose
    functions it inlined, so an edited or upgraded ``valve.py`` would leave ``model.rhs``
    compiled from the old equations. Keying the whole cache by a hash of every source file
    makes any change start a fresh cache (about 20 s of compilation once).
    """
    digest = hashlib.sha256()
    root = Path(__file__).parent
    for path in sorted(root.rglob("*.py")):
        digest.update(str(path.relative_to(root)).encode())
        digest.update(path.read_bytes())
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return str(base / "lfwbatch" / f"numba-{digest.hexdigest()[:16]}")


if "NUMBA_CACHE_DIR" not in os.environ:
    os.environ["NUMBA_CACHE_DIR"] = _numba_cache_dir()
    if "numba" in sys.modules:  # imported before us: its config has already read the variable
        sys.modules["numba"].config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]


#: The in-memory API (:mod:`lfwbatch.api`, docs/api.md), imported on first use so that
#: ``import lfwbatch`` stays light (no numba, scipy or polars).
_API = ("read_weld", "load_model", "simulate", "residuals", "validate", "diagnose", "open_limits")


def __getattr__(name: str):
    if name in _API:
        from lfwbatch import api

        return getattr(api, name)
    raise AttributeError(f"module 'lfwbatch' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_API])
