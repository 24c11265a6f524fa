"""The quadrature of a signal: the imaginary part of its analytic signal (Hilbert transform).

``scipy.signal.hilbert`` by numpy's FFT: the spectrum's negative frequencies are zeroed and
its positive ones doubled (DC and, for an even length, Nyquist kept), and the inverse FFT's
imaginary part is the transform. Here so that the per-weld prediction does not import
scipy.signal (about 0.8 s of CPU per process).
"""

from __future__ import annotations

import numpy as np


def quadrature(x: np.ndarray) -> np.ndarray:
    """The Hilbert transform of the real samples ``x`` [unit of x], as
    ``numpy.imag(scipy.signal.hilbert(x))``."""
    x = np.asarray(x, dtype=np.float64)
    n = x.size
    h = np.zeros(n)
    if n:
        h[0] = 1.0
        h[1 : (n + 1) // 2] = 2.0
        if n % 2 == 0:
            h[n // 2] = 1.0
    return np.imag(np.fft.ifft(np.fft.fft(x) * h))
