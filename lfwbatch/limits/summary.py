"""What one weld contributes to the limits: its aligned envelopes and screening statistics.

A :class:`WeldResiduals` holds a weld's residuals r = recording − model per signal on the
weld's time base (for ``supply_pressure_pa``: recorded − the sheet's supply pressure) with
its phase boundaries. :func:`summarise` reduces it to a compact :class:`WeldSummary`: per
signal and detector kind (``level`` = |r|, ``spike`` = the spike detector's signal) the
forward/reverse envelope on the phase-aligned grid (float32) and, per phase, the RMS and
peak used to screen out faulty welds. Summaries are small, so a pipeline can compute them
in worker processes and send only them back.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lfwbatch.errors import LimitsError
from lfwbatch.limits.envelope import envelope
from lfwbatch.limits.phase_time import PhaseGrid, PhaseTimes
from lfwbatch.limits.settings import LimitSettings
from lfwbatch.limits.spike import spike_signal

#: Detector kinds: the residual's magnitude and the spike detector's signal.
KINDS: tuple[str, ...] = ("level", "spike")


@dataclass(frozen=True, eq=False)
class WeldResiduals:
    """One weld's residuals [signal units] on ``time_s`` [s] with its phase boundaries."""

    weld_id: str
    component: str
    sha256: str  # content hash of the recording (identifies the weld in the database)
    time_s: np.ndarray
    residuals: Mapping[str, np.ndarray]
    phases: PhaseTimes
    machine_id: str | None = None  # the welder it was made on (metadata; None: not known)
    frequency_hz: float = float("nan")  # its oscillation frequency [Hz] (NaN: not known)
    recorded_rate_hz: float = float(
        "nan"
    )  # the rate [Hz] it was recorded at, before any resampling


@dataclass(frozen=True, eq=False)
class WeldSummary:
    """A weld's contribution: ``envelopes[i, j]`` of signal i, kind j on the aligned grid
    (float32, un-margined) and ``rms``/``peak`` [signal unit] per signal, kind and phase;
    ``forging_s`` [s] how long its forging hold lasted (NaN: not known); ``machine_id`` the
    welder it was made on (None: not known); ``frequency_hz`` [Hz] its oscillation
    frequency (NaN: not known); ``recorded_rate_hz`` [Hz] the rate it was recorded at."""

    weld_id: str
    component: str
    sha256: str
    signals: tuple[str, ...]
    envelopes: np.ndarray  # (n_signals, len(KINDS), grid.size) float32
    rms: np.ndarray  # (n_signals, len(KINDS), n_phases)
    peak: np.ndarray  # (n_signals, len(KINDS), n_phases)
    build_key: dict[str, Any] = field(default_factory=dict)
    forging_s: float = float("nan")
    machine_id: str | None = None
    frequency_hz: float = float("nan")
    recorded_rate_hz: float = float("nan")


def sample_rate(time_s: np.ndarray, where: str = "time_s") -> float:
    """Sample rate [Hz] of a uniform, strictly increasing time base [s]."""
    t = np.asarray(time_s, dtype=np.float64)
    if t.ndim != 1 or t.size < 2:
        raise LimitsError(f"{where}: needs a 1-D time base of at least 2 samples")
    dt = np.diff(t)
    if not np.all(np.isfinite(dt)) or np.any(dt <= 0):
        raise LimitsError(f"{where}: time must increase strictly (resample the weld first)")
    step = float(np.median(dt))
    if np.max(np.abs(dt - step)) > 0.01 * step:
        raise LimitsError(f"{where}: sampling is not uniform within 1 % (use --resample)")
    return 1.0 / step


def detector_signals(
    residual: np.ndarray, sample_rate_hz: float, settings: LimitSettings
) -> dict[str, np.ndarray]:
    """The non-negative signal each detector compares with its limit, by kind."""
    r = np.asarray(residual, dtype=np.float64)
    return {
        "level": np.nan_to_num(np.abs(r), nan=0.0),
        "spike": spike_signal(r, sample_rate_hz, settings.spike_highpass_hz, settings.spike_order),
    }


def summarise(weld: WeldResiduals, settings: LimitSettings) -> WeldSummary:
    """Reduce one weld's residuals to its aligned envelopes and per-phase statistics."""
    where = f"weld {weld.weld_id}"
    t = np.asarray(weld.time_s, dtype=np.float64)
    fs = sample_rate(t, where)
    grid = PhaseGrid(settings.points_per_phase)
    slices = grid.phase_slices(t, weld.phases)
    signals = tuple(sorted(weld.residuals))
    if not signals:
        raise LimitsError(f"{where}: no residual signals given")
    n_ph = len(grid.phases)
    env = np.empty((len(signals), len(KINDS), grid.size), dtype=np.float32)
    rms = np.full((len(signals), len(KINDS), n_ph), np.nan)
    peak = np.full((len(signals), len(KINDS), n_ph), np.nan)
    for i, name in enumerate(signals):
        r = np.asarray(weld.residuals[name], dtype=np.float64)
        if r.shape != t.shape:
            raise LimitsError(f"{where}: residual {name} has {r.size} samples, time_s {t.size}")
        detected = detector_signals(r, fs, settings)
        for j, kind in enumerate(KINDS):
            x = detected[kind]
            e = envelope(x, fs, settings.hold_s, settings.decay_s)
            env[i, j] = grid.to_aligned(e, t, weld.phases).astype(np.float32)
            for k, phase in enumerate(grid.phases):
                seg = x[slices[phase]]
                if seg.size:
                    rms[i, j, k] = float(np.sqrt(np.mean(seg * seg)))
                    peak[i, j, k] = float(seg.max())
    return WeldSummary(
        weld_id=str(weld.weld_id),
        component=str(weld.component),
        sha256=str(weld.sha256),
        signals=signals,
        envelopes=env,
        rms=rms,
        peak=peak,
        build_key=settings.build_key(),
        forging_s=float(np.diff(weld.phases["forging"])[0]) if "forging" in weld.phases else np.nan,
        machine_id=weld.machine_id,
        frequency_hz=float(weld.frequency_hz),
        recorded_rate_hz=float(weld.recorded_rate_hz),
    )
