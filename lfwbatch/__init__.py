"""lfwbatch: model-based monitoring of linear friction welders (LF60 in-plane axis)."""

__version__ = "0.1.0"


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
