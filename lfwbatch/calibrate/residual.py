"""The residual vector calibration minimises: recording − model, normalised per signal.

For each weld and signal the residual samples are divided by the recording's standard
deviation over the weld and by the square root of the number of samples, so that one
weld-signal's sum of squares is its NRMSE/std squared (the error as a share of the
signal's own variation, :func:`lfwbatch.metrics.nrmse_std`): a pressure of 200 bar and a
position of 1.5 mm weigh alike, and a long weld weighs as much as a short one. Then:

- signal weights (:data:`SIGNAL_WEIGHTS`): 1, but ½ for ``position_m`` and ``stroke_m``
  (the rods are rigid, so they measure one motion twice) and ½ for ``resonator_load_n``
  (A1·(P1r − P2r), made from two pressures that are already in the vector);
- phase weights (:data:`PHASE_WEIGHTS`): 1, but ½ in ``contact``, where the model mostly
  shows its own start from the sheet's assumed initial pressures, which are not fitted;
- recording and model are low-passed (zero-phase Butterworth, order :data:`FILTER_ORDER`,
  :data:`CUTOFF_HZ`) before they are compared: calibration fits the dynamics of the weld
  frequency and its first harmonics. Above that the spool loops ring near 2 kHz with a
  phase that turns quickly with the bulk modulus, which makes an unfiltered objective
  oscillate in the parameters (measured on a blisk-a weld: the difference quotient with
  respect to the bulk modulus falls from 14 at a step of 1e-5 to 0.64 at 1e-1, so a
  Gauss-Newton step stalls in a local minimum);
- the residual is taken at about :data:`RESIDUAL_RATE_HZ`, every :func:`decimation`-th
  sample (every 8th at the archive's 2048 Hz, every 20th at 5 kHz, every 4th at 1 kHz:
  five samples per period of a 50 Hz weld, and a Jacobian of one size whatever the
  recording's rate; below twice the low-pass, so every sample counts as independent in
  discovery's information criterion), which keeps the Jacobian small: the
  optimiser's and the identifiability rules' linear algebra in the main process scales
  with its rows (at 512 Hz it took 89 s of CPU of a 523 s calibration of 8 welds). A sum
  of squares needs no Nyquist rate: the harmonics above 128 Hz alias, but their squares
  still average over the weld's hundreds of periods;
- the transducers' own calibration (gain and zero of each channel that no controller
  reads, per machine) is fitted and taken out before the optimiser sees the vector
  (:mod:`lfwbatch.calibrate.transducers`);
- with ``full_band``, the rest of each :data:`FULL_BAND_SIGNALS` signal (recording − model
  up to :data:`FULL_BAND_TOP_HZ` minus its low-passed part, taken at about
  :data:`FULL_BAND_RATE_HZ`, normalised alike, so that the two bands' squares add up to
  the signal's whole NRMSE/std squared away from the cutoff: the zero-phase filter and its
  complement together count an error at 200 Hz by half, one at 250 Hz by 0.78) follows the
  low band. The accelerometer's band above 200 Hz holds the weld's harmonics near the
  actuator's oil-column resonance (about 450 Hz on the LF60 sheet, where the 9th harmonic
  of a 50 Hz weld carries a quarter of the recorded acceleration's power above 200 Hz),
  whose amplitude and phase there measure the oil's stiffness: on the 14-weld moved plant
  a bulk modulus 0.16 % off, which the low band cannot see (its objective moves by 0.25 %
  of itself, not monotonically, over ±0.6 %), raised the acceleration's NRMSE on 12
  independent welds from 0.78 % to 0.95 %, and that band's NRMSE is lowest within 0.02 %
  of the true bulk modulus, a smooth valley at least ±0.6 % wide. Calibration fits it
  after its first round, from values the low band has brought that close
  (:mod:`lfwbatch.calibrate.run`). Not the spools (they ring near 2 kHz) and not the
  pressures (the band moves them by 0.01 point of their std where the acceleration's moves
  by 1.9).

Only the recording fixes the scales, never the model, so the objective is a smooth
function of the parameters. NaN samples (lost samples) are left out.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy.signal import butter, sosfiltfilt

from lfwbatch.calibrate.transducers import CALIBRATED_CHANNELS, TransducerColumns
from lfwbatch.channels import MODEL_OUTPUTS, PHASES
from lfwbatch.io.phases import WeldPhases
from lfwbatch.io.weld import Weld
from lfwbatch.machine import Machine
from lfwbatch.synth.sensors import SENSORS, lsb

SIGNAL_WEIGHTS: dict[str, float] = {
    **{s: 1.0 for s in MODEL_OUTPUTS},
    "position_m": 0.5,
    "stroke_m": 0.5,
    "resonator_load_n": 0.5,
}
PHASE_WEIGHTS: dict[str, float] = {**{p: 1.0 for p in PHASES}, "contact": 0.5}
#: Rate [Hz] the residual is taken at (the nearest whole fraction of the weld's rate).
RESIDUAL_RATE_HZ = 256.0
CUTOFF_HZ = 200.0
FILTER_ORDER = 4
#: Signals whose band above :data:`CUTOFF_HZ` the full-band objective adds (module docstring).
FULL_BAND_SIGNALS: tuple[str, ...] = ("acceleration_m_s2",)
#: Rate [Hz] that band is taken at (the nearest whole fraction of the weld's rate): its
#: squares average over the weld like the low band's, at four times as many samples.
FULL_BAND_RATE_HZ = 1024.0
#: Upper edge [Hz] of that band, whatever the recording's rate (a recording at 5 kHz would
#: otherwise bring the spool loops' ringing near 2 kHz into it).
FULL_BAND_TOP_HZ = 1000.0


def decimation(sample_rate_hz: float, rate_hz: float = RESIDUAL_RATE_HZ) -> int:
    """Every how many samples of a weld recorded at ``sample_rate_hz`` [Hz] the residual
    is taken: the whole number nearest to reaching ``rate_hz`` [Hz], at least 1."""
    return max(1, round(sample_rate_hz / rate_hz))


def sensor_noise(machine: Machine, signal: str) -> float:
    """The rms sensor noise of ``signal`` [its unit] that the sheet's [sensors] states."""
    s = machine.sensors
    if signal == "force_n":  # load cell minus mass compensation x acceleration
        return float(np.hypot(s.noise_load_cell, s.mass_compensation * s.noise_acceleration))
    if signal == "resonator_load_n":  # A1 x difference of two pressures
        return float(np.sqrt(2.0) * machine.resonator.piston_area * s.noise_resonator_pressure)
    key = SENSORS.get(signal, (None, None))[0]
    return float(getattr(s, key)) if key else lsb(machine, signal)


@dataclass(frozen=True, eq=False)
class Band:
    """One signal's samples in the residual: where (``index`` into the weld), the
    recording's filtered part there (``actual``) and the per-sample factor ``factor``
    (weight / (scale · √N); 0 at lost samples)."""

    index: np.ndarray
    actual: np.ndarray
    factor: np.ndarray


@dataclass(frozen=True, eq=False)
class ResidualPlan:
    """How one weld's residual vector is made: each signal's low band (``low``, below the
    low-pass ``sos``) and, for :data:`FULL_BAND_SIGNALS`, the rest up to ``top`` (``high``);
    ``noise_norm`` is the norm that the sheet's sensor noise alone would give the low
    band, ``high_noise_norm`` the high bands (same normalisation; white noise, not
    filtered: an upper bound); ``phase`` the index (in :data:`lfwbatch.channels.PHASES`)
    of the phase each low-band sample lies in."""

    weld_id: str
    signals: tuple[str, ...]
    low: Mapping[str, Band]
    high: Mapping[str, Band]
    noise_norm: float
    high_noise_norm: float
    sos: np.ndarray
    #: The high band's upper edge (:data:`FULL_BAND_TOP_HZ`), None where the recording's
    #: Nyquist rate is already near it.
    top: np.ndarray | None
    phase: np.ndarray

    def size(self, full_band: bool = False) -> int:
        """Length of the vector (with the high bands when ``full_band``)."""
        bands = [*self.low.values(), *(self.high.values() if full_band else ())]
        return sum(len(b.index) for b in bands)

    def phase_labels(self) -> np.ndarray:
        """The phase index of every entry of the vector's low bands, in their order."""
        return np.tile(self.phase, len(self.signals))


def _band(
    filled: np.ndarray, valid: np.ndarray, index: np.ndarray, weight: np.ndarray, scale: float
) -> Band:
    """The :class:`Band` of ``filled`` (one band of a recording, full rate) at ``index``."""
    ok = valid[index]
    return Band(
        index,
        np.where(ok, filled[index], 0.0),
        np.where(ok, np.sqrt(weight / int(ok.sum())) / scale, 0.0),
    )


def plan_residuals(weld: Weld, phases: WeldPhases, machine: Machine) -> ResidualPlan:
    """The :class:`ResidualPlan` of a recorded weld (see module docstring)."""
    rate = weld.sample_rate_hz
    index = np.arange(0, len(weld.time_s), decimation(rate))
    fine = np.arange(0, len(weld.time_s), decimation(rate, FULL_BAND_RATE_HZ))
    sos = butter(FILTER_ORDER, CUTOFF_HZ, fs=rate, output="sos")
    top = (
        butter(FILTER_ORDER, FULL_BAND_TOP_HZ, fs=rate, output="sos")
        if rate > 2.2 * FULL_BAND_TOP_HZ
        else None
    )
    phase_w = np.array([PHASE_WEIGHTS[p] for p in PHASES])
    phase = phases.phase_index(weld.time_s[index])
    fine_w = phase_w[phases.phase_index(weld.time_s[fine])]
    signals, low, high = [], {}, {}
    noise2 = high2 = 0.0
    for s in MODEL_OUTPUTS:
        if not weld.has(s):
            continue
        full = np.asarray(weld[s], dtype=np.float64)
        scale = float(np.nanstd(full))
        finite = np.isfinite(full)
        if not (scale > 0 and np.isfinite(scale)) or not finite[index].any():
            continue
        filled = np.interp(weld.time_s, weld.time_s[finite], full[finite])
        below = sosfiltfilt(sos, filled)
        signals.append(s)
        low[s] = _band(below, finite, index, SIGNAL_WEIGHTS[s] * phase_w[phase], scale)
        noise2 += _noise2(low[s], sensor_noise(machine, s))
        if s in FULL_BAND_SIGNALS and finite[fine].any():
            upto = filled if top is None else sosfiltfilt(top, filled)
            high[s] = _band(upto - below, finite, fine, SIGNAL_WEIGHTS[s] * fine_w, scale)
            high2 += _noise2(high[s], sensor_noise(machine, s))
    return ResidualPlan(
        weld.weld_id, tuple(signals), low, high, float(np.sqrt(noise2)), float(np.sqrt(high2)),
        sos, top, phase,
    )  # fmt: skip


def _noise2(band: Band, noise: float) -> float:
    """The squared norm white noise of rms ``noise`` [the signal's unit] gives ``band``."""
    return float(np.sum((band.factor * noise) ** 2))


def residual_vector(plan: ResidualPlan, model: Mapping[str, np.ndarray]) -> np.ndarray:
    """Normalised recording − model of every planned signal's low band, concatenated."""
    return weld_residual(plan, model, "")[0]


def weld_residual(
    plan: ResidualPlan, model: Mapping[str, np.ndarray], machine_id: str, full_band: bool = False
) -> tuple[np.ndarray, TransducerColumns]:
    """The residual vector (the low bands, then with ``full_band`` the high bands) and the
    columns that the transducers' calibration of the weld's machine ``machine_id`` is
    fitted on (:mod:`lfwbatch.calibrate.transducers`; a high band's rows have the gain's
    column alone: a zero is constant, all below the low-pass)."""
    bands, highs = [], []  # (signal, band, the model's part there, whether a zero shows)
    stack = np.array([np.asarray(model[s], dtype=np.float64) for s in plan.signals])
    filtered = sosfiltfilt(plan.sos, stack, axis=-1)  # one call: its set-up dominates
    for s, full, below in zip(plan.signals, stack, filtered, strict=True):
        bands.append((s, plan.low[s], below[plan.low[s].index], True))
        if full_band and s in plan.high:
            upto = full if plan.top is None else sosfiltfilt(plan.top, full)
            highs.append((s, plan.high[s], (upto - below)[plan.high[s].index], False))
    bands += highs  # after every low band (:meth:`ResidualPlan.phase_labels`)
    residual = np.concatenate([(b.actual - part) * b.factor for _, b, part, _ in bands])
    columns = np.zeros((2, len(residual)))
    spans, start = [], 0
    for s, band, part, has_zero in bands:
        stop = start + len(band.index)
        if s in CALIBRATED_CHANNELS:
            columns[0, start:stop] = part * band.factor
            columns[1, start:stop] = band.factor if has_zero else 0.0
            spans.append((s, start, stop))
        start = stop
    return residual, TransducerColumns(columns, tuple(spans), machine_id)
