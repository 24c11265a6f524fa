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
from scipy.optimize import minimize_scalar

from lfwbatch.errors import LfwError
from lfwbatch.metrics._arrays import paired

METHODS: tuple[str, ...] = ("fit", "fft")
#: Fewest valid samples a segment needs for AR, PD and frequencies.
MIN_SAMPLES = 8
#: Gauss-Newton stops when the frequency step is below this fraction of one bin (1/T).
_STEP_TOL = 1e-10
#: ... or below this fraction of the frequency's standard error (noisy or imperfect sine).
_SE_TOL = 1e-3
_MAX_ITER = 40
#: An amplitude below this fraction of the signal's largest magnitude counts as zero.
_ZERO_AMPLITUDE = 1e-10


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
    a, m, valid = paired(actual, model)
    if not (math.isfinite(fs) and fs > 0.0):
        raise LfwError(f"sample rate fs must be a positive number of Hz, got {fs!r}")
    if f0 is not None and not (math.isfinite(f0) and 0.0 < f0 < fs / 2.0):
        raise LfwError(
            f"fundamental f0 must lie between 0 and the Nyquist frequency {fs / 2.0:g} Hz, "
            f"got {f0!r}"
        )
    if method not in METHODS:
        raise LfwError(f"unknown amplitude_phase method {method!r}; use one of {METHODS}")
    if np.count_nonzero(valid) < MIN_SAMPLES:
        return _NAN
    if method == "fit":
        return _by_fit(a, m, valid, fs, f0)
    return _by_fft(a, m, valid, fs, f0)


# --- least-squares sine fit ---------------------------------------------------------------


def _by_fit(
    a: np.ndarray, m: np.ndarray, valid: np.ndarray, fs: float, f0: float | None
) -> AmplitudePhase:
    idx = np.flatnonzero(valid)
    t = (idx - 0.5 * (idx[0] + idx[-1])) / fs  # centred time [s]: better conditioned
    xa, xm = a[idx] - np.mean(a[idx]), m[idx] - np.mean(m[idx])  # offsets kept small
    span = fs / (idx[-1] - idx[0] + 1)  # one bin of the segment's resolution [Hz]
    if f0 is None:
        seed_a, seed_m = _spectral_peak(a, valid, fs), _spectral_peak(m, valid, fs)
    else:
        seed_a = seed_m = f0
    freq_a = refine_frequency(t, xa, seed_a, span)
    freq_m = refine_frequency(t, xm, seed_m, span)
    f_fit = f0 if f0 is not None else freq_a
    if not math.isfinite(f_fit):
        return AmplitudePhase(math.nan, math.nan, freq_a, freq_m)
    coef = _linear_fit(t, np.column_stack([xa, xm]), f_fit)
    amp = np.hypot(coef[0], coef[1])
    phase = np.arctan2(-coef[1], coef[0])  # x = A·cos(ωt + φ): a = A cos φ, b = −A sin φ
    if amp[0] <= _ZERO_AMPLITUDE * np.max(np.abs(xa)) or amp[0] == 0.0:
        return AmplitudePhase(math.nan, math.nan, freq_a, freq_m)
    return AmplitudePhase(
        amplitude_ratio=float(amp[1] / amp[0]),
        phase_difference_deg=wrap_deg(math.degrees(phase[1] - phase[0])),
        frequency_actual_hz=freq_a,
        frequency_model_hz=freq_m,
    )


def _lsq(design: np.ndarray, x: np.ndarray) -> np.ndarray | None:
    """Least-squares coefficients by column-scaled normal equations (a handful of columns
    that are near-orthogonal over many cycles); None when the design is singular."""
    scale = np.sqrt(np.einsum("ij,ij->j", design, design))
    if not np.all(scale > 0.0):
        return None
    scaled = design / scale
    try:
        coef = np.linalg.solve(scaled.T @ scaled, scaled.T @ x)
    except np.linalg.LinAlgError:
        return None
    return coef / (scale[:, None] if coef.ndim == 2 else scale)


def _linear_fit(t: np.ndarray, x: np.ndarray, f_hz: float) -> np.ndarray:
    """Coefficients (a, b, c) of ``a·cos ωt + b·sin ωt + c`` for each column of ``x``
    (NaN when the fit is singular)."""
    wt = 2.0 * math.pi * f_hz * t
    design = np.column_stack([np.cos(wt), np.sin(wt), np.ones_like(t)])
    coef = _lsq(design, x)
    return np.full((3,) + x.shape[1:], np.nan) if coef is None else coef


def _residual(t: np.ndarray, x: np.ndarray, f_hz: float) -> float:
    coef = _linear_fit(t, x, f_hz)
    wt = 2.0 * math.pi * f_hz * t
    r = x - (coef[0] * np.cos(wt) + coef[1] * np.sin(wt) + coef[2])
    value = float(r @ r)
    return value if math.isfinite(value) else math.inf


def refine_frequency(t: np.ndarray, x: np.ndarray, seed_hz: float, span_hz: float) -> float:
    """The frequency [Hz] of the sine that best fits ``x`` at times ``t`` [s], near ``seed_hz``.

    Four-parameter Gauss-Newton (IEEE 1057) from the seed, until the step is below 1e-10
    of ``span_hz`` (one bin) or 1e-3 of the estimate's standard error; if it leaves ``seed ± span`` or does not converge, a bounded
    Brent search over that interval on the three-parameter residual, then Gauss-Newton
    again from there. NaN when ``x`` has no oscillation there.
    """
    if not math.isfinite(seed_hz) or seed_hz <= 0.0:
        return math.nan
    f = _gauss_newton(t, x, seed_hz, seed_hz, span_hz)
    if math.isfinite(f):
        return f
    lo, hi = max(seed_hz - span_hz, 0.5 * seed_hz), seed_hz + span_hz
    best = minimize_scalar(
        lambda fh: _residual(t, x, fh),
        bounds=(lo, hi),
        method="bounded",
        options={"xatol": span_hz * 1e-9},
    )
    f = _gauss_newton(t, x, float(best.x), seed_hz, span_hz)
    return f if math.isfinite(f) else float(best.x)


def _gauss_newton(
    t: np.ndarray, x: np.ndarray, start_hz: float, seed_hz: float, span_hz: float
) -> float:
    """IEEE 1057 four-parameter fit; stops when the step is below ``_STEP_TOL`` of a bin
    or below ``_SE_TOL`` of the frequency's own standard error (noise or misfit)."""
    a, b, _ = _linear_fit(t, x, start_hz)
    scale = np.max(np.abs(x))
    if not (scale > 0.0 and math.hypot(a, b) > _ZERO_AMPLITUDE * scale):
        return math.nan
    w = 2.0 * math.pi * start_hz
    floor = 2.0 * math.pi * span_hz * _STEP_TOL
    ones = np.ones_like(t)
    dof = max(t.size - 4, 1)
    for _ in range(_MAX_ITER):
        wt = w * t
        c, s = np.cos(wt), np.sin(wt)
        design = np.column_stack([c, s, ones, t * (b * c - a * s)])
        col = np.sqrt(np.einsum("ij,ij->j", design, design))
        if not np.all(col > 0.0):
            return math.nan
        scaled = design / col
        try:
            inv = np.linalg.inv(scaled.T @ scaled)
        except np.linalg.LinAlgError:
            return math.nan
        coef = (inv @ (scaled.T @ x)) / col
        a, b, _, dw = coef
        r = x - design @ coef
        se_w = math.sqrt(max(float(r @ r) / dof * inv[3, 3], 0.0)) / col[3]
        w += dw
        f = w / (2.0 * math.pi)
        if not math.isfinite(f) or abs(f - seed_hz) > span_hz:
            return math.nan
        if abs(dw) <= max(floor, _SE_TOL * se_w):
            return float(f)
    return math.nan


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
