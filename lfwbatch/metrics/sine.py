"""Amplitude ratio, phase difference and frequency of a model against a recording.

Thesis 5.2.2 item 2 and Appendix 3: the amplitude ratio (AR) is the model's amplitude
over the recording's at the fundamental, the phase difference (PD) is model − actual,
and each signal's frequency is reported so that a frequency error shows.

Two methods:

- ``"fit"`` (default): a least-squares sine fit ``x ≈ a·cos ωt + b·sin ωt + c`` at the
  fundamental. The frequency of each signal is found by a four-parameter (IEEE 1057)
  Gauss-Newton fit seeded from ``f0`` or from the windowed, zero-padded spectrum's peak,
  so it does not depend on where an FFT bin falls; AR and PD come from both signals
  fitted at one common frequency (``f0`` when given, else the recording's frequency).
- ``"fft"``: the thesis's Appendix 3 method: bias removed, each signal's FFT peak
  magnitude and angle; frequencies from the zero-padded (next power of two) spectrum's
  peak. Where ``f0`` is given both signals are read at the bin nearest ``f0``. Unlike
  the thesis's ``freq`` function, the bias is removed before the frequency is read
  (otherwise a pressure on a large mean reports 0 Hz).

NaN samples (lost samples) are left out of the fit; for ``"fft"`` they are set to the
signal's mean, so they add nothing to the spectrum. A segment with fewer than
``MIN_SAMPLES`` valid samples, or a recording without oscillation, gives NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from lfwbatch.errors import LfwError
from lfwbatch.metrics import _sinefit
from lfwbatch.metrics._arrays import paired
from lfwbatch.metrics._sinefit import ZERO_AMPLITUDE

METHODS: tuple[str, ...] = ("fit", "fft")
#: Fewest valid samples a segment needs for AR, PD and frequencies.
MIN_SAMPLES = 8


@dataclass(frozen=True)
class AmplitudePhase:
    """AR and PD of model against actual at the fundamental.

    ``amplitude_ratio`` [1] model amplitude / actual amplitude; ``phase_difference_deg``
    [deg] model phase − actual phase wrapped to [−180, 180); ``frequency_actual_hz`` and
    ``frequency_model_hz`` [Hz] each signal's own fundamental frequency.
    """

    amplitude_ratio: float
    phase_difference_deg: float
    frequency_actual_hz: float
    frequency_model_hz: float


_NAN = AmplitudePhase(math.nan, math.nan, math.nan, math.nan)


def wrap_deg(angle_deg: float) -> float:
    """An angle [deg] wrapped to [−180, 180)."""
    return float((angle_deg + 180.0) % 360.0 - 180.0)


def amplitude_phase(
    actual: ArrayLike,
    model: ArrayLike,
    fs: float,
    f0: float | None = None,
    method: str = "fit",
) -> AmplitudePhase:
    """AR, PD and frequencies of ``model`` against ``actual`` sampled at ``fs`` [Hz].

    ``f0`` [Hz], when given, is the fundamental (the weld's oscillation frequency set
    point): AR and PD are taken there and the frequency searches start there.
    ``method`` is ``"fit"`` (exact between FFT bins) or ``"fft"`` (thesis Appendix 3).
    """
    _check(fs, f0, method)
    a, m, valid = paired(actual, model)
    if np.count_nonzero(valid) < MIN_SAMPLES:
        return _NAN
    if method == "fit":
        return _by_fit([(a, m)], valid, fs, f0)[0]
    return _by_fft(a, m, valid, fs, f0)


def amplitude_phase_many(
    pairs: list[tuple[ArrayLike, ArrayLike]], fs: float, f0: float | None = None
) -> list[AmplitudePhase]:
    """:func:`amplitude_phase` (method ``"fit"``) of each (actual, model) pair: the pairs
    with one pattern of valid samples (all the signals of a phase, as a rule) are fitted
    together, each with its own Gauss-Newton iterations, in one set of array operations."""
    _check(fs, f0, "fit")
    out: list[AmplitudePhase] = [_NAN] * len(pairs)
    groups: dict[tuple[int, bytes], tuple[np.ndarray, list[int]]] = {}
    arrays = [paired(a, m) for a, m in pairs]
    for k, (_, _, valid) in enumerate(arrays):
        if np.count_nonzero(valid) >= MIN_SAMPLES:
            key = (valid.size, np.packbits(valid).tobytes())
            groups.setdefault(key, (valid, []))[1].append(k)
    for valid, members in groups.values():
        fits = _by_fit([arrays[k][:2] for k in members], valid, fs, f0)
        for k, fit in zip(members, fits, strict=True):
            out[k] = fit
    return out


def _check(fs: float, f0: float | None, method: str) -> None:
    if not (math.isfinite(fs) and fs > 0.0):
        raise LfwError(f"sample rate fs must be a positive number of Hz, got {fs!r}")
    if f0 is not None and not (math.isfinite(f0) and 0.0 < f0 < fs / 2.0):
        raise LfwError(
            f"fundamental f0 must lie between 0 and the Nyquist frequency {fs / 2.0:g} Hz, "
            f"got {f0!r}"
        )
    if method not in METHODS:
        raise LfwError(f"unknown amplitude_phase method {method!r}; use one of {METHODS}")


# --- least-squares sine fit ---------------------------------------------------------------


def _by_fit(
    pairs: list[tuple[np.ndarray, np.ndarray]], valid: np.ndarray, fs: float, f0: float | None
) -> list[AmplitudePhase]:
    """AR, PD and frequencies of each (actual, model) pair, all valid where ``valid`` is."""
    idx = np.flatnonzero(valid)
    t = (idx - 0.5 * (idx[0] + idx[-1])) / fs  # centred time [s]: better conditioned
    uniform = idx[-1] - idx[0] + 1 == idx.size  # no gap: a uniform grid
    step = 1.0 / fs if uniform else 0.0
    take = slice(idx[0], idx[-1] + 1) if uniform else idx
    x = np.stack([v[take] for pair in pairs for v in pair])  # actual, model, actual, ...
    x -= np.mean(x, axis=1, keepdims=True)  # offsets kept small
    span = fs / (idx[-1] - idx[0] + 1)  # one bin of the segment's resolution [Hz]
    if f0 is None:
        seeds = np.array([_spectral_peak(v, valid, fs) for pair in pairs for v in pair])
    else:
        seeds = np.full(x.shape[0], f0)
    freqs = _refine(t, x, seeds, span, step)
    f_fits = freqs[0::2] if f0 is None else np.full(len(pairs), f0)
    coefs, _ = _linear_fits(t, x, np.repeat(f_fits, 2), step)  # (rows, 3)
    out = []
    for k in range(len(pairs)):
        xa, freq_a, freq_m = x[2 * k], float(freqs[2 * k]), float(freqs[2 * k + 1])
        if not math.isfinite(f_fits[k]):
            out.append(AmplitudePhase(math.nan, math.nan, freq_a, freq_m))
            continue
        coef = coefs[2 * k : 2 * k + 2]
        amp = np.hypot(coef[:, 0], coef[:, 1])
        phase = np.arctan2(-coef[:, 1], coef[:, 0])  # x = A·cos(ωt + φ): a = A cos φ, b = −A sin φ
        if amp[0] <= ZERO_AMPLITUDE * np.max(np.abs(xa)) or amp[0] == 0.0:
            out.append(AmplitudePhase(math.nan, math.nan, freq_a, freq_m))
            continue
        out.append(
            AmplitudePhase(
                amplitude_ratio=float(amp[1] / amp[0]),
                phase_difference_deg=wrap_deg(math.degrees(phase[1] - phase[0])),
                frequency_actual_hz=freq_a,
                frequency_model_hz=freq_m,
            )
        )
    return out


def _linear_fits(
    t: np.ndarray, x: np.ndarray, f_hz: np.ndarray, step: float, with_rss: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """(coefficients (a, b, c) of ``a·cos ωt + b·sin ωt + c`` per row of ``x`` at its own
    frequency ``f_hz[k]`` [Hz], rows × 3; residual sums of squares [x²] if ``with_rss``,
    else empty), NaN where the frequency is not finite or the fit singular; ``step`` [s]
    as :mod:`._sinefit`."""
    coefs, rss = np.empty((x.shape[0], 3)), np.empty(x.shape[0] if with_rss else 0)
    _sinefit.linear_fits(t, x, np.asarray(f_hz, dtype=np.float64), step, coefs, rss)
    return coefs, rss


def _gauss_newton(
    t: np.ndarray, x: np.ndarray, start_hz: np.ndarray, seed_hz: np.ndarray, span_hz: float,
    step: float,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """(frequency [Hz; NaN where it fails], Gauss-Newton iterations) of each row of ``x``
    from ``start_hz``: :func:`lfwbatch.metrics._sinefit.gauss_newton`."""
    freq, iterations = np.empty(x.shape[0]), np.empty(x.shape[0], dtype=np.int64)
    _sinefit.gauss_newton(
        t, np.ascontiguousarray(x), np.asarray(start_hz, dtype=np.float64),
        np.asarray(seed_hz, dtype=np.float64), span_hz, step, freq, iterations,
    )  # fmt: skip
    return freq, iterations


def _refine(
    t: np.ndarray, x: np.ndarray, seeds: np.ndarray, span_hz: float, step: float
) -> np.ndarray:
    """The frequency [Hz] of the sine that best fits each row of ``x`` at times ``t`` [s], near
    its seed in ``seeds`` [Hz].

    Four-parameter Gauss-Newton (IEEE 1057) from the seed, until the step is below 1e-10
    of ``span_hz`` (one bin) or 1e-3 of the estimate's standard error; if it leaves
    ``seed ± span_hz`` or does not converge, a bounded Brent search over that interval on
    the three-parameter residual, then Gauss-Newton again from there. NaN when a row has no
    oscillation there. ``step`` [s]: the spacing
    when ``t`` is a uniform grid (faster sines), else 0.
    """
    out = np.full(seeds.shape, np.nan)
    ok = np.flatnonzero(np.isfinite(seeds) & (seeds > 0.0))
    rows = x if ok.size == len(x) else x[ok]  # no copy when every seed is usable
    out[ok] = _gauss_newton(t, rows, seeds[ok], seeds[ok], span_hz, step)[0]
    for k in ok[np.isnan(out[ok])]:  # the fallback, seldom needed
        from scipy.optimize import minimize_scalar

        seed = float(seeds[k])
        lo, hi = max(seed - span_hz, 0.5 * seed), seed + span_hz
        best = minimize_scalar(
            lambda fh, xk=x[k : k + 1]: _residual(t, xk, fh, step),
            bounds=(lo, hi),
            method="bounded",
            options={"xatol": span_hz * 1e-9},
        )
        f = _gauss_newton(t, x[k : k + 1], np.array([best.x]), seeds[k : k + 1], span_hz, step)
        out[k] = f[0][0] if math.isfinite(f[0][0]) else float(best.x)
    return out


def _residual(t: np.ndarray, x: np.ndarray, f_hz: float, step: float) -> float:
    """The three-parameter fit's residual sum of squares of the one row of ``x`` at ``f_hz``
    [Hz] (inf when the fit fails)."""
    value = float(_linear_fits(t, x, np.array([f_hz]), step, with_rss=True)[1][0])
    return value if math.isfinite(value) else math.inf


def _spectral_peak(x: np.ndarray, valid: np.ndarray, fs: float) -> float:
    """The strongest spectral peak [Hz] above two cycles per segment (Hann, 4× zero-padded)."""
    y = np.where(valid, x - np.mean(x[valid]), 0.0)
    n = y.size
    nfft = 1 << int(math.ceil(math.log2(4 * n)))
    spec = np.abs(np.fft.rfft(y * np.hanning(n), nfft))
    k_min = min(int(math.ceil(2.0 * nfft / n)), spec.size - 1)  # past the window's DC lobe
    k = k_min + int(np.argmax(spec[k_min:]))
    if spec[k] == 0.0:
        return math.nan
    delta = 0.0
    if 0 < k < spec.size - 1 and spec[k - 1] > 0.0 and spec[k + 1] > 0.0:
        lm, l0, lp = np.log(spec[k - 1 : k + 2])
        denom = lm - 2.0 * l0 + lp
        if denom < 0.0:
            delta = 0.5 * (lm - lp) / denom
    return (k + delta) * fs / nfft


# --- thesis Appendix 3 --------------------------------------------------------------------


def _by_fft(
    a: np.ndarray, m: np.ndarray, valid: np.ndarray, fs: float, f0: float | None
) -> AmplitudePhase:
    xa = np.where(valid, a - np.mean(a[valid]), 0.0)
    xm = np.where(valid, m - np.mean(m[valid]), 0.0)
    n = xa.size
    spec_a, spec_m = np.fft.rfft(xa), np.fft.rfft(xm)
    if f0 is None:
        ka, km = int(np.argmax(np.abs(spec_a))), int(np.argmax(np.abs(spec_m)))
    else:
        ka = km = min(round(f0 * n / fs), spec_a.size - 1)
    mag_a, mag_m = abs(spec_a[ka]), abs(spec_m[km])
    nfft = 1 << int(math.ceil(math.log2(n)))
    freq_a = float(np.argmax(np.abs(np.fft.rfft(xa, nfft)))) * fs / nfft
    freq_m = float(np.argmax(np.abs(np.fft.rfft(xm, nfft)))) * fs / nfft
    if mag_a == 0.0:
        return AmplitudePhase(math.nan, math.nan, freq_a, freq_m)
    return AmplitudePhase(
        amplitude_ratio=float(mag_m / mag_a),
        phase_difference_deg=wrap_deg(math.degrees(np.angle(spec_m[km]) - np.angle(spec_a[ka]))),
        frequency_actual_hz=freq_a,
        frequency_model_hz=freq_m,
    )
