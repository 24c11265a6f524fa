"""The phases where nothing is commanded to oscillate: compared by spectrum, fitted on trend.

In contact and forging the axis is held, not driven. What moves there besides the slow
load changes is the machine's own response: a friction-induced hunting of the load loop,
a limit cycle, the tail of the ramp-down. A model with the right physics hunts too, but
not in step with the recording: nothing fixes the phase of a self-excited motion.
Compared sample by sample, such a model is *worse* than one that does not hunt at all (two
unsynchronised oscillations of one amplitude differ by √2 times either on average), and
the right physics is refused. Measured on the resonator-friction archive of seed 9 (the
synthetic plant, 2 held-out welds, true term values): the oscillating phases' objective
fell 98.6 % while the force's error grew from 32.3 to 34.3 % of its std, all of it in
forging, and the term was refused as contradicted by the force.

So discovery treats those phases, the *held* ones, in two ways:

- **Locating** (:mod:`lfwbatch.discover.locate`) compares what is left after each one's
  own offset and trend by the magnitude of its spectrum: the residual that a model whose
  spectrum matched the recording's up to phase would leave, ``irfft((|R| − |M|) e^{i∠R})``
  (:func:`magnitude_difference`). It is zero when the model hunts at the recording's
  amplitude and frequency at any phase, and the recording's own when the model does not
  move (never more: the magnitudes of two spectra differ by at most the spectra do; "zero"
  up to the leakage of a phase that holds no whole number of periods). A
  finite record of a broadband motion has a spectrum whose bins scatter by their own size
  (a periodogram's do), so |R|² and |M|² are averaged over :data:`SMOOTH_HZ` first, as a
  Welch estimate would. The bins are 1/T apart, T the phase's duration, whatever the rate.
  Measured (same 2 held-out and 2 training welds, true values, forging about 2 s, so 0.5 Hz
  bins, in an objective that compared the held phases this way): it fell 47-52 % bin by
  bin, 83-90 % averaged over 4.5 Hz, 87-95 % over 13.5 Hz; over 5 Hz a hunting at 20 Hz
  still stands apart from one at 30 (tests/discover/test_phase_free.py).
- **Fitting and judging** a candidate (:func:`objective`) keep only their coherent part:
  the least-squares offset and linear trend of recording − model, sample by sample (a
  transducer zero, a resonator offset, a slow load change). The rest is the self-excited
  motion, whose amplitude turns on how the friction behaves near zero velocity, which no
  constant of a Coulomb term holds. Fitted on the spectra too, the resonator friction came
  out at 1.52 × the truth (the main piston; the nitrogen pistons' 0.84 ×) because forging
  pulled it; on the coherent part alone at 1.15 ×, and named (the seed-9 discovery benchmark,
  2026-12-25 12:17 and 12:20-12:27 UTC).

The oscillating phases are driven at the weld frequency, their phase is the model's to
get right, and they are compared sample by sample everywhere in discovery.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from scipy.ndimage import uniform_filter1d

from lfwbatch.calibrate.residual import ResidualPlan, residual_vector
from lfwbatch.channels import OSCILLATION_PHASES, PHASES

#: Width [Hz] over which the power spectra are averaged before they are compared.
SMOOTH_HZ = 5.0
#: Indices (into :data:`lfwbatch.channels.PHASES`) of the held phases, where nothing is
#: commanded to oscillate (contact, forging).
HELD_PHASES: tuple[int, ...] = tuple(i for i, p in enumerate(PHASES) if p not in OSCILLATION_PHASES)


def trend(n: int) -> np.ndarray:
    """Columns (constant, linear trend) of a phase of ``n`` samples."""
    t = np.linspace(-0.5, 0.5, n)
    return np.column_stack([np.ones(n), t])


def magnitude_difference(recording: np.ndarray, model: np.ndarray, rate_hz: float) -> np.ndarray:
    """``irfft((|R| − |M|) e^{i∠R})``: what is left of ``recording`` − ``model`` (one
    phase sampled at ``rate_hz``, no offset or trend left in either) when their spectra are
    compared up to phase, |R|² and |M|² each averaged over :data:`SMOOTH_HZ` first (an odd
    number of bins, centred; the mean, bin 0, left out: it was taken out with the trend)."""
    r, m = np.fft.rfft(recording), np.fft.rfft(model)
    width = 2 * (round(SMOOTH_HZ * len(recording) / rate_hz) // 2) + 1

    def smooth(spectrum: np.ndarray) -> np.ndarray:  # the filter's rounding can go below 0
        power = uniform_filter1d(np.abs(spectrum) ** 2, width, mode="nearest")
        return np.sqrt(np.maximum(power, 0.0))

    difference = smooth(r) - smooth(m)
    difference[0] = 0.0
    return np.fft.irfft(difference * np.exp(1j * np.angle(r)), len(recording))


def coherent(residual: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """The least-squares offset and linear trend of ``residual`` (one held phase), fitted
    on the rows ``ok``; the others (lost samples) stay 0."""
    a = trend(len(residual))
    out = np.zeros_like(residual)
    if ok.any():
        coef, *_ = np.linalg.lstsq(a[ok], residual[ok], rcond=None)
        out[ok] = a[ok] @ coef
    return out


def _held_rows(plan: ResidualPlan) -> list[np.ndarray]:
    """The row indices (into one signal's low band) of each held phase the weld has."""
    rows = [np.flatnonzero(plan.phase == i) for i in HELD_PHASES]
    return [r for r in rows if len(r)]


def objective(plan: ResidualPlan, channels: Mapping[str, np.ndarray]) -> np.ndarray:
    """Discovery's residual vector of one run: the calibration's low bands
    (:func:`lfwbatch.calibrate.residual.residual_vector`, same rows, order and weights),
    each held phase's rows of each signal reduced to their :func:`coherent` part."""
    residual = residual_vector(plan, channels)
    n = len(plan.phase)  # every low band has one row per residual sample
    held = _held_rows(plan)
    for k, s in enumerate(plan.signals):
        seg = residual[k * n : (k + 1) * n]  # a view: replaced in place
        ok = plan.low[s].factor > 0
        for rows in held:
            seg[rows] = coherent(seg[rows], ok[rows])
    return residual


def independent_rows(plan: ResidualPlan) -> int:
    """How many independent values :func:`objective` gives: each kept driven-phase row
    (taken at about 256 Hz, below twice the 200 Hz low-pass) and two (offset, trend) per
    held phase and signal."""
    held = _held_rows(plan)
    driven = ~np.isin(plan.phase, HELD_PHASES)
    total = 0
    for s in plan.signals:
        ok = plan.low[s].factor > 0
        total += int(np.sum(ok & driven)) + sum(min(2, int(np.sum(ok[r]))) for r in held)
    return total
