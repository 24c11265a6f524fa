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
  (:mod:`lfwbatch.calibrate.transducers`).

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


def decimation(sample_rate_hz: float) -> int:
    """Every how many samples of a weld recorded at ``sample_rate_hz`` [Hz] the residual
    is taken: the whole number nearest to reaching :data:`RESIDUAL_RATE_HZ`, at least 1."""
    return max(1, round(sample_rate_hz / RESIDUAL_RATE_HZ))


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
class ResidualPlan:
    """How one weld's residual vector is made: the samples used (``index``), each signal's
        recording there and its per-sample factor (weight / (scale · √N)); ``noise_norm`` is
        the norm that the sheet's sensor noise alone would give (same normalisation; white noise,
    not low-passed: an upper bound); ``sos`` the low-pass filter; ``phase`` the index (in
    :data:`lfwbatch.channels.PHASES`) of the phase each sample of ``index`` lies in."""

    weld_id: str
    signals: tuple[str, ...]
    index: np.ndarray
    actual: Mapping[str, np.ndarray]
    factor: Mapping[str, np.ndarray]
    noise_norm: float
    sos: np.ndarray
    phase: np.ndarray

    def smooth(self, x: np.ndarray) -> np.ndarray:
        """``x`` (full rate) low-passed and taken at ``index``."""
        return sosfiltfilt(self.sos, x)[self.index]

    @property
    def size(self) -> int:
        return sum(len(self.factor[s]) for s in self.signals)

    def phase_labels(self) -> np.ndarray:
        """The phase index of every entry of the residual vector, in its order."""
        return np.tile(self.phase, len(self.signals))

    def slices(self) -> dict[str, slice]:
        """Where each signal sits in the vector."""
        out, start = {}, 0
        for s in self.signals:
            out[s] = slice(start, start + len(self.factor[s]))
            start += len(self.factor[s])
        return out


def plan_residuals(weld: Weld, phases: WeldPhases, machine: Machine) -> ResidualPlan:
    """The :class:`ResidualPlan` of a recorded weld (see module docstring)."""
    index = np.arange(0, len(weld.time_s), decimation(weld.sample_rate_hz))
    sos = butter(FILTER_ORDER, CUTOFF_HZ, fs=weld.sample_rate_hz, output="sos")
    phase = phases.phase_index(weld.time_s[index])
    phase_w = np.array([PHASE_WEIGHTS[p] for p in PHASES])[phase]
    signals, actual, factor = [], {}, {}
    noise2 = 0.0
    for s in MODEL_OUTPUTS:
        if not weld.has(s):
            continue
        full = np.asarray(weld[s], dtype=np.float64)
        scale = float(np.nanstd(full))
        finite = np.isfinite(full)
        valid = finite[index]
        if not (scale > 0 and np.isfinite(scale)) or not valid.any():
            continue
        filled = np.interp(weld.time_s, weld.time_s[finite], full[finite])
        w = SIGNAL_WEIGHTS[s] * phase_w
        n = int(valid.sum())
        signals.append(s)
        actual[s] = np.where(valid, sosfiltfilt(sos, filled)[index], 0.0)
        factor[s] = np.where(valid, np.sqrt(w / n) / scale, 0.0)
        noise2 += float(np.sum(w[valid]) / n) * (sensor_noise(machine, s) / scale) ** 2
    return ResidualPlan(
        weld.weld_id, tuple(signals), index, actual, factor, float(np.sqrt(noise2)), sos, phase
    )


def residual_vector(plan: ResidualPlan, model: Mapping[str, np.ndarray]) -> np.ndarray:
    """Normalised recording − model of every planned signal, concatenated."""
    return weld_residual(plan, model, "")[0]


def weld_residual(
    plan: ResidualPlan, model: Mapping[str, np.ndarray], machine_id: str
) -> tuple[np.ndarray, TransducerColumns]:
    """The residual vector and the columns that the transducers' calibration of the weld's
    machine ``machine_id`` is fitted on (:mod:`lfwbatch.calibrate.transducers`)."""
    smooth = {s: plan.smooth(np.asarray(model[s])) for s in plan.signals}
    residual = np.concatenate([(plan.actual[s] - smooth[s]) * plan.factor[s] for s in plan.signals])
    columns = np.zeros((2, len(residual)))
    spans = []
    for s, sl in plan.slices().items():
        if s in CALIBRATED_CHANNELS:
            columns[0, sl] = smooth[s] * plan.factor[s]
            columns[1, sl] = plan.factor[s]
            spans.append((s, sl.start, sl.stop))
    return residual, TransducerColumns(columns, tuple(spans), machine_id)
