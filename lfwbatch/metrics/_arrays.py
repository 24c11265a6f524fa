"""Input checks shared by the metrics: 1-D float arrays of one length, NaN marking lost samples."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from lfwbatch.errors import LfwError


def as_signal(values: ArrayLike, name: str) -> np.ndarray:
    """``values`` as a 1-D float64 array; raises :class:`LfwError` naming ``name`` otherwise."""
    arr = np.asarray(values, dtype=np.float64)
    if arr.ndim != 1:
        raise LfwError(f"{name} must be a 1-D array of samples, got shape {arr.shape}")
    return arr


def paired(actual: ArrayLike, model: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Both signals as float64 arrays plus the mask of samples where neither is NaN."""
    a = as_signal(actual, "actual")
    m = as_signal(model, "model")
    if a.shape != m.shape:
        raise LfwError(
            f"actual and model must have the same number of samples, got {a.size} and {m.size}"
        )
    valid = ~(np.isnan(a) | np.isnan(m))
    return a, m, valid
