"""Settings of residual-limit building and fault detection, stored in the limits database.

One frozen :class:`LimitSettings` travels explicitly from the caller to every function of
``lfwbatch.limits``; the database keeps the values it was built with in its manifest. The
fields of :data:`BUILD_FIELDS` shape the stored envelopes, so they must be the same to use
or extend a database; the others (margin, persistence, screening, isolation) are defaults
that a caller may override at use with :func:`dataclasses.replace`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from lfwbatch.errors import LimitsError


@dataclass(frozen=True)
class LimitSettings:
    """Residual-limit and detection settings (SI units).

    Envelopes (thesis Appendix 6): ``hold_s`` [s] is how long the peak-hold keeps a peak of
    |r| before it decays with time constant ``decay_s`` [s]; ``points_per_phase`` is the
    number of points of each phase on the phase-aligned time base; ``margin`` [1] multiplies
    the maximum over welds when the limit is used.

    Detection (thesis 6.3): a trip becomes a fault when it lasts ``persistence_s`` [s]. The
    spike detector (6.3.4) differentiates the residual and high-passes it at
    ``spike_highpass_hz`` [Hz] (Butterworth of ``spike_order``, run forward and backward);
    its own envelope is used with ``spike_margin`` [1] and ``spike_persistence_s`` [s]
    (0 = one sample over the limit is a spike). The spike limit is never below a one-sided
    tolerance bound of the training welds' spike envelopes (:mod:`lfwbatch.limits.tolerance`),
    whose coverage does not depend on the number of welds: ``spike_false_alarm`` [1] is the
    per-weld false-alarm rate it allows, ``spike_confidence`` [1] the confidence of that
    coverage, ``spike_jitter_points`` the aligned points either side over which a weld's
    transient may move (about 6 ms in ramp down, 45 ms in burn off). Fault runs closer than
    ``episode_gap_s`` [s] form one episode (isolation features).

    Screening: a weld whose per-phase residual statistic lies more than ``screen_z`` robust
    standard deviations above the median of the welds (in log scale, spread at least
    ``screen_min_spread``) is left out; a component needs ``min_welds`` accepted welds. The
    threshold is high because some 200 statistics are tested per weld and a MAD taken from
    8 welds is itself uncertain; the floor is high because fault-free welds differ by up to
    9 times in their forging peaks, at the switch to load control. A weld is also left out
    where its aligned envelope lies more than ``screen_envelope_z`` spreads above the
    welds' median at each of ``screen_envelope_points`` consecutive points of a phase (1/16
    of it by default; spread at least ``screen_envelope_spread`` in log scale: a point's
    envelope scatters more than a phase's statistics, and fault-free transients jitter in
    place; at most ``screen_envelope_max_spread``, so that welds scattering by decades
    where their residual is numerical noise cannot hide a burst): a localized burst, such
    as FC3's, that whole-phase statistics do not see.

    Hold, decay, margin and the screening floor were set with ``benchmarks/fdi.py`` on the
    synthetic plant (docs/fdi-benchmark.md): no false alarm in 300 held-out fault-free
    welds, every thesis fault at its default magnitude detected and isolated.
    Isolation reports "unknown fault pattern" when the best signature scores below
    ``min_score`` [0..1].
    """

    hold_s: float = 0.015
    decay_s: float = 0.015
    points_per_phase: int = 256
    spike_highpass_hz: float = 100.0
    spike_order: int = 4
    margin: float = 1.4
    spike_margin: float = 2.0
    persistence_s: float = 0.003
    spike_persistence_s: float = 0.0
    spike_false_alarm: float = 0.01
    spike_confidence: float = 0.9
    spike_jitter_points: int = 8
    episode_gap_s: float = 0.25
    min_welds: int = 8
    screen_z: float = 8.0
    screen_min_spread: float = 0.3
    screen_envelope_z: float = 7.0
    screen_envelope_spread: float = 0.8
    screen_envelope_max_spread: float = 1.0
    screen_envelope_points: int = 16
    min_score: float = 0.6

    def __post_init__(self) -> None:
        problems = []
        positive = ("decay_s", "spike_highpass_hz", "margin", "spike_margin", "screen_z")
        positive += ("screen_min_spread", "screen_envelope_z", "screen_envelope_spread")
        positive += ("screen_envelope_max_spread",)
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                problems.append(f"{name} must be a finite number > 0, got {value!r}")
        for name in ("hold_s", "persistence_s", "spike_persistence_s", "episode_gap_s"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                problems.append(f"{name} must be a finite number >= 0, got {value!r}")
        for name, low in (("points_per_phase", 2), ("spike_order", 1), ("min_welds", 3)):
            value = getattr(self, name)
            if not (isinstance(value, int) and not isinstance(value, bool) and value >= low):
                problems.append(f"{name} must be an integer >= {low}, got {value!r}")
        for name in ("spike_false_alarm", "spike_confidence"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and 0 < value < 1):
                problems.append(f"{name} must lie strictly between 0 and 1, got {value!r}")
        low, high = self.screen_envelope_spread, self.screen_envelope_max_spread
        if isinstance(low, int | float) and isinstance(high, int | float) and high < low:
            problems.append(
                f"screen_envelope_max_spread ({high!r}) must be >= screen_envelope_spread ({low!r})"
            )
        value = self.screen_envelope_points
        if not (isinstance(value, int) and not isinstance(value, bool)
                and 1 <= value <= self.points_per_phase):  # fmt: skip
            problems.append(
                f"screen_envelope_points must be an integer from 1 to points_per_phase "
                f"({self.points_per_phase}), got {value!r}"
            )
        value = self.spike_jitter_points
        if not (isinstance(value, int) and not isinstance(value, bool) and value >= 0):
            problems.append(f"spike_jitter_points must be an integer >= 0, got {value!r}")
        if self.margin < 1 or self.spike_margin < 1:
            problems.append("margin and spike_margin must be >= 1 (a limit below the learnt one)")
        if not 0 <= self.min_score <= 1:
            problems.append(f"min_score must lie in [0, 1], got {self.min_score!r}")
        if problems:
            raise LimitsError("invalid limit settings: " + "; ".join(problems))

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able dict of every field."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "limit settings") -> LimitSettings:
        """Settings from a dict; an unknown key is an error naming the allowed ones."""
        allowed = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - allowed)
        if unknown:
            raise LimitsError(
                f"{where}: unknown key(s) {', '.join(unknown)}; allowed: {', '.join(sorted(allowed))}"
            )
        return cls(**data)

    def build_key(self) -> dict[str, Any]:
        """The fields that shape stored envelopes (must match to use or extend a database)."""
        return {name: getattr(self, name) for name in BUILD_FIELDS}


#: Fields fixed when a database is built: changing them needs ``lfwbatch limits rebuild``.
BUILD_FIELDS: tuple[str, ...] = (
    "hold_s",
    "decay_s",
    "points_per_phase",
    "spike_highpass_hz",
    "spike_order",
)
