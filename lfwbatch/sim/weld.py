"""Weld interface force (thesis 4.2.5.1, eq 37, Appendix 1) and guide friction (eq 44).

``weldfric`` of Appendix 1 keeps its amplitude tracker in Matlab globals; here the tracker
is explicit state (:func:`track_amplitude`, updated every controller sample as the sheet
says) and the friction law is a pure function of velocity, tracked amplitude and forge force.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from lfwbatch.sim import params as P


@nb.njit(cache=True, inline="always")
def weld_friction_coefficient(v: float, x_max: float, p: np.ndarray) -> float:
    """mu(v, A) of Appendix 1 (odd in v): linear through the origin up to mu_max at v1, then
    falling with slope m2 to a floor. v [m/s], x_max tracked amplitude [m]."""
    v1 = p[P.MU_V0] + (x_max / p[P.AMP_SET_M]) * p[P.MU_V1_SLOPE]
    m1 = p[P.MU_MAX] / v1
    m2 = p[P.MU_FALLING]
    floor = p[P.MU_FLOOR]
    if v < -v1:
        mu = (m2 - m1) * v1 + m2 * v
        return mu if mu < -floor else -floor
    if v <= v1:
        return m1 * v
    mu = (m1 - m2) * v1 + m2 * v
    return mu if mu > floor else floor


@nb.njit(cache=True, inline="always")
def external_load(
    v: float, x_max: float, forge_force: float, resonator_load: float, p: np.ndarray
) -> float:
    """F = F_weld + F_resonator + F_friction, eq (45) [N]; F_friction = F_c*tanh(v/v_s), eq (44)."""
    f_weld = weld_friction_coefficient(v, x_max, p) * forge_force
    f_fric = p[P.FRIC_C_N] * np.tanh(v / p[P.FRIC_VSCALE])
    return f_weld + resonator_load + f_fric


@nb.njit(cache=True)
def track_amplitude(
    x: float, x_old: float, climbing: bool, peak: float, x_max: float, threshold: float
) -> tuple[float, bool, float, float]:
    """Appendix 1's displacement-amplitude tracker with hysteresis ``threshold`` [m].

    Returns the new (x_old, climbing, peak, x_max); x_max is the last positive peak.

    Departure from Appendix 1: ``weldfric`` stores x_old, which only moves in steps of at
    least the threshold, so its x_max lies anywhere up to 0.05 mm below the true peak. Two
    runs that differ by a few newtons of forge force then pick x_max a whole step apart;
    v1 and mu jump by about 3 % and F_weld by about 2 kN for one cycle, a residual that is
    numerical, not physical. Here the hysteresis still decides when a peak has passed, but
    x_max takes the true running maximum of the climb.
    """
    if x >= x_old + threshold:
        if not climbing:
            peak = x
        return x, True, max(peak, x), x_max
    if climbing:
        peak = max(peak, x)
    if x < x_old - threshold:
        if climbing:
            return x, False, peak, peak
        return x, False, peak, x_max
    return x_old, climbing, peak, x_max
