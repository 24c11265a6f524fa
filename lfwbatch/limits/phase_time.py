"""Phase-aligned time base: each weld phase mapped onto its own normalised time.

Welds of one component differ in length (burn-off ends on upset, not on a clock), so
limits learnt from several welds are kept on an aligned grid: phase k of
:data:`lfwbatch.channels.PHASES` covers the aligned coordinate u in [k, k+1), split into
``points_per_phase`` equal bins. Phase boundaries come as a mapping
``{phase: (start_s, end_s)}``; phase k runs from its start to the next phase's start (the
last to its end), so small gaps or overlaps between the given intervals do not matter.
Samples before the first phase or after the last fall into the first or last bin.

Weld → aligned takes the maximum of the samples in each bin (no peak is lost); an empty
bin (a phase shorter than its bins) takes the value interpolated at the bin's centre.
Aligned → weld interpolates linearly between bin edges whose value is the larger of the
two bins they separate, so a weld's own envelope taken to the grid and back is never
lowered: ``to_weld(to_aligned(e)) >= e`` sample by sample.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from lfwbatch.channels import OSCILLATION, PHASES
from lfwbatch.errors import LimitsError

#: The minimal phase protocol: phase id -> (start_s, end_s) [s] on the weld's time base.
PhaseTimes = Mapping[str, tuple[float, float]]


@dataclass(frozen=True, eq=False)
class GridPosition:
    """Where each sample of a weld sits on the grid: between bin edges ``index`` and
    ``index + 1``, the fraction ``weight`` [1] of the way (one per weld, for every signal)."""

    index: np.ndarray
    weight: np.ndarray


@dataclass(frozen=True)
class PhaseGrid:
    """The aligned grid: ``points_per_phase`` bins for each phase of ``phases``."""

    points_per_phase: int = 256
    phases: tuple[str, ...] = PHASES

    @property
    def size(self) -> int:
        """Number of aligned points (all phases)."""
        return self.points_per_phase * len(self.phases)

    def boundaries(self, phases: PhaseTimes) -> np.ndarray:
        """Phase boundaries [s]: the start of each phase and the end of the last."""
        missing = [p for p in self.phases if p not in phases]
        unknown = sorted(set(phases) - set(self.phases) - {OSCILLATION})
        if missing or unknown:
            raise LimitsError(
                f"phase boundaries: missing {missing or 'none'}, unknown {unknown or 'none'}; "
                f"expected the phases {', '.join(self.phases)}"
            )
        try:
            spans = [(float(phases[p][0]), float(phases[p][1])) for p in self.phases]
        except (TypeError, ValueError, IndexError) as exc:
            raise LimitsError(f"phase boundaries must be (start_s, end_s) pairs: {exc}") from None
        starts = np.array([s for s, _ in spans] + [spans[-1][1]])
        bad = [p for p, (s, e) in zip(self.phases, spans, strict=True) if not e >= s]
        if bad or not np.all(np.isfinite(starts)) or np.any(np.diff(starts) < 0):
            raise LimitsError(
                "phase boundaries must be finite, end >= start, and the phases in the order "
                f"{', '.join(self.phases)}; got {dict(zip(self.phases, spans, strict=True))}"
            )
        return starts

    def coordinate(self, time_s: np.ndarray, phases: PhaseTimes) -> np.ndarray:
        """Aligned coordinate u [phase units] of each time [s], in [0, number of phases)."""
        b = self.boundaries(phases)
        t = np.asarray(time_s, dtype=np.float64)
        n = len(self.phases)
        k = np.clip(np.searchsorted(b, t, side="right") - 1, 0, n - 1)
        width = b[k + 1] - b[k]
        with np.errstate(divide="ignore", invalid="ignore"):
            frac = np.where(width > 0, (t - b[k]) / width, 0.0)
        u = k + np.clip(frac, 0.0, 1.0)
        return np.minimum(u, np.nextafter(float(n), 0.0))

    def time_of(self, u: np.ndarray, phases: PhaseTimes) -> np.ndarray:
        """Weld time [s] of aligned coordinates ``u`` (inverse of :meth:`coordinate`)."""
        b = self.boundaries(phases)
        u = np.asarray(u, dtype=np.float64)
        k = np.clip(np.floor(u).astype(np.int64), 0, len(self.phases) - 1)
        return b[k] + (u - k) * (b[k + 1] - b[k])

    def bin_index(self, time_s: np.ndarray, phases: PhaseTimes) -> np.ndarray:
        """Aligned bin of each sample (non-decreasing for increasing time)."""
        u = self.coordinate(time_s, phases)
        return np.minimum((u * self.points_per_phase).astype(np.int64), self.size - 1)

    def to_aligned(self, values: np.ndarray, time_s: np.ndarray, phases: PhaseTimes) -> np.ndarray:
        """Weld signal → aligned grid, maximum within each bin (same unit as ``values``)."""
        v = np.nan_to_num(np.asarray(values, dtype=np.float64), nan=0.0)
        t = np.asarray(time_s, dtype=np.float64)
        if v.shape != t.shape or v.ndim != 1 or v.size < 2:
            raise LimitsError(
                f"signal and time_s must be 1-D of the same length >= 2, got {v.shape} and {t.shape}"
            )
        bins = self.bin_index(t, phases)
        out = np.empty(self.size)
        filled = np.zeros(self.size, dtype=bool)
        first = np.flatnonzero(np.r_[True, np.diff(bins) != 0])
        out[bins[first]] = np.maximum.reduceat(v, first)
        filled[bins[first]] = True
        if not filled.all():
            empty = np.flatnonzero(~filled)
            centre_u = (empty + 0.5) / self.points_per_phase
            out[empty] = np.interp(self.time_of(centre_u, phases), t, v)
        return out

    def position(self, time_s: np.ndarray, phases: PhaseTimes) -> GridPosition:
        """Each time's place between the bin edges (:meth:`to_weld`'s interpolation)."""
        x = self.coordinate(time_s, phases) * self.points_per_phase
        index = np.minimum(x.astype(np.int64), self.size - 1)
        return GridPosition(index, x - index)

    def to_weld(
        self,
        aligned: np.ndarray,
        time_s: np.ndarray,
        phases: PhaseTimes,
        position: GridPosition | None = None,
    ) -> np.ndarray:
        """Aligned grid → weld time base, linear between max-of-neighbours bin edges (the
        arithmetic of ``np.interp``); ``position``: :meth:`position` of ``time_s`` when the
        caller has it already."""
        a = np.asarray(aligned, dtype=np.float64)
        if a.shape != (self.size,):
            raise LimitsError(f"aligned signal must have {self.size} points, got shape {a.shape}")
        edges = np.empty(self.size + 1)
        edges[0], edges[-1] = a[0], a[-1]
        edges[1:-1] = np.maximum(a[:-1], a[1:])
        at = self.position(time_s, phases) if position is None else position
        low = edges[at.index]
        return low + at.weight * (edges[1:][at.index] - low)

    def phase_at(self, time_s: float, phases: PhaseTimes) -> str:
        """The phase id a time [s] falls in (first/last phase outside the weld cycle)."""
        k = int(self.coordinate(np.array([time_s]), phases)[0])
        return self.phases[k]

    def phase_slices(self, time_s: np.ndarray, phases: PhaseTimes) -> dict[str, slice]:
        """Sample index range of each phase on the weld time base."""
        b = self.boundaries(phases)
        idx = np.searchsorted(np.asarray(time_s, dtype=np.float64), b, side="left")
        idx[-1] = len(time_s)  # samples after the last end belong to the last phase
        idx[0] = 0
        return {p: slice(int(idx[i]), int(idx[i + 1])) for i, p in enumerate(self.phases)}
