"""Explain the located mismatch: rank the candidates by their own signatures, fit the best.

Ranking (:func:`scan`): each candidate's magnitude is set, one at a time, to a few values
on a grid from its probe value up (both signs where its bounds allow), every training weld
is simulated there, and the candidate's score is the largest share of the training
objective (:func:`lfwbatch.discover.phase_free.objective`) that one grid
value removes. The signature is the model's own response to the term, never typed in. The
per-weld sums of squares are kept, so the bootstrap can re-rank without simulating again.

Fitting (:func:`fit`): the candidate's parameters, scaled to order one by their grid value,
bounded, by ``scipy.optimize.least_squares`` (trust region reflective, 2-point Jacobian)
from the best grid value. Its ``ci95`` comes from the weld-to-weld spread of one-weld
linearised estimates at the solution (the samples within a weld are not independent).
The same linearisation, restricted to each phase's samples, says what each phase alone
would make of the candidate's magnitude (:func:`by_phase`): a physical constant of the
machine comes out the same in every phase that informs it, a term standing in for other
physics does not (:mod:`lfwbatch.discover.accept`, rule 6).

The calibrated values were fitted on welds that carry the missing effect, so they have
taken up what of it they could (a cross-port bleed looks partly like a lower flow gain, a
friction partly like a stiffer oil). A candidate is therefore fitted with them free
(:class:`Nuisance`): their Jacobian at the current values (one finite-difference run per
value and weld) is projected out of every residual (variable projection, linearised), and
the fit's values include their re-estimates, so the held-out welds judge candidate and
re-calibrated values together, as the written sheet will hold them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from lfwbatch.channels import PHASES
from lfwbatch.discover.engine import Setup, residuals, weld
from lfwbatch.discover.library import Candidate
from lfwbatch.discover.phase_free import independent_rows

#: Grid factors of the probe value the scan tries.
GRID = (1.0, 4.0, 16.0)
#: Largest number of least-squares evaluations per fit.
MAX_NFEV = 12
#: Relative step of the calibrated values' finite-difference Jacobian.
NUISANCE_STEP = 0.01
#: Student t quantile (two-sided 95 %) for few welds, by degrees of freedom (then 1.96).
T95 = {1: 12.71, 2: 4.30, 3: 3.18, 4: 2.78, 5: 2.57, 6: 2.45, 7: 2.36, 8: 2.31, 9: 2.26, 10: 2.23}


class RunFailed(Exception):
    """A model run failed at the values tried (the scan skips that value)."""


@dataclass(frozen=True)
class Scan:
    """A candidate's grid: the values tried (its magnitude, SI), per value the per-weld
    sums of squares ``sse[value, weld]``, and the base's per-weld sums ``base``."""

    candidate: Candidate
    values: tuple[float, ...]
    sse: np.ndarray
    base: np.ndarray

    def reduction(self, weights: np.ndarray | None = None) -> tuple[float, float]:
        """(best share of the objective removed, the magnitude that does it) with weld
        ``weights`` (bootstrap counts; None: every weld once)."""
        w = np.ones(len(self.base)) if weights is None else weights
        b = float(self.base @ w)
        if not self.values or b <= 0:
            return 0.0, 0.0
        tot = self.sse @ w
        j = int(np.argmin(tot))
        return max(1.0 - float(tot[j]) / b, 0.0), self.values[j]


def grid(c: Candidate) -> tuple[float, ...]:
    """The magnitudes the scan tries for ``c`` (within its bounds)."""
    f = c.params[0]
    out = [f.probe * g for g in GRID]
    if f.low < 0 < f.high:
        out += [-v for v in out]
    return tuple(float(np.clip(v, f.low, f.high)) for v in out)


def values_of(c: Candidate, x: Sequence[float]) -> dict[str, float]:
    """Model values [SI] for the candidate's parameters at ``x`` (SI, in order)."""
    out: dict[str, float] = {}
    for f, v in zip(c.params, x, strict=True):
        out.update(f.values(v))
    return out


def defaults(c: Candidate, magnitude: float) -> list[float]:
    """The candidate's parameters with its magnitude at ``magnitude``, others at probe."""
    return [magnitude, *(f.probe for f in c.params[1:])]


def sse_of(rs: Sequence[np.ndarray | None]) -> np.ndarray:
    """Per-weld sums of squares (inf for a failed run)."""
    return np.array([np.inf if r is None else float(r @ r) for r in rs])


def scan(
    candidates: Sequence[Candidate],
    paths: Sequence[str],
    base: Mapping[str, float],
    base_sse: np.ndarray,
    setup: Setup,
    jobs: int,
    tick=lambda n: None,
) -> list[Scan]:
    """Every candidate's grid on the training welds ``paths`` at the ``base`` values."""
    items, index = [], []
    for c in candidates:
        for v in grid(c):
            for p in paths:
                items.append((p, {**base, **values_of(c, defaults(c, v))}))
                index.append((c.effect, v))
    rs = residuals(items, setup, jobs)
    tick(len(items))
    out = []
    n = len(paths)
    k = 0
    for c in candidates:
        vals, rows = [], []
        for v in grid(c):
            row = sse_of(rs[k : k + n])
            k += n
            if np.all(np.isfinite(row)):
                vals.append(v)
                rows.append(row)
        sse = np.array(rows) if rows else np.zeros((0, n))
        out.append(Scan(c, tuple(vals), sse, base_sse))
    return out


@dataclass(frozen=True, eq=False)
class Nuisance:
    """The calibrated values refitted beside a candidate: their names, SI values at the
    base, and the orthonormal basis ``q`` of their Jacobian columns (relative steps) with
    the map ``back`` from its coordinates to relative changes of the values."""

    names: tuple[str, ...]
    base: tuple[float, ...]
    q: np.ndarray
    back: np.ndarray

    def project(self, r: np.ndarray) -> np.ndarray:
        """``r`` with the part the calibrated values can take removed."""
        return r - self.q @ (self.q.T @ r)

    def values(self, r: np.ndarray) -> dict[str, float]:
        """The calibrated values [SI] that remove what they can of residual ``r``."""
        rel = -self.back @ (self.q.T @ r)
        return {n: b * (1.0 + float(d)) for n, b, d in zip(self.names, self.base, rel, strict=True)}


def nuisance(
    names: Sequence[str],
    paths: Sequence[str],
    base: Mapping[str, float],
    base_res: Sequence[np.ndarray],
    setup: Setup,
    jobs: int,
    tick=lambda n: None,
) -> Nuisance | None:
    """The :class:`Nuisance` of the calibrated values ``names`` (model parameters, SI) on
    the training welds at the ``base`` values whose residuals are ``base_res`` (None when
    there are none or a run fails)."""
    if not names:
        return None
    from lfwbatch.discover.engine import model_for

    model = model_for(setup)
    at = {n: float(base.get(n, model.value(n))) for n in names}
    items = [(p, {**base, n: at[n] * (1.0 + NUISANCE_STEP)}) for n in names for p in paths]
    rs = residuals(items, setup, jobs)
    tick(len(items))
    if any(r is None for r in rs):
        return None
    r0 = np.concatenate(base_res)
    k = len(paths)
    cols = [
        (np.concatenate(rs[i * k : (i + 1) * k]) - r0) / NUISANCE_STEP for i in range(len(names))
    ]
    q, rr = np.linalg.qr(np.column_stack(cols))
    return Nuisance(tuple(names), tuple(at.values()), q, np.linalg.pinv(rr))


@dataclass(frozen=True)
class PhaseEstimate:
    """What one phase of the training welds alone makes of a fitted candidate's magnitude:
    ``ratio`` to the fitted value, its standard error ``se`` (from the weld-to-weld spread)
    and the phase's ``share`` of the fit's information on the magnitude."""

    ratio: float
    se: float
    share: float


def by_phase(
    jac: np.ndarray, r: np.ndarray, sizes: Sequence[int], labels: Sequence[np.ndarray], z0: float
) -> dict[str, PhaseEstimate]:
    """Each phase's estimate of the magnitude (parameter 0, at ``z0`` in the fit's scaled
    units) from the fit's Jacobian ``jac`` and residual ``r`` at the solution (per-weld
    blocks of ``sizes`` rows; ``labels``: each row's phase index, per weld): per weld the
    one-step Gauss-Newton estimate from that phase's rows alone, the candidate's other
    parameters and the calibrated values held; then the mean over the welds. A phase's
    information is its squared sensitivity, sum(J_0^2). Empty when ``z0`` is 0."""
    if z0 == 0:
        return {}
    estimates: dict[int, list[float]] = {}
    info = np.zeros(len(PHASES))
    start = 0
    for n, lab in zip(sizes, labels, strict=True):
        j, rr = jac[start : start + n, 0], r[start : start + n]
        start += n
        for k in range(len(PHASES)):
            m = lab == k
            jj = float(j[m] @ j[m])
            if jj > 0:
                info[k] += jj
                estimates.setdefault(k, []).append(1.0 - float(j[m] @ rr[m]) / jj / z0)
    total = float(info.sum())
    out = {}
    for k, e in estimates.items():
        se = float(np.std(e, ddof=1) / np.sqrt(len(e))) if len(e) > 1 else np.inf
        out[PHASES[k]] = PhaseEstimate(float(np.mean(e)), se, float(info[k]) / total)
    return out


@dataclass(frozen=True)
class Fit:
    """A fitted candidate: values [SI, in its parameter order], 95 % intervals, the
    training objective before (the base) and after, the number of residual samples, the
    calibrated values re-estimated beside it (SI, :class:`Nuisance`) and what each phase
    alone makes of its magnitude (:func:`by_phase`)."""

    candidate: Candidate
    x: tuple[float, ...]
    ci95: tuple[tuple[float, float], ...]
    sse_before: float
    sse_after: float
    #: Independent values of the training welds' residuals
    #: (:func:`lfwbatch.discover.phase_free.independent_rows`).
    n_independent: int
    evaluations: int
    recalibrated: Mapping[str, float] = field(default_factory=dict)
    phases: Mapping[str, PhaseEstimate] = field(default_factory=dict)

    @property
    def values(self) -> dict[str, float]:
        return {**self.recalibrated, **values_of(self.candidate, self.x)}


def fit(
    s: Scan,
    paths: Sequence[str],
    base: Mapping[str, float],
    setup: Setup,
    jobs: int,
    tick=lambda n: None,
    free: Nuisance | None = None,
) -> Fit | None:
    """Fit ``s``'s candidate on the training welds from its best grid value, the calibrated
    values ``free`` refitted beside it (None when every run fails)."""
    from scipy.optimize import least_squares

    c = s.candidate
    _, best = s.reduction()
    x0 = np.array(defaults(c, best), dtype=float)
    scale = np.array(
        [max(abs(v), f.probe if f.probe else 1.0) for v, f in zip(x0, c.params, strict=True)]
    )
    lo = np.array([f.low for f in c.params]) / scale
    hi = np.array([f.high for f in c.params]) / scale
    z0 = np.clip(x0 / scale, lo, hi)
    n_eval = [0]
    sizes: list[int] = []

    def fun(z: np.ndarray) -> np.ndarray:
        vals = {**base, **values_of(c, z * scale)}
        rs = residuals([(p, vals) for p in paths], setup, jobs)
        n_eval[0] += 1
        tick(len(paths))
        if any(r is None for r in rs):
            return np.full(sum(sizes) if sizes else 1, 1e3)
        if not sizes:
            sizes.extend(len(r) for r in rs)
        r = np.concatenate(rs)
        out = r if free is None else free.project(r)
        last[:] = [z.copy(), r]
        if float(out @ out) < lowest[0]:
            lowest[:] = [float(out @ out), z.copy(), r]
        return out

    # the last and the lowest-cost evaluation: (z, unprojected residual), (cost, z, residual)
    last: list = [None, None]
    lowest: list = [np.inf, None, None]
    fun(z0)
    if not sizes:
        return None
    res = least_squares(fun, z0, bounds=(lo, hi), x_scale=1.0, diff_step=0.05,
                        max_nfev=MAX_NFEV, method="trf")  # fmt: skip
    x = res.x * scale
    recal: dict[str, float] = {}
    sse_after = float(res.fun @ res.fun)
    if free is not None:
        if np.array_equal(lowest[1], res.x):
            held = lowest[2]
        else:
            fun(res.x)
            held = last[1]
        sse_after = float(held @ held)
        recal, sse_after = _recalibrated(
            free.values(held), sse_after, paths, {**base, **values_of(c, x)}, setup, jobs, tick
        )
        n_eval[0] += 1
    ci = _intervals(res.jac, res.fun, sizes, scale)
    labels = [weld(p, setup).plan.phase_labels() for p in paths]
    n_independent = sum(independent_rows(weld(p, setup).plan) for p in paths)
    phases = by_phase(res.jac, res.fun, sizes, labels, float(res.x[0]))
    return Fit(c, tuple(float(v) for v in x), tuple((float(v - h), float(v + h)) for v, h in zip(x, ci, strict=True)),
               float(np.sum(s.base)), sse_after, n_independent, n_eval[0], recal, phases)  # fmt: skip


def _recalibrated(
    recal: dict[str, float],
    sse_held: float,
    paths: Sequence[str],
    at: Mapping[str, float],
    setup: Setup,
    jobs: int,
    tick,
) -> tuple[dict[str, float], float]:
    """(``recal``, the training objective there) if a run of the training welds at the
    linearised re-estimates ``recal`` (the candidate at its fit, values ``at``) beats
    ``sse_held``, the objective with the calibrated values held; else ({}, ``sse_held``): a
    re-estimate the linearisation carried too far is not taken."""
    rs = residuals([(p, {**at, **recal}) for p in paths], setup, jobs)
    tick(len(paths))
    if any(r is None for r in rs):
        return {}, sse_held
    sse = float(sum(float(r @ r) for r in rs))
    return (recal, sse) if sse < sse_held else ({}, sse_held)


def _intervals(
    jac: np.ndarray, r: np.ndarray, sizes: Sequence[int], scale: np.ndarray
) -> np.ndarray:
    """Half widths [SI] of the 95 % intervals: t x the standard error of the mean of the
    one-weld Gauss-Newton estimates."""
    steps, start = [], 0
    for n in sizes:
        j, rr = jac[start : start + n], r[start : start + n]
        start += n
        step, *_ = np.linalg.lstsq(j, -rr, rcond=None)
        steps.append(step)
    steps_arr = np.array(steps)
    k = len(sizes)
    if k < 2:
        return np.full(len(scale), np.inf)
    se = steps_arr.std(axis=0, ddof=1) / np.sqrt(k)
    return T95.get(k - 1, 1.96) * se * scale
