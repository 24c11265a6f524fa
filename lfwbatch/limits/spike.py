"""The spike detector's signal (thesis 6.3.4): differentiated residual through a high-pass.

A short spike hides in a residual that is large at the weld frequency: its level stays
under a limit learnt from that oscillation. Differentiating the residual and high-passing
it at 100 Hz attenuates the oscillation and passes the spike's steep edges; this signal
then gets its own envelope, built exactly as the level envelope.

Filter choice: Butterworth high-pass as second-order sections, run forward and backward
(:mod:`lfwbatch.dsp.filters`, scipy's ``sosfiltfilt`` without its import cost). The analysis is offline over a whole recording, so the
zero-phase filter costs nothing and keeps the spike where it happened in time: its trip
time is the spike's time, and its envelope lines up with the level envelope on the
aligned time base. A causal ``sosfilt`` would delay the spike by the filter's group delay
(several ms at 100 Hz) and smear it. Running the filter twice squares its magnitude
response: order 4 gives about -48 dB at 50 Hz, -36 dB at 60 Hz and -6 dB at the corner.

Lost samples (NaN: lost in the recording, or unjudged near a ``--repair`` fill) are bridged
by a straight line, which meets the residual in a kink: a step in the derivative, whose
filtered response spreads both ways. The signal is 0 within :func:`reach_samples` of them.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from lfwbatch.dsp.filters import butter_highpass, pad_length, sosfiltfilt
from lfwbatch.dsp.masks import widen
from lfwbatch.errors import LimitsError

#: Fraction of its peak [1] below which the high-pass's forward-backward step response
#: counts as died away (-60 dB): a kink in a 50 Hz residual then leaves about a tenth of
#: that residual's own spike signal (passed at -48 dB).
REACH_FRACTION = 1e-3


@lru_cache(maxsize=32)
def reach_samples(order: int, corner_hz: float, sample_rate_hz: float) -> int:
    """Samples either side of a step in the derivative beyond which the forward-backward
    high-pass (``corner_hz`` [Hz] at ``sample_rate_hz`` [Hz]) answers it below
    :data:`REACH_FRACTION` of its peak: order 4 at 100 Hz, 23-26 ms at 1024-8192 Hz."""
    half = int(np.ceil(50.0 * sample_rate_hz / corner_hz))  # 50 corner periods each side
    step = np.zeros(2 * half)
    step[half:] = 1.0
    y = np.abs(sosfiltfilt(_highpass(order, corner_hz, sample_rate_hz), step))
    above = np.flatnonzero(y >= REACH_FRACTION * y.max())
    return int(max(above[-1] - half, half - 1 - above[0]))


@lru_cache(maxsize=32)
def _highpass(order: int, corner_hz: float, sample_rate_hz: float) -> np.ndarray:
    if not 0 < corner_hz < sample_rate_hz / 2:
        raise LimitsError(
            f"spike high-pass corner {corner_hz} Hz must lie below the Nyquist frequency "
            f"{sample_rate_hz / 2} Hz of this recording; lower spike_highpass_hz"
        )
    return butter_highpass(order, corner_hz, sample_rate_hz)


def spike_signal(
    residual: np.ndarray, sample_rate_hz: float, corner_hz: float = 100.0, order: int = 4
) -> np.ndarray:
    """|high-pass(d r / dt)| [residual unit / s] of a residual sampled at ``sample_rate_hz`` [Hz].

    The derivative is the central difference (as ``np.gradient``; at the two end samples
    the neighbouring one). NaN samples (lost data) are bridged by linear interpolation before
    filtering; the result is 0 at them and within :func:`reach_samples` of them, so neither
    they nor the bridge's kinks ever trip.
    """
    r = np.asarray(residual, dtype=np.float64)
    if r.ndim != 1:
        raise LimitsError(f"spike detector needs a 1-D residual, got shape {r.shape}")
    lost = ~np.isfinite(r)
    if lost.all():
        return np.zeros_like(r)
    if lost.any():
        idx = np.arange(r.size)
        r = r.copy()
        r[lost] = np.interp(idx[lost], idx[~lost], r[~lost])
    sos = _highpass(int(order), float(corner_hz), float(sample_rate_hz))
    padlen = pad_length(sos)
    if r.size <= padlen:
        raise LimitsError(f"spike detector needs more than {padlen} samples, got {r.size}")
    derivative = np.empty_like(r)  # np.gradient's central difference, its arithmetic
    derivative[1:-1] = (r[2:] - r[:-2]) / (2.0 * (1.0 / sample_rate_hz))
    # one-sided differences at the ends carry twice the noise of the central ones
    derivative[0], derivative[-1] = derivative[1], derivative[-2]
    out = np.abs(sosfiltfilt(sos, derivative))
    if lost.any():
        reach = reach_samples(int(order), float(corner_hz), float(sample_rate_hz))
        out[widen(lost, reach, reach)] = 0.0
    return out
