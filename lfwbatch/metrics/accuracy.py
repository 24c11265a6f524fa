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
    return nrmse_both(actual, model)[0]


def nrmse_std(actual: ArrayLike, model: ArrayLike) -> float:
    """RMS(actual − model) / std(actual) (population std), a fraction.

    The error relative to the recording's own variation about its mean: 1.0 means the
    model explains no more than the mean would.
    """
    return nrmse_both(actual, model)[1]


def nrmse_both(actual: ArrayLike, model: ArrayLike) -> tuple[float, float]:
    """(:func:`nrmse`, :func:`nrmse_std`) from one pass over the valid samples [fractions]."""
    a, m, valid = paired(actual, model)
    a, m = a[valid], m[valid]
    if a.size == 0:
        return float("nan"), float("nan")
    err = a - m
    rms_err = np.sqrt(np.mean(err * err))
    rms_actual = np.sqrt(np.mean(a * a))
    std_actual = np.std(a)
    return (
        float("nan") if rms_actual == 0.0 else float(rms_err / rms_actual),
        float("nan") if std_actual == 0.0 else float(rms_err / std_actual),
    )
