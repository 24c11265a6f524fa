"""Butterworth high-pass sections and zero-phase filtering, as ``scipy.signal.butter`` and
``scipy.signal.sosfiltfilt``."""

from __future__ import annotations

from functools import lru_cache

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
    """Cascade of direct-form-II-transposed sections from the states ``zi`` (n_sections, 2).

    Every section takes its sample in one pass (sample loop outside): each section's
    recursion is a chain of dependent multiply-adds, and the sections' chains then overlap
    in the processor; the arithmetic per section and sample is the same as one section
    after the other, so the result is bit for bit the same."""
    n_sec = sos.shape[0]
    z = zi.copy()
    y = np.empty_like(x)
    for i in range(x.size):
        v = x[i]
        for s in range(n_sec):
            out = sos[s, 0] * v + z[s, 0]
            z[s, 0] = sos[s, 1] * v - sos[s, 4] * out + z[s, 1]
            z[s, 1] = sos[s, 2] * v - sos[s, 5] * out
            v = out
        y[i] = v
    return y


@lru_cache(maxsize=32)
def _steady_states_of(sos_bytes: bytes, n_sections: int) -> np.ndarray:
    """Each section's states for a unit step in steady state (``scipy.signal.sosfilt_zi``)."""
    sos = np.frombuffer(sos_bytes, dtype=np.float64).reshape(n_sections, 6)
    zi = np.zeros((n_sections, 2))
    scale = 1.0
    for s, (b0, b1, b2, _, a1, a2) in enumerate(sos):
        i_minus_a = np.array([[1.0 + a1, -1.0], [a2, 1.0]])
        zi[s] = scale * np.linalg.solve(i_minus_a, [b1 - a1 * b0, b2 - a2 * b0])
        scale *= (b0 + b1 + b2) / (1.0 + a1 + a2)
    zi.flags.writeable = False
    return zi


def _steady_states(sos: np.ndarray) -> np.ndarray:
    """:func:`_steady_states_of` of ``sos`` (kept per filter: a weld filters 15 residuals
    with one)."""
    sos = np.ascontiguousarray(sos, dtype=np.float64)
    return _steady_states_of(sos.tobytes(), sos.shape[0])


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
