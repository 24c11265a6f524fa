"""Normalised RMS error of a model against a recording (thesis 5.2.2, eq 1).

Samples where either signal is NaN (a lost sample, recording contract) are left out of
every sum. A result with nothing to normalise by (no valid samples, or an actual signal
that is identically zero) is NaN.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from lfwbatch.metrics._arrays import paired


def nrmse(actual: ArrayLike, model: ArrayLike) -> float:
    """RMS(actual − model) / RMS(actual), a fraction (thesis eq 1; reports show %).

    On a signal that sits on a large mean (pressures) this mostly measures the mean;
    :func:`nrmse_std` shows the dynamics.
    """
    a, m, valid = paired(actual, model)
    a, m = a[valid], m[valid]
    if a.size == 0:
        return float("nan")
    rms_actual = np.sqrt(np.mean(a * a))
    if rms_actual == 0.0:
        return float("nan")
    err = a - m
    return float(np.sqrt(np.mean(err * err)) / rms_actual)


def nrmse_std(actual: ArrayLike, model: ArrayLike) -> float:
    """RMS(actual − model) / std(actual) (population std), a fraction.

    The error relative to the recording's own variation about its mean: 1.0 means the
    model explains no more than the mean would.
    """
    a, m, valid = paired(actual, model)
    a, m = a[valid], m[valid]
    if a.size == 0:
        return float("nan")
    std_actual = np.std(a)
    if std_actual == 0.0:
        return float("nan")
    err = a - m
    return float(np.sqrt(np.mean(err * err)) / std_actual)
