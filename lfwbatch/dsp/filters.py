"""Butterworth high-pass sections and zero-phase filtering, as ``scipy.signal.butter`` and
``scipy.signal.sosfiltfilt``."""

from __future__ import annotations

import numpy as np

from lfwbatch.sim.numba_cache import numba_module

nb = numba_module()


def butter_highpass(order: int, corner_hz: float, sample_rate_hz: float) -> np.ndarray:
    """Digital Butterworth high-pass as second-order sections (rows ``b0 b1 b2 1 a1 a2``).

    The analog prototype's poles, mapped to a high-pass at the pre-warped corner and through
    the bilinear transform, as ``scipy.signal.butter(order, corner_hz, "highpass",
    fs=sample_rate_hz, output="sos")``; each section holds a conjugate pole pair (the real
    pole of an odd order alone) and a double zero at z = 1, the gain in the first.
    """
    fs2 = 2.0 * sample_rate_hz
    warped = fs2 * np.tan(np.pi * corner_hz / sample_rate_hz)
    m = np.arange(-order + 1, order, 2)
    analog = warped / -np.exp(1j * np.pi * m / (2 * order))  # high-pass poles, zeros at s = 0
    gain = np.real(fs2**order / np.prod(fs2 - analog))  # bilinear transform's gain
    poles = (fs2 + analog) / (fs2 - analog)
    upper = sorted((p for p in poles if p.imag > 1e-12), key=lambda p: abs(p))
    real = [p.real for p in poles if abs(p.imag) <= 1e-12]
    sections = [[1.0, -2.0, 1.0, 1.0, -2.0 * p.real, abs(p) ** 2] for p in upper]
    sections += [[1.0, -1.0, 0.0, 1.0, -r, 0.0] for r in real]
    sos = np.array(sections, dtype=np.float64)
    sos[0, :3] *= gain
    return sos


@nb.njit(cache=True)
def _sosfilt(sos: np.ndarray, x: np.ndarray, zi: np.ndarray) -> np.ndarray:
    """Cascade of direct-form-II-transposed sections from the states ``zi`` (n_sections, 2)."""
    y = x.copy()
    for s in range(sos.shape[0]):
        b0, b1, b2, a1, a2 = sos[s, 0], sos[s, 1], sos[s, 2], sos[s, 4], sos[s, 5]
        z0, z1 = zi[s, 0], zi[s, 1]
        for i in range(y.size):
            xi = y[i]
            yi = b0 * xi + z0
            z0 = b1 * xi - a1 * yi + z1
            z1 = b2 * xi - a2 * yi
            y[i] = yi
    return y


def _steady_states(sos: np.ndarray) -> np.ndarray:
    """Each section's states for a unit step in steady state (``scipy.signal.sosfilt_zi``)."""
    zi = np.zeros((sos.shape[0], 2))
    scale = 1.0
    for s, (b0, b1, b2, _, a1, a2) in enumerate(sos):
        i_minus_a = np.array([[1.0 + a1, -1.0], [a2, 1.0]])
        zi[s] = scale * np.linalg.solve(i_minus_a, [b1 - a1 * b0, b2 - a2 * b0])
        scale *= (b0 + b1 + b2) / (1.0 + a1 + a2)
    return zi


def pad_length(sos: np.ndarray) -> int:
    """Samples of odd extension :func:`sosfiltfilt` adds at each end (scipy's default)."""
    taps = 2 * len(sos) + 1 - min(int((sos[:, 2] == 0).sum()), int((sos[:, 5] == 0).sum()))
    return 3 * taps


def sosfiltfilt(sos: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Zero-phase filtering forward then backward, as ``scipy.signal.sosfiltfilt(sos, x)``:
    odd extension of :func:`pad_length` samples, each pass started in steady state."""
    x = np.asarray(x, dtype=np.float64)
    n = pad_length(sos)
    if x.size <= n:
        raise ValueError(f"sosfiltfilt needs more than {n} samples, got {x.size}")
    ext = np.concatenate((2 * x[0] - x[n:0:-1], x, 2 * x[-1] - x[-2 : -n - 2 : -1]))
    zi = _steady_states(sos)
    y = _sosfilt(sos, ext, zi * ext[0])
    y = _sosfilt(sos, y[::-1].copy(), zi * y[-1])[::-1]
    return y[n:-n].copy()
