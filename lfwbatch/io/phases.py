"""Weld-cycle phases found in the recording itself (contract "Weld cycle", thesis figure 10).

Phases, in order and without gaps: ``contact``, ``ramp_up``, ``conditioning``, ``burn_off``,
``ramp_down``, ``forging``; ``oscillation`` is ``ramp_up`` through ``ramp_down``. Each phase is
the half-open interval [start, end) [s]; the last one also holds the last sample.

The rules never use recipe durations (real welds end burn-off on upset, not on a clock):

- *Envelope*: the sliding maximum of ``|command_position_m|`` over 0.6 oscillation periods
  (a window that always holds one peak of ``|sin|``). The frequency is the metadata
  ``frequency_hz`` when the command's zero crossings agree with it within 10 %, otherwise
  the crossings' frequency. The amplitude ``A`` is the median envelope where the envelope
  is at least 90 % of its maximum.
- *Ramp up*: a straight line fitted to the envelope between its first 10 % and first 90 %
  crossings of ``A``; ramp up starts where the line is 0 and ends where it reaches ``A``.
  *Ramp down* likewise from the last 90 % and last 10 % crossings.
- *Forging* starts at the switch to load control (``control_mode`` rising to 1 after ramp
  up) where ``control_mode`` is recorded and the switch comes after the ramp-down start;
  otherwise where the command stops moving for good (the first sample of its last constant
  run: the controller's command is digital and holds still in load control) when that lies
  within one period of where the ramp-down line reaches 0, and else there. The line alone
  ends 2.2 ms late on a synthetic weld (2.5-2.8 ms on the tests' factory welds), and the
  model's late switch made a false loose-wire (fc3) trip in ``diagnose``. Ramp down ends
  where forging starts.
- *Burn-off* starts where the upset rate, a centred difference of ``upset_m`` over
  ``W = max(5 periods, 50 ms)``, first reaches half the steady burn-off rate and then stays
  at or above it for at least ``W`` (or to the ramp-down start). The steady burn-off rate is
  the median upset rate over the last quarter of the full-amplitude hold, which always lies
  in burn-off because welds end burn-off on upset. For a sharp onset the half-rate point of
  the centred difference is exactly the onset.
- Where ``upset_m`` is absent, or grows less than 10 µm during the hold, conditioning and
  burn-off are reported as **one phase named ``conditioning``**: it spans the whole hold,
  ``burn_off`` is empty (start = end = ramp-down start), ``combined_burn_off`` is True and
  ``notes`` says so.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass
from typing import Any

import numpy as np

from lfwbatch.channels import OSCILLATION, OSCILLATION_PHASES, PHASES
from lfwbatch.dsp.running import running_max
from lfwbatch.errors import RecordingError
from lfwbatch.io.repair import runs
from lfwbatch.io.weld import Weld

#: Envelope window [periods]: more than half a period, so it always holds a peak of |sin|.
ENVELOPE_WINDOW_PERIODS = 0.6
#: Envelope levels [1 of A] bounding the straight-line fit of a ramp.
RAMP_FIT_LOW, RAMP_FIT_HIGH = 0.1, 0.9
#: Upset-rate window: at least this many periods and this many seconds.
RATE_WINDOW_PERIODS, RATE_WINDOW_MIN_S = 5.0, 0.05
#: Burn-off starts where the upset rate reaches this fraction of the steady rate [1].
BURN_OFF_RATE_FRACTION = 0.5
#: Less upset than this during the hold [m] means no burn-off can be told apart.
MIN_BURN_OFF_M = 10e-6
#: Metadata frequency accepted when the command's crossings agree within this [1].
FREQUENCY_TOLERANCE = 0.1

COMBINED_NOTE = (
    "conditioning and burn-off are reported as one phase, 'conditioning' (burn_off is empty)"
)


@dataclass(frozen=True)
class WeldPhases:
    """Phase boundaries of one weld.

    ``edges`` [s] are the 7 boundaries: recording start, ramp-up start, conditioning start,
    burn-off start, ramp-down start, forging start, recording end.
    """

    edges: tuple[float, ...]
    frequency_hz: float
    amplitude_m: float
    combined_burn_off: bool
    notes: tuple[str, ...] = ()

    @property
    def boundaries(self) -> dict[str, tuple[float, float]]:
        """``{phase: (start_s, end_s)}`` in :data:`~lfwbatch.channels.PHASES` order."""
        return {p: (self.edges[i], self.edges[i + 1]) for i, p in enumerate(PHASES)}

    def span(self, phase: str) -> tuple[float, float]:
        """(start, end) [s] of a phase id or of ``oscillation``."""
        if phase == OSCILLATION:
            return self.edges[1], self.edges[5]
        if phase not in PHASES:
            raise RecordingError(
                f"unknown phase {phase!r}; phases: {', '.join(PHASES)}, {OSCILLATION}"
            )
        i = PHASES.index(phase)
        return self.edges[i], self.edges[i + 1]

    def phase_index(self, time_s: np.ndarray) -> np.ndarray:
        """Index into PHASES of every time [s] (before the start: 0, after the end: 5)."""
        return np.searchsorted(np.asarray(self.edges[1:6]), time_s, side="right")

    def mask(self, phase: str, time_s: np.ndarray) -> np.ndarray:
        """Boolean array: which of ``time_s`` [s] lie in ``phase`` (or ``oscillation``)."""
        idx = self.phase_index(np.asarray(time_s))
        if phase == OSCILLATION:
            return (idx >= PHASES.index(OSCILLATION_PHASES[0])) & (
                idx <= PHASES.index(OSCILLATION_PHASES[-1])
            )
        self.span(phase)  # validates the name
        return idx == PHASES.index(phase)

    def index_ranges(self, time_s: np.ndarray) -> dict[str, tuple[int, int]]:
        """``{phase: (i0, i1)}`` sample slices of every phase and of ``oscillation``,
        consistent with :meth:`mask` for increasing ``time_s``."""
        t = np.asarray(time_s)
        cuts = np.searchsorted(t, np.asarray(self.edges[1:6]), side="left")
        bounds = [0, *(int(c) for c in cuts), len(t)]
        out = {p: (bounds[i], bounds[i + 1]) for i, p in enumerate(PHASES)}
        out[OSCILLATION] = (bounds[1], bounds[5])
        return out

    def aligned_time(self, time_s: np.ndarray) -> np.ndarray:
        """Phase-aligned time: phase index + fraction of that phase elapsed, in [0, 6]."""
        t = np.asarray(time_s, dtype=np.float64)
        idx = np.minimum(self.phase_index(t), len(PHASES) - 1)
        edges = np.asarray(self.edges)
        start, end = edges[idx], edges[idx + 1]
        length = end - start
        frac = np.divide(t - start, length, out=np.zeros_like(t), where=length > 0)
        return idx + np.clip(frac, 0.0, 1.0)

    def to_dict(self) -> dict[str, Any]:
        return {
            "phases": {p: {"start_s": s, "end_s": e} for p, (s, e) in self.boundaries.items()},
            OSCILLATION: dict(zip(("start_s", "end_s"), self.span(OSCILLATION), strict=True)),
            "frequency_hz": self.frequency_hz,
            "amplitude_m": self.amplitude_m,
            "combined_burn_off": self.combined_burn_off,
            "notes": list(self.notes),
        }


def _filled(x: np.ndarray) -> np.ndarray | None:
    nan = np.isnan(x)
    if not nan.any():
        return x
    if nan.all():
        return None
    idx = np.arange(len(x))
    return np.interp(idx, idx[~nan], x[~nan])


def _crossing_frequency(c: np.ndarray, t: np.ndarray) -> float | None:
    """Frequency [Hz] from the zero crossings where |c| has been above half its peak."""
    big = np.flatnonzero(np.abs(c) >= 0.5 * np.abs(c).max())
    i0, i1 = big[0], big[-1]
    if i1 <= i0:
        return None
    sign = np.signbit(c[i0 : i1 + 1])
    crossings = int(np.count_nonzero(sign[1:] != sign[:-1]))
    if crossings < 2:
        return None
    return crossings / (2.0 * (t[i1] - t[i0]))


def _frequency(c: np.ndarray, t: np.ndarray, metadata: dict[str, Any], notes: list[str]) -> float:
    estimate = _crossing_frequency(c, t)
    meta = metadata.get("frequency_hz")
    if isinstance(meta, int | float) and not isinstance(meta, bool) and meta > 0:
        if estimate is None or abs(estimate - meta) <= FREQUENCY_TOLERANCE * meta:
            return float(meta)
        notes.append(
            f"frequency_hz {meta:g} Hz in the metadata disagrees with the command "
            f"({estimate:.4g} Hz); the command's frequency is used"
        )
        return estimate
    if estimate is None:
        raise RecordingError("command_position_m does not oscillate: no frequency can be found")
    notes.append(f"no frequency_hz in the metadata; {estimate:.4g} Hz from the command")
    return estimate


def _ramp(t: np.ndarray, env: np.ndarray, amp: float, rising: bool) -> tuple[float, float]:
    """(time at 0, time at amp) [s] of the straight line fitted to one ramp of the envelope."""
    low = np.flatnonzero(env >= RAMP_FIT_LOW * amp)
    high = np.flatnonzero(env >= RAMP_FIT_HIGH * amp)
    i0, i1 = (low[0], high[0]) if rising else (high[-1], low[-1])
    if i1 - i0 >= 3:
        slope, intercept = np.polyfit(t[i0 : i1 + 1], env[i0 : i1 + 1], 1)
        if (slope > 0) == rising and slope != 0:
            return -intercept / slope, (amp - intercept) / slope
    mid = t[(i0 + i1) // 2]  # a step: no ramp to fit
    return mid, mid


def _load_control_switch(
    weld: Weld, t: np.ndarray, after_s: float, ramp_down_s: float, notes: list[str]
) -> float | None:
    mode = weld.channels.get("control_mode")
    if mode is None:
        return None
    load = np.nan_to_num(mode, nan=0.0) >= 0.5
    rises = np.flatnonzero(load[1:] & ~load[:-1]) + 1
    rises = rises[t[rises] > after_s]
    if not len(rises):
        notes.append("control_mode does not switch to load control after ramp up")
        return None
    switch = float(t[rises[0]])
    if switch < ramp_down_s:
        notes.append(
            f"control_mode switches to load control at {switch:.4g} s, before the command ramps "
            "down; forging starts where the command reaches zero"
        )
        return None
    return switch


def _burn_off_start(
    weld: Weld, t: np.ndarray, hold: tuple[float, float], f: float, notes: list[str]
) -> float | None:
    """Start of burn-off [s] by the upset-rate rule, or None (with a note) when it cannot be
    told apart from conditioning."""
    upset = weld.channels.get("upset_m")
    if upset is None:
        notes.append("upset_m is not recorded: " + COMBINED_NOTE)
        return None
    u = _filled(upset)
    if u is None:
        notes.append("upset_m holds no samples: " + COMBINED_NOTE)
        return None
    window = max(RATE_WINDOW_PERIODS / f, RATE_WINDOW_MIN_S)
    h = max(1, int(round(window / 2 * weld.sample_rate_hz)))
    i0, i1 = np.searchsorted(t, hold, side="left")
    lo, hi = max(int(i0), h), min(int(i1), len(t) - h)
    if hi - lo < 4:
        notes.append(
            "the full-amplitude hold is too short to find the burn-off start: " + COMBINED_NOTE
        )
        return None
    idx = np.arange(lo, hi)
    rate = (u[idx + h] - u[idx - h]) / (t[idx + h] - t[idx - h])
    tail = t[idx] >= hold[1] - 0.25 * (hold[1] - hold[0])
    inside = tail & (idx + h < i1)  # windows that stay within the hold
    for choice in (inside, tail, np.ones_like(tail)):
        if choice.any():
            steady = float(np.median(rate[choice]))
            break
    grown = steady * (hold[1] - hold[0])
    if not steady > 0 or grown < MIN_BURN_OFF_M:
        notes.append(f"upset_m grows only {grown * 1e6:.3g} µm during the hold: " + COMBINED_NOTE)
        return None
    half = BURN_OFF_RATE_FRACTION * steady
    starts, lengths = runs(rate >= half)
    lasting = (lengths >= 2 * h) | (starts + lengths == len(rate))
    j = int(starts[np.argmax(lasting)] if lasting.any() else starts[np.argmax(lengths)])
    if j == 0:
        return hold[0]
    r0, r1 = rate[j - 1], rate[j]
    frac = (half - r0) / (r1 - r0) if r1 != r0 else 0.0
    return float(t[idx[j - 1]] + frac * (t[idx[j]] - t[idx[j - 1]]))


#: Phases already found, per weld object: a :class:`Weld` is an immutable value (a change
#: makes a new one), and a nightly weld asks for its phases in the gate, the simulation's
#: forging start, validation, diagnosis and the flow difference (1.8 ms each at 2048 Hz).
_FOUND: weakref.WeakKeyDictionary[Weld, WeldPhases] = weakref.WeakKeyDictionary()


def _command_still(t: np.ndarray, c: np.ndarray, amp: float, line_s: float, f: float) -> float:
    """Where the command ``c`` stops moving for good [s]: the first sample of its last run
    within a millionth of ``amp`` of its final value, if that lies within one period of
    ``line_s`` (the ramp-down line's 0, returned otherwise: a noisy command never holds)."""
    moving = np.flatnonzero(np.abs(c - c[-1]) > 1e-6 * amp)
    if not moving.size or moving[-1] + 1 >= len(t):
        return line_s
    still = float(t[moving[-1] + 1])
    return still if abs(still - line_s) <= 1.0 / f else line_s


def detect_phases(weld: Weld) -> WeldPhases:
    """The weld-cycle phases of ``weld`` by the rules of this module's docstring (found
    once per weld object).

    Raises :class:`~lfwbatch.errors.RecordingError` when the command does not oscillate.
    """
    found = _FOUND.get(weld)
    if found is None:
        found = _FOUND[weld] = _detect(weld)
    return found


def _detect(weld: Weld) -> WeldPhases:
    where = weld.source or weld.metadata.get("weld_id", "weld")
    if "command_position_m" not in weld.channels or len(weld.time_s) < 4:
        raise RecordingError(f"{where}: no command_position_m samples to find the phases from")
    t = np.asarray(weld.time_s, dtype=np.float64)
    c = _filled(np.asarray(weld["command_position_m"], dtype=np.float64))
    if c is None or not np.abs(c).max() > 0:
        raise RecordingError(f"{where}: command_position_m never leaves zero: no oscillation")
    notes: list[str] = []
    try:
        f = _frequency(c, t, weld.metadata, notes)
    except RecordingError as exc:
        raise RecordingError(f"{where}: {exc}") from None
    size = max(3, math.ceil(ENVELOPE_WINDOW_PERIODS * weld.sample_rate_hz / f))
    env = running_max(np.abs(c), size, before=size // 2)  # centred, ends held
    amp = float(np.median(env[env >= RAMP_FIT_HIGH * env.max()]))
    start, end = float(t[0]), float(t[-1])

    def clip(x: float, lo: float) -> float:
        return float(min(max(x, lo), end))

    ru0, ru1 = _ramp(t, env, amp, rising=True)
    rd1, rd0 = _ramp(t, env, amp, rising=False)
    ru0 = clip(ru0, start)
    ru1 = clip(ru1, ru0)
    rd0 = clip(rd0, ru1)
    rd1 = clip(rd1, rd0)
    switch = _load_control_switch(weld, t, ru1, rd0, notes)
    if switch is None:
        rd1 = clip(_command_still(t, c, amp, rd1, f), rd0)
    else:
        if abs(switch - rd1) > 1.0 / f:
            notes.append(
                f"the switch to load control ({switch:.4g} s) is {switch - rd1:+.3g} s from the "
                "end of the command ramp down; forging starts at the switch"
            )
        rd1 = clip(switch, rd0)
    bo = _burn_off_start(weld, t, (ru1, rd0), f, notes)
    combined = bo is None
    bo = rd0 if bo is None else clip(bo, ru1)
    bo = min(bo, rd0)
    return WeldPhases(
        edges=(start, ru0, ru1, bo, rd0, rd1, end),
        frequency_hz=float(f),
        amplitude_m=amp,
        combined_burn_off=combined,
        notes=tuple(notes),
    )
