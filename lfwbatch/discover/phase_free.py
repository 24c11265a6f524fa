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
  move (never more: the magnitudes of two spectra differ by at most the spectra do). A
  finite record of a broadband motion has a spectrum whose bins scatter by their own size
  (a periodogram's do), so |R|² and |M|² are averaged over :data:`SMOOTH_HZ` first, as a
  Welch estimate would. Measured (same 2 welds, true values, forging 2 s at 256 Hz): the
  objective with the held phases compared bin by bin fell 47-52 %, averaged over 4.5 Hz
  83-90 %, over 13.5 Hz 87-95 %; 5 Hz still keeps a hunting at 20 Hz apart from one at 30.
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
#: Indices (into :data:`lfwbatch.channels.PHASES`) of the phases compared by spectrum.
HELD_PHASES: tuple[int, ...] = tuple(i for i, p in enumerate(PHASES) if p not in OSCILLATION_PHASES)


def trend(n: int) -> np.ndarray:
    """Columns (constant, linear trend) of a phase of ``n`` samples."""
    t = np.linspace(-0.5, 0.5, n)
    return np.column_stack([np.ones(n), t])


def magnitude_difference(recording: np.ndarray, model: np.ndarray, rate_hz: float) -> np.ndarray:
    """``irfft((|R| − |M|) e^{i∠R})``: what is left of ``recording`` − ``model`` (one
    phase sampled at ``rate_hz``, no offset or trend left in either) when their spectra are
    compared up to phase, |R|² and |M|² each averaged over :data:`SMOOTH_HZ` first."""
    r, m = np.fft.rfft(recording), np.fft.rfft(model)
    width = max(1, round(SMOOTH_HZ * len(recording) / rate_hz))

    def smooth(spectrum: np.ndarray) -> np.ndarray:  # the filter's rounding can go below 0
        return np.sqrt(
            np.maximum(uniform_filter1d(np.abs(spectrum) ** 2, width, mode="nearest"), 0.0)
        )

    smooth_r, smooth_m = smooth(r), smooth(m)
    return np.fft.irfft((smooth_r - smooth_m) * np.exp(1j * np.angle(r)), len(recording))


def coherent(residual: np.ndarray) -> np.ndarray:
    """The least-squares offset and linear trend of ``residual`` (one held phase)."""
    a = trend(len(residual))
    coef, *_ = np.linalg.lstsq(a, residual, rcond=None)
    return a @ coef


def objective(plan: ResidualPlan, channels: Mapping[str, np.ndarray]) -> np.ndarray:
    """Discovery's residual vector of one run: the calibration's low bands
    (:func:`lfwbatch.calibrate.residual.residual_vector`, same rows, order and weights),
    each held phase's rows of each signal reduced to their :func:`coherent` part."""
    residual = residual_vector(plan, channels)
    rows = [np.flatnonzero(plan.phase == i) for i in HELD_PHASES]
    for start in range(0, len(residual), len(plan.phase)):  # one low band per signal
        seg = residual[start : start + len(plan.phase)]  # a view: replaced in place
        for held in (r for r in rows if len(r) > 2):
            seg[held] = coherent(seg[held])
    return residual
