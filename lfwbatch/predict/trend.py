"""Per-machine trend of the 4th-stage flow difference: baseline, robust trend, CUSUM steps.

Valves never start identical, so every machine's flow difference starts at its own offset.
The trend is therefore taken relative to the machine's own **healthy baseline**: the median
of the first ``baseline_welds`` usable welds (default 48, two blisks of 24 blades) after the
machine's first weld or after each service in the site's service log; its scatter, the
robust standard deviation ``1.4826 * MAD`` of those welds, is the yardstick of the CUSUM and
of the learnt limit. A service restarts the baseline (new valves or a re-shimmed spool start
from a new offset); nothing else does.

A baseline is healthy only if it is flat: a valve already wearing during its first welds
moves them, their scatter then holds the wear and a limit learnt from it is wear, not
health. :func:`baseline_drift` measures how far the baseline moved: the Theil-Sen slope of
each flow-difference component over the baseline welds times their span, in units of that
component's robust scatter about the slope, combined as the length of the vector of both.

The trended quantity is each weld's **change** from the baseline (:func:`departure`): the
distance of its flow difference's components in phase and in quadrature with valve A's
flow from their baseline medians [l/min]; the baseline level and scatter above are those
of this change over the baseline welds (its noise floor).

The **robust trend** per weld is the trailing median of the last ``trend_window`` usable
welds (default 24, one blisk) relative to the baseline: trailing, so the value at weld k is
what the tool would have said after weld k, and a median, so single odd welds (a bad
recording, a cold valve) do not move it.

The **CUSUM** (Page's two-sided cumulative sum on the baseline-relative values in units of
the baseline scatter, allowance ``cusum_k``, decision interval ``cusum_h``) notices a level
change, such as the thesis's valve modification (figure 48); after an alarm the reference
moves to the new level and the sum restarts, so a gradual trend raises a sequence of alarms
and a step raises one. Which alarms are real steps is decided by the growth fit
(:mod:`lfwbatch.predict.forecast`), which keeps a step only where it explains the data.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Robust standard deviation from the median absolute deviation (normal data) [1].
MAD_TO_SIGMA = 1.4826


@dataclass(frozen=True)
class TrendSettings:
    """How a machine's history is read.

    ``baseline_welds``: usable welds forming the healthy baseline after the start or a
    service [welds]; ``trend_window``: welds in the trailing median [welds]; ``cusum_k``,
    ``cusum_h``: CUSUM allowance and decision interval [baseline standard deviations].
    """

    baseline_welds: int = 48
    trend_window: int = 24
    cusum_k: float = 1.0
    cusum_h: float = 10.0

    def __post_init__(self) -> None:
        if self.baseline_welds < 3:
            raise ValueError(f"baseline_welds must be at least 3, got {self.baseline_welds}")
        if self.trend_window < 1:
            raise ValueError(f"trend_window must be at least 1, got {self.trend_window}")
        if not (self.cusum_k >= 0 and self.cusum_h > 0):
            raise ValueError("cusum_k must be >= 0 and cusum_h > 0")


@dataclass(frozen=True)
class Baseline:
    """A segment's healthy reference: level [l/min], robust scatter [l/min], and the number
    of welds it was taken from."""

    level: float
    sigma: float
    welds: int


def robust_sigma(values: np.ndarray) -> float:
    """1.4826 x the median absolute deviation [same unit as ``values``]."""
    v = np.asarray(values, dtype=float)
    return float(MAD_TO_SIGMA * np.median(np.abs(v - np.median(v))))


def baseline(values: np.ndarray, settings: TrendSettings) -> Baseline:
    """The baseline of a segment from its first ``baseline_welds`` finite values.

    The scatter is floored at 1e-6 of the level (or 1e-9 l/min) so that a noise-free
    recording cannot make every later change infinitely significant.
    """
    v = np.asarray(values, dtype=float)
    first = v[np.isfinite(v)][: settings.baseline_welds]
    if first.size == 0:
        return Baseline(float("nan"), float("nan"), 0)
    level = float(np.median(first))
    sigma = max(robust_sigma(first), 1e-6 * abs(level), 1e-9)
    return Baseline(level, sigma, int(first.size))


def trailing_median(values: np.ndarray, window: int) -> np.ndarray:
    """Median of the last ``window`` finite values up to and including each position; NaN
    where no finite value has been seen yet (NaN inputs are skipped, not propagated)."""
    v = np.asarray(values, dtype=float)
    out = np.full(v.size, np.nan)
    seen: list[float] = []
    for i, x in enumerate(v):
        if np.isfinite(x):
            seen.append(float(x))
            if len(seen) > window:
                seen.pop(0)
        if seen:
            out[i] = float(np.median(seen))
    return out


@dataclass(frozen=True)
class Alarm:
    """A CUSUM alarm: raised at position ``alarm``, the change estimated at ``change``
    (where the sum last left zero), ``direction`` +1 (up) or -1 (down)."""

    change: int
    alarm: int
    direction: int


def cusum(z: np.ndarray, k: float, h: float, start: int = 0) -> list[Alarm]:
    """Two-sided CUSUM of standardised values ``z`` from position ``start``; NaN skipped.

    After an alarm the reference level moves to the mean of the values from the change to
    the alarm and both sums restart.
    """
    z = np.asarray(z, dtype=float)
    alarms: list[Alarm] = []
    ref = 0.0
    hi = lo = 0.0
    hi_start = lo_start = start
    for i in range(start, z.size):
        x = z[i]
        if not np.isfinite(x):
            continue
        if hi == 0.0:
            hi_start = i
        if lo == 0.0:
            lo_start = i
        hi = max(0.0, hi + (x - ref) - k)
        lo = max(0.0, lo - (x - ref) - k)
        if hi > h or lo > h:
            up = hi > h
            change = hi_start if up else lo_start
            alarms.append(Alarm(change, i, 1 if up else -1))
            seg = z[change : i + 1]
            ref = float(np.mean(seg[np.isfinite(seg)]))
            hi = lo = 0.0
    return alarms


def departure(inphase: np.ndarray, quadrature: np.ndarray, settings: TrendSettings) -> np.ndarray:
    """Each weld's change of the flow difference from its healthy baseline [l/min]: the
    distance of its (in-phase, quadrature) components (:func:`lfwbatch.predict.flows.components`)
    from their medians over the first ``baseline_welds`` usable welds; NaN where unusable.

    A machine's built-in mismatch is a fixed point in that plane and wear moves the point
    away from it, so the distance grows with wear whichever way the built-in mismatch
    points (the RMS of Q1B - Q1A would first fall where they are opposed).
    """
    c1 = np.asarray(inphase, dtype=float)
    c2 = np.asarray(quadrature, dtype=float)
    ok = np.isfinite(c1) & np.isfinite(c2)
    first = np.nonzero(ok)[0][: settings.baseline_welds]
    if first.size == 0:
        return np.full(c1.size, np.nan)
    return np.hypot(c1 - np.median(c1[first]), c2 - np.median(c2[first]))


def baseline_drift(
    t: np.ndarray, inphase: np.ndarray, quadrature: np.ndarray, settings: TrendSettings
) -> float | None:
    """How far the flow difference moved over the baseline welds [robust scatters]: per
    component (in phase, in quadrature), the Theil-Sen slope over the first
    ``baseline_welds`` usable welds times their span in welds (positions ``t``), divided by
    the robust scatter (1.4826 x MAD) of the residuals about that slope; the length of the
    vector of both. None until the baseline is whole.

    For independent welds each component's figure has a standard deviation of about
    sqrt(12 / n) (0.5 for 48 welds), so a flat baseline stays well under 1.
    """
    t = np.asarray(t, dtype=float)
    c = np.column_stack([np.asarray(inphase, dtype=float), np.asarray(quadrature, dtype=float)])
    ok = np.isfinite(t) & np.isfinite(c).all(axis=1)
    first = np.nonzero(ok)[0][: settings.baseline_welds]
    if first.size < settings.baseline_welds:
        return None
    t, c = t[first], c[first]
    i, j = np.triu_indices(t.size, 1)
    dt = t[j] - t[i]
    keep = dt > 0
    moved = []
    for y in c.T:
        slope = float(np.median((y[j] - y[i])[keep] / dt[keep]))
        scatter = max(robust_sigma(y - slope * t), 1e-6 * abs(float(np.median(y))), 1e-9)
        moved.append(slope * float(t[-1] - t[0]) / scatter)
    return float(np.hypot(*moved))
