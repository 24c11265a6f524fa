"""Which welds are fault-free: robust screening across the welds of one component.

A plant's archive is not labelled, and one faulty weld inside the maximum over welds would
raise the limit over its own fault for good. So before a weld enters the envelope it is
compared with the other welds in two ways, both in log scale (residual sizes are positive
and skewed) with robust spreads (1.4826 × median absolute deviation, floored):

- **statistics**: for every signal, detector kind (``level`` |r|, ``spike``), phase and
  statistic (RMS, peak), a weld whose value lies more than ``screen_z`` (8) spreads above
  the median (spread at least ``screen_min_spread`` = 0.3) is left out;
- **aligned envelopes**: for every signal, kind and aligned point, a weld whose envelope
  lies more than ``screen_envelope_z`` (7) spreads above the welds' median there (spread
  at least ``screen_envelope_spread`` = 0.8, at most ``screen_envelope_max_spread`` = 1)
  on at least ``screen_envelope_points`` (16) consecutive points of one phase is left
  out. This finds a localized burst (FC3's) that hardly moves a whole phase's RMS or
  peak; the stretch keeps one noisy point, or a transient that fault-free welds carry at
  slightly different places, from doing it; the ceiling keeps welds that scatter by
  decades where their residual is numerical noise (the servo drive in the forging hold)
  from hiding a burst 10⁵ times their median.

The reason names what stood out most (a statistic first, as before envelopes were
screened). Only high values count: a weld that fits the model better cannot mask a fault.
Median and MAD tolerate up to half the welds being outliers; with fewer than
``min_welds`` welds the screening is refused. The result depends only on the values,
never on the order of the welds.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from lfwbatch.channels import PHASES
from lfwbatch.errors import LimitsError
from lfwbatch.limits.settings import LimitSettings
from lfwbatch.limits.summary import KINDS

_MAD_TO_SIGMA = 1.4826
_STATS = ("RMS", "peak")


class WeldStatistics(Protocol):
    """Per-weld statistics: ``rms``/``peak`` of shape (signals, kinds, phases) and the
    aligned ``envelopes`` of shape (signals, kinds, phases × points per phase)."""

    weld_id: str
    signals: tuple[str, ...]
    rms: np.ndarray
    peak: np.ndarray
    envelopes: np.ndarray


@dataclass(frozen=True)
class ScreenVerdict:
    """The screening result of one weld; for a rejected weld what stood out: ``statistic``
    ``RMS``, ``peak`` or ``envelope`` (then ``where`` is the stretch's start and end as
    shares [0..1] of the phase)."""

    weld_id: str
    accepted: bool
    reason: str = ""
    z: float = 0.0
    signal: str = ""
    kind: str = ""
    phase: str = ""
    statistic: str = ""
    where: tuple[float, float] | None = None


def screen(
    candidates: Sequence[WeldStatistics],
    reference: Sequence[WeldStatistics],
    settings: LimitSettings,
    component: str = "",
) -> list[ScreenVerdict]:
    """Judge each candidate weld against all welds (reference ones already accepted + candidates).

    Returns one verdict per candidate, in the candidates' order.
    """
    pool = list(reference) + list(candidates)
    if len(pool) < settings.min_welds:
        raise LimitsError(
            f"screening needs at least {settings.min_welds} welds of component {component!r} "
            f"to tell a faulty weld from the others; got {len(pool)}: "
            f"add {settings.min_welds - len(pool)} more"
        )
    signals = sorted({s for w in pool for s in w.signals})
    points = settings.points_per_phase
    # (weld, signal, kind, phase, statistic) and (weld, signal, kind, phase, point)
    stats = _RobustZ(
        np.stack([_dense(w, signals) for w in pool]), settings.screen_min_spread, settings.min_welds
    )
    envelopes = _RobustZ(
        np.stack([_aligned(w, signals, points) for w in pool]),
        settings.screen_envelope_spread,
        settings.min_welds,
        settings.screen_envelope_max_spread,
    )
    verdicts = []
    offset = len(reference)
    for i, weld in enumerate(candidates):
        verdict = _by_statistics(weld.weld_id, offset + i, stats, signals, settings)
        if verdict.accepted:
            verdict = _by_envelope(weld.weld_id, offset + i, envelopes, signals, settings)
        verdicts.append(verdict)
    return verdicts


class _RobustZ:
    """Robust z of positive values across welds (axis 0) in log scale: ``(log − median) /
    spread``, the spread 1.4826 MAD clipped to [``floor``, ``ceiling``]; NaN where fewer
    than ``min_welds`` welds have a value > 0."""

    def __init__(
        self, values: np.ndarray, floor: float, min_welds: int, ceiling: float = np.inf
    ) -> None:
        with np.errstate(divide="ignore", invalid="ignore"):
            self.logs = np.where(values > 0, np.log(values), np.nan)
        self.counts = np.sum(np.isfinite(self.logs), axis=0)
        with warnings.catch_warnings():  # all-NaN slices (signal absent) give NaN, filtered below
            warnings.simplefilter("ignore", RuntimeWarning)
            self.median = np.nanmedian(self.logs, axis=0)
            mad = np.nanmedian(np.abs(self.logs - self.median), axis=0)
        spread = np.clip(_MAD_TO_SIGMA * np.nan_to_num(mad), floor, ceiling)
        self.z = (self.logs - self.median) / spread
        self.z[:, self.counts < min_welds] = np.nan

    def ratio(self, weld: int, index: tuple[int, ...]) -> float:
        """How many times the median weld ``weld``'s value at ``index`` is [1]."""
        return float(np.exp(self.logs[weld][index] - self.median[index]))


def _by_statistics(
    weld_id: str, row: int, stats: _RobustZ, signals: list[str], settings: LimitSettings
) -> ScreenVerdict:
    """The verdict of the per-phase statistics (RMS, peak) on pool weld ``row``."""
    z = np.nan_to_num(stats.z[row], nan=-np.inf)
    worst = tuple(int(v) for v in np.unravel_index(int(np.argmax(z)), z.shape))
    z_max = float(z[worst])
    if z_max <= settings.screen_z:
        return ScreenVerdict(weld_id, True)
    s, k, p, q = worst
    others = int(np.sum(z > settings.screen_z)) - 1
    what = f"residual {_STATS[q]}" if KINDS[k] == "level" else f"spike-detector {_STATS[q]}"
    reason = (
        f"{signals[s]} {what} in {PHASES[p]} is {stats.ratio(row, worst):.1f} times the median "
        f"of {int(stats.counts[worst])} welds (robust z {z_max:.1f} > {settings.screen_z:g})"
    )
    if others > 0:
        reason += (
            f"; {others} other signal/phase statistic{'s' if others > 1 else ''} also stand out"
        )
    return ScreenVerdict(weld_id, False, reason, z_max, signals[s], KINDS[k], PHASES[p], _STATS[q])


def _by_envelope(
    weld_id: str, row: int, env: _RobustZ, signals: list[str], settings: LimitSettings
) -> ScreenVerdict:
    """The verdict of the aligned envelopes on pool weld ``row``: the stretch of at least
    ``screen_envelope_points`` points of one phase, all above ``screen_envelope_z``, whose
    lowest z is highest."""
    n, limit = settings.screen_envelope_points, settings.screen_envelope_z
    z = np.nan_to_num(env.z[row], nan=-np.inf)  # (signal, kind, phase, point)
    held = sliding_window_view(z, n, axis=-1).min(axis=-1)  # z held over n points from each
    if not np.any(held > limit):
        return ScreenVerdict(weld_id, True)
    s, k, p, start = (int(v) for v in np.unravel_index(int(np.argmax(held)), held.shape))
    above = z[s, k, p] > limit
    first, last = start, start + n - 1
    while first > 0 and above[first - 1]:
        first -= 1
    while last + 1 < above.size and above[last + 1]:
        last += 1
    peak = first + int(np.argmax(z[s, k, p, first : last + 1]))
    points = z.shape[-1]
    share = (first / points, (last + 1) / points)
    others = int(np.sum(np.any(held > limit, axis=-1))) - 1
    what = "residual envelope" if KINDS[k] == "level" else "spike-detector envelope"
    z_held = float(held[s, k, p, start])
    reason = (
        f"{signals[s]} {what} in {PHASES[p]} is up to {env.ratio(row, (s, k, p, peak)):.0f} "
        f"times the median of {int(env.counts[s, k, p, peak])} welds from "
        f"{100 * share[0]:.0f} % to {100 * share[1]:.0f} % of the phase (robust z > {limit:g} "
        f"on {last - first + 1} of its {points} aligned points, up to {z[s, k, p, peak]:.1f})"
    )
    if others > 0:
        verb = "s also stand" if others > 1 else " also stands"
        reason += f"; {others} other signal/phase envelope{verb} out"
    return ScreenVerdict(
        weld_id, False, reason, z_held, signals[s], KINDS[k], PHASES[p], "envelope", share
    )


def _dense(weld: WeldStatistics, signals: list[str]) -> np.ndarray:
    """Statistics of one weld on the common signal list (NaN where it lacks a signal)."""
    rms, peak = np.asarray(weld.rms, dtype=np.float64), np.asarray(weld.peak, dtype=np.float64)
    expected = (len(weld.signals), len(KINDS), len(PHASES))
    if rms.shape != expected or peak.shape != expected:
        raise LimitsError(
            f"weld {weld.weld_id}: statistics have shape {rms.shape}/{peak.shape}, expected {expected}"
        )
    out = np.full((len(signals), len(KINDS), len(PHASES), 2), np.nan)
    index = {s: i for i, s in enumerate(signals)}
    for i, name in enumerate(weld.signals):
        out[index[name], :, :, 0] = rms[i]
        out[index[name], :, :, 1] = peak[i]
    return out


def _aligned(weld: WeldStatistics, signals: list[str], points: int) -> np.ndarray:
    """Aligned envelopes of one weld on the common signal list, (signal, kind, phase,
    point) (NaN where it lacks a signal)."""
    env = np.asarray(weld.envelopes, dtype=np.float64)
    expected = (len(weld.signals), len(KINDS), len(PHASES) * points)
    if env.shape != expected:
        raise LimitsError(
            f"weld {weld.weld_id}: aligned envelopes have shape {env.shape}, expected {expected}"
        )
    out = np.full((len(signals), len(KINDS), len(PHASES), points), np.nan)
    index = {s: i for i, s in enumerate(signals)}
    for i, name in enumerate(weld.signals):
        out[index[name]] = env[i].reshape(len(KINDS), len(PHASES), points)
    return out
