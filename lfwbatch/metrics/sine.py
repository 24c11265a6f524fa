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

import contextlib
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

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
#: Samples per block of the angle-addition sines (:func:`_cos_sin`).
_BLOCK = 64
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
    step = 1.0 / fs if idx[-1] - idx[0] + 1 == idx.size else None  # no gap: a uniform grid
    x = np.stack([v[idx] for pair in pairs for v in pair])  # actual, model, actual, ...
    x -= np.mean(x, axis=1, keepdims=True)  # offsets kept small
    span = fs / (idx[-1] - idx[0] + 1)  # one bin of the segment's resolution [Hz]
    if f0 is None:
        seeds = np.array([_spectral_peak(v, valid, fs) for pair in pairs for v in pair])
    else:
        seeds = np.full(x.shape[0], f0)
    freqs = _refine(t, x, seeds, span, step)
    f_fits = freqs[0::2] if f0 is None else np.full(len(pairs), f0)
    coefs = _linear_fits(t, x.T, np.repeat(f_fits, 2), step)  # (3, rows)
    out = []
    for k in range(len(pairs)):
        xa, freq_a, freq_m = x[2 * k], float(freqs[2 * k]), float(freqs[2 * k + 1])
        if not math.isfinite(f_fits[k]):
            out.append(AmplitudePhase(math.nan, math.nan, freq_a, freq_m))
            continue
        coef = coefs[:, 2 * k : 2 * k + 2]
        amp = np.hypot(coef[0], coef[1])
        phase = np.arctan2(-coef[1], coef[0])  # x = A·cos(ωt + φ): a = A cos φ, b = −A sin φ
        if amp[0] <= _ZERO_AMPLITUDE * np.max(np.abs(xa)) or amp[0] == 0.0:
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


def _cos_sin(w, t: np.ndarray, step: float | None) -> tuple[np.ndarray, np.ndarray]:
    """cos ωt and sin ωt, ``w`` [rad/s] a number or one per row (then rows × ``t``), ``t``
    [s]. On a uniform grid ``t[0] + j·step`` by angle addition over blocks of
    :data:`_BLOCK` samples: 2·(n/64 + 64) calls of cos and sin instead of 2·n, which are
    most of a fit's cost; within a few ulp of the direct values (whose arguments carry the
    same rounding, ~1e-16 of ωt)."""
    w = np.asarray(w, dtype=np.float64)
    if step is None or t.size < 4 * _BLOCK:
        wt = np.multiply.outer(w, t)
        return np.cos(wt), np.sin(wt)
    n = t.size
    hi = (w * t[0])[..., None] + np.multiply.outer(w * step * _BLOCK, np.arange(-(-n // _BLOCK)))
    lo = np.multiply.outer(w * step, np.arange(_BLOCK))
    ch, sh = np.cos(hi)[..., None], np.sin(hi)[..., None]
    cl, sl = np.cos(lo)[..., None, :], np.sin(lo)[..., None, :]
    c = (ch * cl - sh * sl).reshape(*w.shape, -1)[..., :n]
    s = (sh * cl + ch * sl).reshape(*w.shape, -1)[..., :n]
    return c, s


def _lsq(design: np.ndarray, x: np.ndarray) -> np.ndarray | None:
    """Least-squares coefficients of ``x ≈ coef @ design`` (``design`` one row per term) by
    column-scaled normal equations (a handful of terms near-orthogonal over many cycles);
    None when the design is singular."""
    gram = design @ design.T
    scale = np.sqrt(np.diag(gram))
    if not np.all(scale > 0.0):
        return None
    # One column at a time: one product of many columns is a BLAS GEMM, which with
    # OpenBLAS's own threads on a loaded machine took up to 0.5 s instead of 0.4 ms.
    rhs = design @ x if x.ndim == 1 else np.column_stack([design @ col for col in x.T])
    try:
        coef = np.linalg.solve(gram / np.outer(scale, scale), rhs / _col(scale, x))
    except np.linalg.LinAlgError:
        return None
    return coef / _col(scale, x)


def _col(scale: np.ndarray, x: np.ndarray) -> np.ndarray:
    return scale[:, None] if x.ndim == 2 else scale


def _linear_fit(t: np.ndarray, x: np.ndarray, f_hz: float, step: float | None) -> np.ndarray:
    """Coefficients (a, b, c) of ``a·cos ωt + b·sin ωt + c`` for ``x`` (samples along the
    first axis; NaN when the fit is singular); ``step`` as :func:`_cos_sin`."""
    c, s = _cos_sin(2.0 * math.pi * f_hz, t, step)
    coef = _lsq(np.stack([c, s, np.ones_like(t)]), x)
    return np.full((3,) + x.shape[1:], np.nan) if coef is None else coef


def _linear_fits(t: np.ndarray, x: np.ndarray, f_hz: np.ndarray, step: float | None) -> np.ndarray:
    """:func:`_linear_fit` of each column of ``x`` at its own frequency ``f_hz[k]`` [Hz]:
    columns that share a frequency in one fit (one set of sines); (3, columns), NaN
    columns where the frequency is not finite."""
    out = np.full((3, x.shape[1]), np.nan)
    for f in np.unique(f_hz[np.isfinite(f_hz)]):
        cols = np.flatnonzero(f_hz == f)
        out[:, cols] = _linear_fit(t, x[:, cols], float(f), step)
    return out


def _residual(t: np.ndarray, x: np.ndarray, f_hz: float, step: float | None) -> float:
    coef = _linear_fit(t, x, f_hz, step)
    c, s = _cos_sin(2.0 * math.pi * f_hz, t, step)
    r = x - (coef[0] * c + coef[1] * s + coef[2])
    value = float(r @ r)
    return value if math.isfinite(value) else math.inf


def refine_frequency(
    t: np.ndarray, x: np.ndarray, seed_hz: float, span_hz: float, step: float | None = None
) -> float:
    """The frequency [Hz] of the sine that best fits ``x`` at times ``t`` [s], near ``seed_hz``.

    Four-parameter Gauss-Newton (IEEE 1057) from the seed, until the step is below 1e-10
    of ``span_hz`` (one bin) or 1e-3 of the estimate's standard error; if it leaves ``seed ± span`` or does not converge, a bounded
    Brent search over that interval on the three-parameter residual, then Gauss-Newton
    again from there. NaN when ``x`` has no oscillation there. ``step`` [s]: the spacing
    when ``t`` is a uniform grid (faster sines), else None.
    """
    return float(
        _refine(t, np.asarray(x, dtype=np.float64)[None], np.array([seed_hz]), span_hz, step)[0]
    )


def _refine(
    t: np.ndarray, x: np.ndarray, seeds: np.ndarray, span_hz: float, step: float | None
) -> np.ndarray:
    """:func:`refine_frequency` of each row of ``x`` from its seed [Hz]."""
    out = np.full(seeds.shape, np.nan)
    ok = np.flatnonzero(np.isfinite(seeds) & (seeds > 0.0))
    out[ok] = _gauss_newton(t, x[ok], seeds[ok], seeds[ok], span_hz, step)
    for k in ok[np.isnan(out[ok])]:  # the fallback, seldom needed
        from scipy.optimize import minimize_scalar

        seed = float(seeds[k])
        lo, hi = max(seed - span_hz, 0.5 * seed), seed + span_hz
        best = minimize_scalar(
            lambda fh, xk=x[k]: _residual(t, xk, fh, step),
            bounds=(lo, hi),
            method="bounded",
            options={"xatol": span_hz * 1e-9},
        )
        f = _gauss_newton(t, x[k : k + 1], np.array([best.x]), seeds[k : k + 1], span_hz, step)[0]
        out[k] = f if math.isfinite(f) else float(best.x)
    return out


def _gauss_newton(
    t: np.ndarray,
    x: np.ndarray,
    start_hz: np.ndarray,
    seed_hz: np.ndarray,
    span_hz: float,
    step: float | None,
) -> np.ndarray:
    """IEEE 1057 four-parameter fit of each row of ``x`` [Hz; NaN where it fails], all rows
    at once, each with its own iterations; a row stops when its step is below
    ``_STEP_TOL`` of a bin or below ``_SE_TOL`` of its frequency's own standard error."""
    out = np.full(len(x), np.nan)
    a, b, _ = _linear_fits(t, x.T, start_hz, step)  # the linear fit at the start
    scale = np.max(np.abs(x), axis=1)
    live = np.flatnonzero((scale > 0.0) & (np.hypot(a, b) > _ZERO_AMPLITUDE * scale))
    x, a, b = x[live], a[live], b[live]
    w, seed = 2.0 * math.pi * start_hz[live], seed_hz[live]
    floor = 2.0 * math.pi * span_hz * _STEP_TOL
    dof = max(t.size - 4, 1)
    design = np.empty((live.size, 4, t.size))  # per row: cos, sin, offset, d/dω
    design[:, 2] = 1.0
    for _ in range(_MAX_ITER):
        if live.size == 0:
            break
        c, s = _cos_sin(w, t, step)
        design[:, 0], design[:, 1] = c, s
        np.multiply(t, b[:, None] * c - a[:, None] * s, out=design[:, 3])
        gram = design @ design.transpose(0, 2, 1)
        col = np.sqrt(np.diagonal(gram, axis1=1, axis2=2))
        inv = _inverse(gram, col)
        coef = (inv @ ((design @ x[:, :, None])[:, :, 0] / col)[:, :, None])[:, :, 0] / col
        a, b, dw = coef[:, 0], coef[:, 1], coef[:, 3]
        r = x - (coef[:, None, :] @ design)[:, 0]
        se_w = (
            np.sqrt(np.maximum(np.einsum("kn,kn->k", r, r) / dof * inv[:, 3, 3], 0.0)) / col[:, 3]
        )
        w = w + dw
        f = w / (2.0 * math.pi)
        failed = ~np.isfinite(f) | (np.abs(f - seed) > span_hz)
        done = ~failed & (np.abs(dw) <= np.maximum(floor, _SE_TOL * se_w))
        out[live[done]] = f[done]
        keep = ~(failed | done)
        if keep.all():  # no row finished: nothing to drop (the design is the costly copy)
            continue
        live, x, a, b, w, seed = live[keep], x[keep], a[keep], b[keep], w[keep], seed[keep]
        design = design[keep]
    return out


def _inverse(gram: np.ndarray, col: np.ndarray) -> np.ndarray:
    """The inverses of the column-scaled normal matrices; NaN for a singular one (a column
    of zeros included), so that its row fails."""
    out = np.full(gram.shape, np.nan)
    ok = np.all(col > 0.0, axis=1)
    scaled = gram[ok] / (col[ok, :, None] * col[ok, None, :])
    try:
        out[ok] = np.linalg.inv(scaled)
    except np.linalg.LinAlgError:
        for k, m in zip(np.flatnonzero(ok), scaled, strict=True):
            with contextlib.suppress(np.linalg.LinAlgError):
                out[k] = np.linalg.inv(m)
    return out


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
