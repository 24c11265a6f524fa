"""The vector x the optimiser sees: shared parameters, and the weld friction fitted per weld.

The weld friction (Appendix 1's mu(v): peak, velocity of the peak, falling slope, floor)
is a property of each weld's material and surfaces, not of the machine: the synthetic
plant varies it by 3-5 % from weld to weld, and a real machine does too. Fitted as one
value for all welds, the machine's parameters bend to make up for each weld's own
friction: on the moved plant the fit-set cost then fell to 0.58 of the true values' and
the held-out errors rose (actuator leakage +29 %, falling slope +35 %). So the entries of
:data:`PER_WELD` that are fitted get one value per fit weld: the sheet takes their mean
(the machine's typical weld), and its interval is the mean's (Student t over the welds).

x is ``[shared..., per-weld name 1 for welds 1..W, per-weld name 2 ...]``, scaled by each
parameter's prior (:mod:`lfwbatch.calibrate.parameters`). The identifiability rules read
the shared columns with the per-weld ones profiled out (:meth:`Layout.profiled`: projected
off, weld by weld), which is the shared block of the full covariance.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.stats import t as student_t

from lfwbatch.batch.simulate import SimulateOptions
from lfwbatch.calibrate.evaluate import Problem
from lfwbatch.calibrate.parameters import Parameter

PER_WELD: tuple[str, ...] = ("weld.mu_max", "weld.v0", "weld.falling_slope", "weld.mu_floor")


@dataclass(frozen=True)
class Layout:
    """``params`` in x order (shared first) for ``welds`` fit welds."""

    params: tuple[Parameter, ...]
    welds: int

    @classmethod
    def of(cls, params: Sequence[Parameter], welds: int) -> Layout:
        shared = [p for p in params if p.name not in PER_WELD]
        return cls((*shared, *(p for p in params if p.name in PER_WELD)), welds)

    @property
    def shared(self) -> tuple[Parameter, ...]:
        return tuple(p for p in self.params if p.name not in PER_WELD)

    @property
    def per_weld(self) -> tuple[Parameter, ...]:
        return tuple(p for p in self.params if p.name in PER_WELD)

    def columns(self, p: Parameter) -> list[int]:
        """Where ``p`` sits in x (one index, or one per weld)."""
        i = self.params.index(p)
        n = len(self.shared)
        if i < n:
            return [i]
        start = n + (i - n) * self.welds
        return list(range(start, start + self.welds))

    def problem(
        self, options: SimulateOptions, transducers: bool = True, full_band: bool = False
    ) -> Problem:
        return Problem(
            options, tuple(p.name for p in self.params), tuple(p.scale for p in self.params),
            tuple(p.name for p in self.per_weld), self.welds, transducers, full_band,
        )  # fmt: skip

    def x(self, values: Mapping[str, np.ndarray]) -> np.ndarray:
        """x of SI ``values`` (an array per name, one entry or one per weld; a missing name
        is at its prior)."""
        out = []
        for p in self.params:
            n = len(self.columns(p))
            v = np.broadcast_to(np.asarray(values.get(p.name, p.prior), dtype=float), (n,))
            out.append(v / p.scale)
        return np.concatenate(out)

    def values(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """SI values of x, an array per name."""
        return {p.name: x[self.columns(p)] * p.scale for p in self.params}

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo = np.concatenate([[p.x(p.lower)] * len(self.columns(p)) for p in self.params])
        hi = np.concatenate([[p.x(p.upper)] * len(self.columns(p)) for p in self.params])
        return lo, hi

    def collapse(self, jac: np.ndarray) -> np.ndarray:
        """One column per parameter: a per-weld one's columns summed (every weld moved alike)."""
        return np.column_stack([jac[:, self.columns(p)].sum(axis=1) for p in self.params])

    def profiled(self, cols: np.ndarray, jac: np.ndarray, blocks: Sequence[slice]) -> np.ndarray:
        """``cols`` with each weld's rows projected off that weld's per-weld columns of ``jac``."""
        out = np.array(cols, dtype=float)
        if not self.per_weld:
            return out
        for w, b in enumerate(blocks):
            own = jac[b][:, [self.columns(p)[w] for p in self.per_weld]]
            u, sv, _ = np.linalg.svd(own, full_matrices=False)
            q = u[:, sv > 1e-12 * max(float(sv.max(initial=0.0)), 1e-300)]
            out[b] -= q @ (q.T @ out[b])
        return out


def weld_mean(values: np.ndarray) -> tuple[float, float]:
    """(mean, 95 % half-width) of per-weld values: Student t with W − 1 degrees of freedom."""
    w = len(values)
    if w < 2:
        return float(values[0]), float("inf")
    se = float(np.std(values, ddof=1)) / np.sqrt(w)
    return float(np.mean(values)), float(student_t.ppf(0.975, w - 1)) * se
