"""Forward/reverse adaptive residual-limit capture (thesis Appendix 6, figure 114).

The thesis captures |r| with a peak-hold in the forward direction, again in the reverse
direction, and combines the two pointwise by maximum: the limit then rises *before* a
peak (reverse capture) as well as after it (forward capture), and falls again between
peaks. A plain running maximum would only ever grow.

The forward capture here is a peak-hold that keeps a peak for ``hold_s`` and then lets it
decay exponentially with time constant ``decay_s``::

    y(t) = max over s <= t of |r(s)| * g(t - s),   g(tau) = 1 for tau <= hold,
                                                   g(tau) = exp(-(tau - hold) / decay) after

The maximum over a flat window followed by an exponential decay factors exactly into two
O(n) steps: a trailing running maximum over the hold window (:func:`lfwbatch.dsp.running_max`), then the
decaying peak detector ``y[k] = max(m[k], a * y[k-1])``, which in log scale is a
cumulative maximum (``log y[k] = max_j (log m[j] + c j) - c k`` with ``c = dt / decay``)
and so vectorises. The reverse capture is the same on the time-reversed signal; the
combined limit is therefore exactly symmetric in time.
"""

from __future__ import annotations

import numpy as np

from lfwbatch.dsp.running import running_max
from lfwbatch.errors import LimitsError

#: Values below this [signal unit] count as zero (the log-scale floor).
_FLOOR = 1e-290


def forward_capture(
    magnitude: np.ndarray, sample_rate_hz: float, hold_s: float, decay_s: float
) -> np.ndarray:
    """Forward peak-hold-then-decay capture of a non-negative signal (same unit).

    ``magnitude`` is |r| (NaN counts as 0), ``sample_rate_hz`` [Hz], ``hold_s`` [s] the hold
    time of a peak, ``decay_s`` [s] the exponential decay time constant after the hold.
    """
    x = _as_magnitude(magnitude)
    if x.size == 0:
        return x.copy()
    if not (sample_rate_hz > 0 and decay_s > 0 and hold_s >= 0):
        raise LimitsError(
            f"envelope needs sample_rate_hz > 0, decay_s > 0 and hold_s >= 0; "
            f"got {sample_rate_hz}, {decay_s}, {hold_s}"
        )
    hold_n = int(round(hold_s * sample_rate_hz))
    width = hold_n + 1
    held = running_max(x, width, before=hold_n, fill=0.0)  # trailing window [k - hold_n, k]
    c = 1.0 / (sample_rate_hz * decay_s)  # log decay per sample
    k = np.arange(x.size, dtype=np.float64) * c
    log_held = np.log(np.maximum(held, _FLOOR))
    out = np.exp(np.maximum.accumulate(log_held + k) - k)
    out[out <= 2.0 * _FLOOR] = 0.0  # what decayed from nothing is nothing
    # y[k] >= m[k] exactly (the j = k term); the log/exp round trip may lose an ulp
    return np.maximum(out, held)


def envelope(
    magnitude: np.ndarray, sample_rate_hz: float, hold_s: float, decay_s: float
) -> np.ndarray:
    """Forward and reverse capture of |r| combined by maximum (the thesis's residual limit).

    Same arguments and unit as :func:`forward_capture`.
    """
    x = _as_magnitude(magnitude)
    forward = forward_capture(x, sample_rate_hz, hold_s, decay_s)
    reverse = forward_capture(x[::-1], sample_rate_hz, hold_s, decay_s)[::-1]
    return np.maximum(forward, reverse)


def _as_magnitude(values: np.ndarray) -> np.ndarray:
    x = np.abs(np.asarray(values, dtype=np.float64))
    if x.ndim != 1:
        raise LimitsError(f"envelope needs a 1-D signal, got shape {x.shape}")
    return np.nan_to_num(x, nan=0.0, posinf=np.finfo(np.float64).max)
