"""The profile check: does the fit stay as good with a parameter moved 10 %, the rest refitted?

The intervals of :mod:`lfwbatch.calibrate.identifiability` read the Jacobian at the
solution, so they hold while the objective is nearly quadratic over them. Along a curved
valley it is not. On a moved plant the tool had not seen (``lfwbatch synth --case
moved-plant --seed 23``, 6 fit welds) the fit ended with the pilot's natural frequency at
+11 % of the truth (ci95 ±0.8 %), its damping at +7 % and its delay at +14 %, all three
called identifiable; started from the true natural frequency, the same welds ended 15 %
lower (-2.8 %, damping +2.5 %, delay -20 %) with ‖r‖² the same to 2e-5 of it. At weld
frequencies a pilot of 600-750 Hz acts as one lag, D + 2ζ/ωn, which both points give to
0.1 %; which of the three makes it up is told only by the curvature of what is left, which
the slightest model error moves.

So each identifiable shared parameter that the others nearly explain (variance inflation
factor above :data:`VIF_LIMIT`) is moved by ±:data:`PROFILE_MOVE` of its size and the
others (shared and per weld) are refitted to it: first the linear prediction from the
Jacobian at the solution, then up to :data:`PROFILE_STEPS` Gauss-Newton steps on that
Jacobian's Broyden updates (none where the prediction's rise of ‖r‖² is within
:data:`PROFILE_MATCH` of the linear model's: the objective is quadratic over the move). The
smaller rise Δ of the two sides gives the standard error the profile implies,
``δ·√(s²k / Δ)`` (δ the move, s²k the residual scatter of the identifiability rules): for a
quadratic objective exactly the scatter part of the interval, larger along a flat or curved
valley, and it replaces that part where larger. A parameter whose move stays inside the
95 % region (Δ ≤ 1.96² s²k: the welds fit as well 10 % away) is not identifiable from
these welds, as a collinear pair of rule 2 is along a line, and says with which parameter
it trades off (the one that moved most in its stead; :func:`check`). It keeps its fitted
value, one point of the valley, with the profile's interval: held at its prior, the seed-23
plant's natural frequency (+26 % there) made the servo drive's NRMSE on 12 independent
welds 6.2 times the true values' (0.83 % against 0.13 %), and the stand-ins left could not
make up for it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from lfwbatch.calibrate.identifiability import PRIOR_SPREAD, Z95, Assessment, sizes, total

#: Move of a probed parameter, as a share of its size: the "tens of percent" a real
#: machine differs from its sheet start at 10 %, twice the 5 % the issue asks calibration for.
PROFILE_MOVE = 0.1
#: Gauss-Newton steps of the refit at each moved value, after the linear prediction: on
#: seed 23 three left the pilot damping's refit short of the valley (‖r‖² 61 times the
#: scatter above the fit, 10 % away); six and ten both found it flat.
PROFILE_STEPS = 6
#: A prediction whose rise of ‖r‖² is within this factor of the linear model's needs no steps.
PROFILE_MATCH = 1.1

#: Only a parameter the others' columns explain more than 90 % of (variance inflation
#: factor above 10, the usual mark of serious collinearity) can lie along a valley whose
#: curvature undoes its linear interval; the others are not probed.
VIF_LIMIT = 10.0

#: Parameter vectors (scaled) -> their stacked residual vectors, None where a weld fails.
Residuals = Callable[[list[np.ndarray]], list[np.ndarray | None]]


@dataclass(frozen=True, eq=False)
class Profile:
    """Column ``index`` moved by ``move`` (scaled) with the others refitted: the rise of
    ‖r‖² there (inf where the welds could not be run) and every column's shift (scaled)."""

    index: int
    move: float
    rise: float
    shift: np.ndarray

    def se(self, s2k: float) -> float:
        """The standard error [scaled] this profile implies: ``|move|·√(s²k / rise)``."""
        return abs(self.move) * float(np.sqrt(s2k / self.rise)) if self.rise > 0 else np.inf


class _Point:
    """One side of one probe: x, and the rank-k update U Vᵀ of the solution's Jacobian."""

    def __init__(self, index: int, move: float, x: np.ndarray) -> None:
        self.index, self.move, self.x = index, move, x
        self.u: list[np.ndarray] = []
        self.v: list[np.ndarray] = []
        self.best = (np.inf, x)
        self.last: tuple[np.ndarray, np.ndarray] | None = None  # (x, r) evaluated last


def inflation_factors(jac: np.ndarray) -> np.ndarray:
    """Each column's variance inflation factor, 1 / (1 − R²) of its regression on the
    others: the diagonal of the inverse Gram matrix of the unit-norm columns."""
    norms = np.linalg.norm(jac, axis=0)
    unit = jac / np.where(norms > 0, norms, 1.0)
    return np.diag(np.linalg.pinv(unit.T @ unit, rcond=1e-12, hermitian=True))


def _refit_step(
    jac: np.ndarray, gram: np.ndarray, p: _Point, r: np.ndarray, lower: np.ndarray,
    upper: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """x after a Gauss-Newton step from ``p.x`` (residual ``r``) on J + U Vᵀ, the probed
    column held."""
    rest = np.delete(np.arange(jac.shape[1]), p.index)
    g = jac.T @ r
    h = gram.copy()
    if p.u:
        u, v = np.column_stack(p.u), np.column_stack(p.v)
        ju = jac.T @ u
        h += v @ ju.T + ju @ v.T + v @ (u.T @ u) @ v.T
        g += v @ (u.T @ r)
    step = np.linalg.lstsq(h[np.ix_(rest, rest)], -g[rest], rcond=1e-12)[0]
    x = p.x.copy()
    x[rest] = np.clip(x[rest] + step, lower[rest], upper[rest])
    return x


def profiles(
    residuals: Residuals,
    x: np.ndarray,
    r: np.ndarray,
    jac: np.ndarray,
    probe: Sequence[int],
    size: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    share: float = PROFILE_MOVE,
) -> dict[int, list[Profile]]:
    """Per column of ``probe``, a profile for each side of ±``share·size`` within the bounds.

    ``residuals`` maps parameter vectors to stacked residuals (None where a weld fails);
    ``x``, ``r``, ``jac`` are the solution's (scaled), ``lower``/``upper`` its bounds."""
    r2 = float(r @ r)
    gram = jac.T @ jac
    points: list[_Point] = []
    predicted: list[float] = []
    for i in probe:
        for sign in (1.0, -1.0):
            move = sign * share * size[i]
            if not lower[i] <= x[i] + move <= upper[i]:
                continue
            start = x.copy()
            start[i] += move
            p = _Point(i, move, start)
            p.x = _refit_step(jac, gram, p, r + jac[:, i] * move, lower, upper)
            dx = p.x - x
            predicted.append(float(dx @ gram @ dx + 2.0 * (jac.T @ r) @ dx))
            points.append(p)
    todo = list(range(len(points)))
    for step in range(PROFILE_STEPS + 1):
        if not todo:
            break
        got = residuals([points[k].x for k in todo])
        next_todo = []
        for k, rk in zip(todo, got, strict=True):
            p = points[k]
            if rk is None:
                continue
            rise = float(rk @ rk) - r2
            if rise < p.best[0]:
                p.best = (rise, p.x)
            quadratic = (
                step == 0 and predicted[k] / PROFILE_MATCH <= rise <= PROFILE_MATCH * predicted[k]
            )
            if quadratic or step == PROFILE_STEPS:
                continue
            # Broyden's update from the last evaluated point (the solution at first)
            x_from, r_from = p.last if p.last is not None else (x, r)
            dx = p.x - x_from
            if not np.any(dx):  # every refitted value on its bound: nothing left to step
                continue
            jdx = jac @ dx + (np.column_stack(p.u) @ (np.column_stack(p.v).T @ dx) if p.u else 0.0)
            p.u.append((rk - r_from - jdx) / float(dx @ dx))
            p.v.append(dx)
            p.last = (p.x, rk)
            p.x = _refit_step(jac, gram, p, rk, lower, upper)
            next_todo.append(k)
        todo = next_todo
    out: dict[int, list[Profile]] = {}
    for p in points:
        rise, best = p.best
        out.setdefault(p.index, []).append(Profile(p.index, p.move, rise, best - x))
    return out


def held_shift(
    residuals: Residuals,
    x: np.ndarray,
    r: np.ndarray,
    jac: np.ndarray,
    index: int,
    lower: np.ndarray,
    upper: np.ndarray,
) -> np.ndarray:
    """|shift| [scaled] of every column when column ``index``, a value otherwise held at its
    prior (x = 1, or 0 scaled by its bound: size 1), is moved by ±PRIOR_SPREAD and the
    others refitted; the larger of the two sides per column. This is the held value's
    1-sigma effect along the valley, where the identifiability rules take it along the
    tangent (−J⁺·J_held·δ)."""
    size = np.ones(len(x))
    sides = profiles(residuals, x, r, jac, [index], size, lower, upper, PRIOR_SPREAD)
    return np.max([np.abs(q.shift) for q in sides.get(index, [])] or [np.zeros(len(x))], axis=0)


def with_held(
    assessment: Assessment,
    shifts: np.ndarray,
    counted: np.ndarray,
    held: Sequence[str],
    x: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    zero_prior: Sequence[bool],
) -> Assessment:
    """``assessment`` with each identifiable parameter's held part widened to the root sum
    of squares of ``shifts`` (parameters x ``held`` values, scaled, from :func:`held_shift`)
    where ``counted`` (a stand-in's own held partner is not), if that is larger; ``x``,
    ``lower``, ``upper`` the shared parameters' (scaled). One whose interval then fails rule
    5 or 6 of :mod:`lfwbatch.calibrate.identifiability` only by the held part (the welds'
    own parts pass) hangs on the held value that moves it most: fitted in that value's
    stead (``conditional``), as the rules do with a held value's error along the tangent."""
    parts = assessment.se_parts.copy()
    size = np.maximum(sizes(x, zero_prior), 1e-300)
    fitted = [i for i, ok in enumerate(assessment.identifiable) if ok]
    effect = np.where(counted, shifts, 0.0)
    along = np.sqrt(np.sum(effect**2, axis=1))
    parts[2, fitted] = np.fmax(parts[2, fitted], along[fitted])
    se = assessment.se.copy()
    se[fitted] = total(parts[:, fitted])
    ok, reasons = list(assessment.identifiable), list(assessment.reasons)
    conditional = dict(assessment.conditional)
    for i in fitted:
        half, span = Z95 * se[i], upper[i] - lower[i]
        prior_half = Z95 * PRIOR_SPREAD * size[i]
        data_half = Z95 * np.fmax(parts[0, i], parts[1, i])
        if (2 * half <= span and half <= prior_half) or parts[2, i] < np.fmax(*parts[:2, i]):
            continue
        if 2 * data_half > span or data_half > prior_half:
            continue  # not only the held part: left to the rules
        h = int(np.argmax(effect[i]))
        conditional[assessment.names[i]] = held[h]
        ok[i] = False
        limit = (
            "wider than its bounds"
            if 2 * half > span
            else f"no narrower than the ±{100 * Z95 * PRIOR_SPREAD:.0f} % the sheet's assumed "
            "values are taken to be off by"
        )
        reasons[i] = (
            f"95 % interval ±{100 * half / size[i]:.3g} % is {limit}: it hangs on {held[h]}, "
            f"held at its prior: ±{100 * PRIOR_SPREAD:.0f} % of that moves it by "
            f"±{100 * effect[i, h] / size[i]:.3g} % along the valley"
        )
    return replace(
        assessment, se=se, se_parts=parts, identifiable=tuple(ok), reasons=tuple(reasons),
        conditional=conditional,
    )  # fmt: skip


def check(
    residuals: Residuals,
    x: np.ndarray,
    r: np.ndarray,
    jac: np.ndarray,
    assessment: Assessment,
    lower: np.ndarray,
    upper: np.ndarray,
    zero_prior: Sequence[bool],
) -> tuple[Assessment, dict[str, tuple[str, str]]]:
    """Profile the identifiable shared parameters of ``assessment`` (the first columns of
    ``jac``; ``x``, ``r``, ``jac`` the fit's, bounds scaled) that the others nearly explain
    (:data:`VIF_LIMIT`). Returns the assessment with each scatter part widened to what its
    profile implies (at most to half its bounds' span either way), and each one whose move
    stays inside the 95 % region (‖r‖² rises by at most 1.96² s²k: the welds fit as well
    ±:data:`PROFILE_MOVE` away) marked not identifiable, with name -> (the parameter that
    moved most in its stead, reason) for those."""
    names = assessment.names
    n = len(names)
    size = np.maximum(sizes(x[:n], zero_prior), 1e-300)
    vif = inflation_factors(jac)
    probe = [i for i in range(n) if assessment.identifiable[i] and vif[i] > VIF_LIMIT]
    sides = profiles(residuals, x, r, jac, probe, size, lower, upper)
    found = {i: min(both, key=lambda q: q.rise) for i, both in sides.items()}
    s2k = float(r @ r) / max(len(r) - n, 1) * assessment.inflation  # as identifiability's
    parts = assessment.se_parts.copy()
    for i, prof in found.items():
        parts[0, i] = max(parts[0, i], min(prof.se(s2k), (upper[i] - lower[i]) / (2 * Z95)))
    se = assessment.se.copy()
    se[probe] = total(parts[:, probe])
    flat = {}
    ok, reasons = list(assessment.identifiable), list(assessment.reasons)
    for i, prof in found.items():
        if prof.rise > Z95**2 * s2k:
            continue
        j = max((k for k in range(n) if k != i), key=lambda k: abs(prof.shift[k]) / size[k])
        rise = (
            f"‖r‖² rises by only {prof.rise / s2k:.2g} times the residual's scatter, inside the "
            f"95 % region ({Z95**2:.2f})"
            if prof.rise >= 0
            else f"‖r‖² falls by {-prof.rise / s2k:.2g} times the residual's scatter (the fit's "
            "point is not the lowest of the valley)"
        )
        flat[names[i]] = (
            names[j],
            f"the welds fit as well with it {100 * prof.move / size[i]:+.0f} % from the fit "
            f"and the others refitted ({names[j]} {100 * prof.shift[j] / size[j]:+.3g} %): "
            f"{rise}; it trades off with {names[j]} along a curved valley that the Jacobian "
            "at the solution does not see",
        )
        ok[i], reasons[i] = False, flat[names[i]][1]
    widened = replace(
        assessment, se=se, se_parts=parts, identifiable=tuple(ok), reasons=tuple(reasons)
    )
    return widened, flat
