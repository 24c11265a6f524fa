"""The natural cubic spline, as ``scipy.interpolate.CubicSpline(bc_type="natural")``."""

from __future__ import annotations

import numpy as np

from lfwbatch.sim.numba_cache import numba_module

nb = numba_module()


def natural_cubic_spline(t: np.ndarray, y: np.ndarray, at: np.ndarray) -> np.ndarray:
    """The natural cubic spline through ``(t, y)`` (zero second derivative at both ends)
    at the times ``at``, extrapolated with the end pieces, as
    ``scipy.interpolate.CubicSpline(t, y, bc_type="natural")(at)``."""
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    return _spline_at(t, y, _second_derivatives(t, y), np.asarray(at, dtype=np.float64))


@nb.njit(cache=True)
def _second_derivatives(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The spline's second derivatives at the knots: the tridiagonal system (Thomas)."""
    n = t.size
    m = np.zeros(n)
    if n < 3:
        return m
    h = np.diff(t)
    diag = np.empty(n - 2)
    rhs = np.empty(n - 2)
    for i in range(n - 2):
        diag[i] = 2.0 * (h[i] + h[i + 1])
        rhs[i] = 6.0 * ((y[i + 2] - y[i + 1]) / h[i + 1] - (y[i + 1] - y[i]) / h[i])
    for i in range(1, n - 2):  # forward elimination; the off-diagonals are h[i]
        w = h[i] / diag[i - 1]
        diag[i] -= w * h[i]
        rhs[i] -= w * rhs[i - 1]
    m[n - 2] = rhs[n - 3] / diag[n - 3]
    for i in range(n - 4, -1, -1):
        m[i + 1] = (rhs[i] - h[i + 1] * m[i + 2]) / diag[i]
    return m


@nb.njit(cache=True)
def _spline_at(t: np.ndarray, y: np.ndarray, m: np.ndarray, at: np.ndarray) -> np.ndarray:
    out = np.empty(at.size)
    k = np.searchsorted(t, at, side="right") - 1
    for j in range(at.size):
        i = min(max(k[j], 0), t.size - 2)
        h = t[i + 1] - t[i]
        a, b = t[i + 1] - at[j], at[j] - t[i]
        out[j] = (
            m[i] * a**3 / (6.0 * h) + m[i + 1] * b**3 / (6.0 * h)
            + (y[i] / h - m[i] * h / 6.0) * a + (y[i + 1] / h - m[i + 1] * h / 6.0) * b
        )  # fmt: skip
    return out
