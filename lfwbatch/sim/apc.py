"""Amplitude and phase control (thesis 4.2.2, eqs 2-5): an on-line LMS inverse model.

The APC keeps two weights (w0, w1) of an inverse model of the PID-controlled axis and
applies them to the position command: r(t) = w0*c(t) + w1*c(t-T), T a quarter period of the
set frequency. The weights are adapted by normalised LMS on the error of eq (2),
e = r(t) - (w0*y(t) + w1*y(t-T)), i.e. from the axis's own input r and output y, so at
convergence the weights invert the axis (eq 4) and y follows the command (eq 5).
Initial weights come from the sheet's R and phi_r (Table 4): R*sin(wt + phi_r) =
w0*sin(wt) + w1*sin(wt - pi/2) with w0 = R*cos(phi_r), w1 = -R*sin(phi_r).

The NLMS step per controller sample is mu = 2*rate/fs: with a rotating two-dimensional
regressor the error projects onto it half of the time on average, so the weights converge
about as exp(-rate*t) (sheet: apc_adaptation_rate).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from lfwbatch.sim import params as P


def initial_weights(p: np.ndarray) -> tuple[float, float]:
    """(w0, w1) from the sheet's APC gain R and phase phi_r [rad]."""
    r, phi = p[P.APC_GAIN], p[P.APC_PHASE_RAD]
    return r * math.cos(phi), -r * math.sin(phi)


@nb.njit(cache=True, inline="always")
def delayed(history: np.ndarray, head: int, lag: float) -> float:
    """Value ``lag`` samples ago (linear interpolation) from a ring buffer whose newest
    sample is at index ``head``."""
    n = history.shape[0]
    k = int(lag)
    frac = lag - k
    a = history[(head - k) % n]
    b = history[(head - k - 1) % n]
    return a + frac * (b - a)


@nb.njit(cache=True, inline="always")
def apc_step(
    w0: float,
    w1: float,
    cmd: float,
    cmd_q: float,
    y: float,
    y_q: float,
    adapt: bool,
    p: np.ndarray,
) -> tuple[float, float, float]:
    """One controller sample: the PID reference r = w0*c + w1*c_q, then (if ``adapt``) one
    NLMS step on eq (2)'s error e = r - (w0*y + w1*y_q). Returns (w0, w1, r)."""
    r = w0 * cmd + w1 * cmd_q
    if adapt:
        e = r - (w0 * y + w1 * y_q)
        mu = 2.0 * p[P.APC_RATE_1_S] / p[P.CTRL_RATE_HZ]
        g = mu * e / (y * y + y_q * y_q + p[P.APC_REG_M2])
        w0 += g * y
        w1 += g * y_q
    return w0, w1, r
