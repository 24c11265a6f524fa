"""Step-response figures of a transient (thesis 2.3.6): rise time, settling time, overshoot.

The definitions follow python-control's ``step_info`` with ``RiseTimeLimits=(0.1, 0.9)``
and ``SettlingTimeThreshold=0.05``, generalised to a step that starts from a non-zero
value: the response is normalised as ``z = (y − y_initial) / (y_final − y_initial)`` with
``y_initial`` the first and ``y_final`` the last valid sample, and ``t[0]`` is the instant
of the step. Times are read at samples (no interpolation), as ``step_info`` does. NaN
samples are left out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from lfwbatch.errors import LfwError
from lfwbatch.metrics._arrays import as_signal

RISE_LIMITS: tuple[float, float] = (0.1, 0.9)
SETTLING_BAND = 0.05


@dataclass(frozen=True)
class StepMetrics:
    """Figures of one step response.

    ``rise_time_s`` [s] from 10 % to 90 % of the step; ``settling_time_s`` [s] from ``t[0]``
    until the response stays within ±5 % of the step about the final value;
    ``overshoot_pct`` [%] of the step beyond the final value; ``peak_time_s`` [s] from
    ``t[0]`` to the largest excursion; ``initial_value`` and ``final_value`` in the
    signal's unit. NaN where the response never gets there (or there is no step).
    """

    rise_time_s: float
    settling_time_s: float
    overshoot_pct: float
    peak_time_s: float
    initial_value: float
    final_value: float


def step_metrics(
    t: ArrayLike,
    y: ArrayLike,
    rise_limits: tuple[float, float] = RISE_LIMITS,
    settling_band: float = SETTLING_BAND,
) -> StepMetrics:
    """Rise time, settling time and overshoot of the response ``y`` sampled at times ``t`` [s]."""
    t_arr, y_arr = as_signal(t, "t"), as_signal(y, "y")
    if t_arr.shape != y_arr.shape:
        raise LfwError(
            f"t and y must have the same number of samples, got {t_arr.size} and {y_arr.size}"
        )
    lo, hi = rise_limits
    if not 0.0 <= lo < hi <= 1.0:
        raise LfwError(f"rise_limits must satisfy 0 <= low < high <= 1, got {rise_limits!r}")
    if not 0.0 < settling_band < 1.0:
        raise LfwError(f"settling_band must lie between 0 and 1, got {settling_band!r}")
    valid = ~(np.isnan(t_arr) | np.isnan(y_arr))
    tv, yv = t_arr[valid], y_arr[valid]
    nan = math.nan
    if tv.size < 2:
        return StepMetrics(nan, nan, nan, nan, nan, nan)
    t_start = t_arr[0] if not math.isnan(t_arr[0]) else tv[0]
    y0, yf = float(yv[0]), float(yv[-1])
    if yf == y0:
        return StepMetrics(nan, nan, nan, nan, y0, yf)
    z = (yv - y0) / (yf - y0)
    rise = nan
    above_lo, above_hi = np.flatnonzero(z >= lo), np.flatnonzero(z >= hi)
    if above_lo.size and above_hi.size:
        rise = float(tv[above_hi[0]] - tv[above_lo[0]])
    outside = np.flatnonzero(np.abs(z - 1.0) >= settling_band)
    settled = 0 if outside.size == 0 else outside[-1] + 1
    settling = float(tv[settled] - t_start) if settled < tv.size else nan
    k_peak = int(np.argmax(z))
    overshoot = max(0.0, 100.0 * (float(z[k_peak]) - 1.0))
    return StepMetrics(
        rise_time_s=rise,
        settling_time_s=settling,
        overshoot_pct=overshoot,
        peak_time_s=float(tv[k_peak] - t_start),
        initial_value=y0,
        final_value=yf,
    )
