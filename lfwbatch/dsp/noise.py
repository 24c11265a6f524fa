"""The white noise of a recording, measured on the recording itself.

Where the machine is still (no oscillation: contact and forging) a channel is a slowly
varying value plus its sensor's noise and quantisation. The second difference
d[k] = x[k+1] - 2 x[k] + x[k-1] removes any level and linear trend and leaves white noise
of variance sigma^2 (1 + 4 + 1), so sigma = rms(d) / sqrt(6). Quantisation is counted with
the noise it rides on (LSB^2/12 of variance when the noise spans several steps), which is
what the recording's residual carries; what the still machine itself moves adds to the
estimate, so it errs high, never low.
"""

from __future__ import annotations

import numpy as np

#: Fewest second differences a measurement needs.
MIN_DIFFERENCES = 64


def white_noise_rms(x: np.ndarray, where: np.ndarray) -> float | None:
    """The rms white noise [unit of ``x``] of ``x`` over the samples ``where`` is true
    (a second difference counts when all three of its samples are there and finite), or
    None when fewer than :data:`MIN_DIFFERENCES` count."""
    x = np.asarray(x, dtype=np.float64)
    ok = np.asarray(where, dtype=bool) & np.isfinite(x)
    use = ok[:-2] & ok[1:-1] & ok[2:]
    if int(use.sum()) < MIN_DIFFERENCES:
        return None
    d = x[2:][use] - 2.0 * x[1:-1][use] + x[:-2][use]
    return float(np.sqrt(np.mean(d * d) / 6.0))
