"""Fault detection: residuals against their limits, with persistence (thesis 6.2, 6.3).

For each monitored signal two detectors run side by side:

- level: the signal *trips* where |r| > limit; a trip that lasts ``persistence_s``
  (3 ms by default, thesis 6.3.1) is a *fault* from the moment it has lasted that long
  until it ends (the bottom panel of the thesis's figures);
- spike (thesis 6.3.4): the differentiated, 100 Hz high-passed residual against its own
  envelope, with ``spike_margin`` and ``spike_persistence_s``.

Fault runs of one detector closer than ``episode_gap_s`` form an *episode* (an
oscillation trips at each of its peaks; the episode is the oscillation). Residuals are
recording − model on the weld's time base; for ``supply_pressure_pa`` the caller passes
recorded − the machine sheet's supply pressure.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from lfwbatch.errors import LimitsError
from lfwbatch.limits.database import ComponentLimits
from lfwbatch.limits.phase_time import GridPosition, PhaseTimes
from lfwbatch.limits.settings import LimitSettings
from lfwbatch.limits.summary import detector_signals, sample_rate

_TINY = np.finfo(np.float64).tiny


@dataclass(frozen=True, eq=False)
class SignalDetection:
    """Detection result of one signal; arrays are on the weld's time base.

    ``limit``/``spike_limit`` [signal unit, signal unit / s] are the margined limits,
    ``trip``/``fault`` and ``spike_trip``/``spike_fault`` boolean masks, ``episodes`` and
    ``spike_episodes`` arrays of (start_s, end_s) rows [s]. ``first_trip_s`` [s] is the
    start of the first trip run that became a fault (level or spike), ``first_trip_phase``
    its phase; ``peak_ratio`` the largest |r| / limit, ``spike_peak_ratio`` the same for
    the spike detector, and ``peak_time_s`` / ``spike_peak_time_s`` [s] when each was
    reached: the closest approach to the limit when the ratio stays below 1 (None for an
    empty weld).
    """

    signal: str
    residual: np.ndarray
    limit: np.ndarray
    trip: np.ndarray
    fault: np.ndarray
    spike_value: np.ndarray
    spike_limit: np.ndarray
    spike_trip: np.ndarray
    spike_fault: np.ndarray
    episodes: np.ndarray
    spike_episodes: np.ndarray
    first_trip_s: float | None
    first_trip_phase: str | None
    peak_ratio: float
    spike_peak_ratio: float
    peak_time_s: float | None = None
    spike_peak_time_s: float | None = None

    @property
    def level_fault(self) -> bool:
        """A level fault (persisting trip) somewhere in the weld."""
        return bool(self.episodes.shape[0])

    @property
    def spike_detected(self) -> bool:
        """The spike detector found a fault somewhere in the weld."""
        return bool(self.spike_episodes.shape[0])

    @property
    def tripped(self) -> bool:
        """Either detector found a fault on this signal."""
        return self.level_fault or self.spike_detected

    def longest_trip_s(self, sample_rate_hz: float, kind: str = "level") -> float:
        """The longest run [s] of the ``level`` (or ``spike``) detector above its limit, at
        ``sample_rate_hz`` [Hz] (a run of n samples lasts n / rate)."""
        starts, ends = runs(self.trip if kind == "level" else self.spike_trip)
        return float(np.max(ends - starts)) / sample_rate_hz if starts.size else 0.0


def required_samples(persistence_s: float, sample_rate_hz: float) -> int:
    """Samples a trip must last to be a fault: ceil(persistence × rate), at least 1.

    At 2048 Hz a 3 ms persistence needs 7 samples (3.4 ms); 6 samples are 2.9 ms.
    """
    return max(1, math.ceil(persistence_s * sample_rate_hz - 1e-9))


def runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and end (exclusive) indices of the runs of True in a boolean mask."""
    edges = np.diff(np.concatenate(([0], np.asarray(mask, dtype=np.int8), [0])))
    return np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)


def persist(trip: np.ndarray, n_required: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Persistence filter: the fault mask and the (start, end) of the trip runs that last
    ``n_required`` samples; the fault is set from the sample the run reaches that length."""
    if not trip.any():  # most signals of most welds
        none = np.empty(0, dtype=np.int64)
        return np.zeros(trip.size, dtype=bool), none, none
    starts, ends = runs(trip)
    keep = (ends - starts) >= n_required
    starts, ends = starts[keep], ends[keep]
    counter = np.zeros(trip.size + 1, dtype=np.int64)
    counter[starts + n_required - 1] += 1  # runs are disjoint: no index twice in either
    counter[ends] -= 1
    return np.cumsum(counter[:-1]) > 0, starts, ends


def episodes_of(
    starts: np.ndarray, ends: np.ndarray, time_s: np.ndarray, gap_s: float
) -> np.ndarray:
    """Merge fault runs closer than ``gap_s`` [s] into episodes, rows (start_s, end_s) [s]."""
    if starts.size == 0:
        return np.empty((0, 2))
    dt = float(time_s[1] - time_s[0])
    t0 = time_s[starts]
    t1 = time_s[ends - 1] + dt
    new = np.r_[True, (t0[1:] - t1[:-1]) >= gap_s]
    group = np.cumsum(new) - 1
    out = np.empty((int(group[-1]) + 1, 2))
    out[:, 0] = t0[new]
    out[:, 1] = np.maximum.reduceat(t1, np.flatnonzero(new))
    return out


def detect_signal(
    signal: str,
    residual: np.ndarray,
    time_s: np.ndarray,
    phases: PhaseTimes,
    limits: ComponentLimits,
    settings: LimitSettings,
    floor: float = 0.0,
    *,
    fs: float | None = None,
    position: GridPosition | None = None,
) -> SignalDetection:
    """Run the level and the spike detector on one residual [signal unit]; the level limit
    never falls below ``floor`` [signal unit] (the sensor's resolution). ``fs`` [Hz] and
    ``position`` (the limits grid's position of ``time_s``), the same for every signal
    of a weld, are computed here (the position by ``limits.limit``) unless :func:`detect`
    passes them."""
    t = np.asarray(time_s, dtype=np.float64)
    r = np.asarray(residual, dtype=np.float64)
    if r.shape != t.shape:
        raise LimitsError(f"residual {signal} has {r.size} samples, time_s has {t.size}")
    fs = sample_rate(t) if fs is None else fs
    values = detector_signals(r, fs, settings)
    out: dict[str, tuple] = {}
    for kind, margin, persistence in (
        ("level", settings.margin, settings.persistence_s),
        ("spike", settings.spike_margin, settings.spike_persistence_s),
    ):
        limit = limits.limit(signal, kind, t, phases, margin, position)
        if kind == "level" and floor > 0.0:
            limit = np.maximum(limit, floor)
        x = values[kind]
        trip = x > limit
        fault, starts, ends = persist(trip, required_samples(persistence, fs))
        ratios = x / np.maximum(limit, _TINY)
        peak = int(np.argmax(ratios)) if x.size else None
        ratio = float(ratios[peak]) if peak is not None else 0.0
        peak_s = None if peak is None else float(t[peak])
        episodes = episodes_of(starts, ends, t, settings.episode_gap_s)
        out[kind] = (limit, trip, fault, starts, episodes, ratio, peak_s)
    first = [t[v[3][0]] for v in out.values() if v[3].size]
    first_s = float(min(first)) if first else None
    return SignalDetection(
        signal=signal,
        residual=r,
        limit=out["level"][0],
        trip=out["level"][1],
        fault=out["level"][2],
        spike_value=values["spike"],
        spike_limit=out["spike"][0],
        spike_trip=out["spike"][1],
        spike_fault=out["spike"][2],
        episodes=out["level"][4],
        spike_episodes=out["spike"][4],
        first_trip_s=first_s,
        first_trip_phase=None if first_s is None else limits.grid.phase_at(first_s, phases),
        peak_ratio=out["level"][5],
        spike_peak_ratio=out["spike"][5],
        peak_time_s=out["level"][6],
        spike_peak_time_s=out["spike"][6],
    )


def detect(
    residuals: Mapping[str, np.ndarray],
    time_s: np.ndarray,
    phases: PhaseTimes,
    limits: ComponentLimits,
    settings: LimitSettings | None = None,
    floors: Mapping[str, float] | None = None,
) -> tuple[dict[str, SignalDetection], tuple[str, ...]]:
    """Detect on every signal that has both a residual and limits.

    ``floors`` [signal unit] keep a signal's level limit at or above its recording's
    resolution: where the model and the plant both sit still (a settled hold), the learnt
    envelope can shrink below one quantisation step, and a single step would trip it.
    Returns the detections by signal and the signals that could not be monitored
    (a residual without limits, or limits without a residual), sorted.
    """
    settings = settings or limits.settings
    if settings.build_key() != limits.settings.build_key():
        raise LimitsError(
            f"detection settings {settings.build_key()} differ from those the limits of "
            f"{limits.component!r} were built with ({limits.settings.build_key()}); "
            "recompute the limits with `lfwbatch limits rebuild DB ARCHIVE`"
        )
    monitored = [s for s in limits.signals if s in residuals]
    unmonitored = tuple(sorted((set(residuals) | set(limits.signals)) - set(monitored)))
    t = np.asarray(time_s, dtype=np.float64)
    once = {"fs": sample_rate(t), "position": limits.grid.position(t, phases)} if monitored else {}
    detections = {
        s: detect_signal(
            s, residuals[s], t, phases, limits, settings, (floors or {}).get(s, 0.0), **once
        )
        for s in monitored
    }
    return detections, unmonitored
