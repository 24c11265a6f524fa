"""Which welds are fault-free: robust screening across the welds of one component.

A plant's archive is not labelled, and one faulty weld inside the maximum over welds would
raise the limit over its own fault for good. So before a weld enters the envelope its
residual statistics are compared with those of the other welds: for every signal,
detector kind (``level`` |r|, ``spike``), phase and statistic (RMS, peak) the values
across welds are taken in log scale (residual sizes are positive and skewed), and a weld
whose value lies more than ``screen_z`` robust standard deviations above the median
(1.4826 × median absolute deviation, at least ``screen_min_spread``, i.e. 10 % by default)
is left out (8 by default), with the statistic that stood out most as its reason. Only high values count:
a weld that fits the model better than the others cannot mask a fault.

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

from lfwbatch.channels import PHASES
from lfwbatch.errors import LimitsError
from lfwbatch.limits.settings import LimitSettings
from lfwbatch.limits.summary import KINDS

_MAD_TO_SIGMA = 1.4826
_STATS = ("RMS", "peak")


class WeldStatistics(Protocol):
    """Per-weld statistics: ``rms``/``peak`` of shape (signals, kinds, phases)."""

    weld_id: str
    signals: tuple[str, ...]
    rms: np.ndarray
    peak: np.ndarray


@dataclass(frozen=True)
class ScreenVerdict:
    """The screening result of one weld; for a rejected weld the statistic that stood out."""

    weld_id: str
    accepted: bool
    reason: str = ""
    z: float = 0.0
    signal: str = ""
    kind: str = ""
    phase: str = ""
    statistic: str = ""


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
    values = np.stack([_dense(w, signals) for w in pool])  # (weld, signal, kind, phase, stat)
    with np.errstate(divide="ignore", invalid="ignore"):
        logs = np.where(values > 0, np.log(values), np.nan)
    counts = np.sum(np.isfinite(logs), axis=0)
    usable = counts >= settings.min_welds
    with warnings.catch_warnings():  # all-NaN slices (signal absent) give NaN, filtered below
        warnings.simplefilter("ignore", RuntimeWarning)
        median = np.nanmedian(logs, axis=0)
        mad = np.nanmedian(np.abs(logs - median), axis=0)
    spread = np.maximum(_MAD_TO_SIGMA * np.nan_to_num(mad), settings.screen_min_spread)
    z_all = (logs - median) / spread
    z_all[:, ~usable] = np.nan
    verdicts = []
    offset = len(reference)
    for i, weld in enumerate(candidates):
        z = np.nan_to_num(z_all[offset + i], nan=-np.inf)
        worst = np.unravel_index(int(np.argmax(z)), z.shape)
        z_max = float(z[worst])
        if z_max <= settings.screen_z:
            verdicts.append(ScreenVerdict(weld.weld_id, True))
            continue
        s, k, p, q = (int(v) for v in worst)
        ratio = float(np.exp(logs[offset + i][worst] - median[worst]))
        others = int(np.sum(z > settings.screen_z)) - 1
        what = f"residual {_STATS[q]}" if KINDS[k] == "level" else f"spike-detector {_STATS[q]}"
        reason = (
            f"{signals[s]} {what} in {PHASES[p]} is {ratio:.1f} times the median of "
            f"{int(counts[worst])} welds (robust z {z_max:.1f} > {settings.screen_z:g})"
        )
        if others > 0:
            reason += (
                f"; {others} other signal/phase statistic{'s' if others > 1 else ''} also stand out"
            )
        verdicts.append(
            ScreenVerdict(
                weld.weld_id,
                False,
                reason,
                z_max,
                signals[s],
                KINDS[k],
                PHASES[p],
                _STATS[q],
            )
        )
    return verdicts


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
