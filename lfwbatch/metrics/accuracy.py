"""Normalised RMS error of a model against a recording (thesis 5.2.2, eq 1).

Samples where either signal is NaN (a lost sample, recording contract) are left out of
every sum. A result with nothing to normalise by (no valid samples, or an actual signal
that is identically zero) is NaN.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from lfwbatch.metrics._arrays import paired
from lfwbatch.sim.numba_cache import numba_module

nb = numba_module()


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
    a, m, _ = paired(actual, model)
    both = nrmse_rows(a[None], m[None], np.ones(a.size, dtype=np.bool_))
    return float(both[0][0]), float(both[1][0])


def nrmse_rows(
    actual: np.ndarray, model: np.ndarray, mask: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(:func:`nrmse`, :func:`nrmse_std`, valid samples) of each row of ``actual`` and
    ``model`` (signals × samples, float64) over the samples where ``mask`` (one per
    column) is true and neither is NaN [fractions, fractions, count]; NaN where a row has
    no valid sample or nothing to normalise by."""
    out = np.empty((actual.shape[0], 3))
    _nrmse_rows(actual, model, mask, out)
    return out[:, 0], out[:, 1], out[:, 2].astype(np.int64)


@nb.njit(cache=True)
def _nrmse_rows(actual, model, mask, out):
    """``out[k]`` ← (NRMSE, NRMSE/std, valid samples) of row ``k``: the mean, then the
    sums of squares of the error, the signal and its deviation from the mean."""
    for k in range(actual.shape[0]):
        a, m = actual[k], model[k]
        count, total = 0, 0.0
        for i in range(a.size):
            if mask[i] and not (math.isnan(a[i]) or math.isnan(m[i])):
                count += 1
                total += a[i]
        out[k, :] = np.nan
        out[k, 2] = count
        if count == 0:
            continue
        mean = total / count
        err2 = a2 = dev2 = 0.0
        for i in range(a.size):
            if mask[i] and not (math.isnan(a[i]) or math.isnan(m[i])):
                err2 += (a[i] - m[i]) * (a[i] - m[i])
                a2 += a[i] * a[i]
                dev2 += (a[i] - mean) * (a[i] - mean)
        rms_err = math.sqrt(err2 / count)
        if a2 > 0.0:
            out[k, 0] = rms_err / math.sqrt(a2 / count)
        if dev2 > 0.0:
            out[k, 1] = rms_err / math.sqrt(dev2 / count)
