"""What the welds can tell: standard errors, intervals, correlations and the rank check.

From the Jacobian J of the normalised residual at the solution (scaled parameters):

- the scatter part of the covariance, ``s² · k · (JᵀJ)⁻¹`` with ``s² = ‖r‖² / (m − n)``;
  the residual samples are not independent (model error is smooth in time), so ``k``
  inflates by the effective sample size of an AR(1) fit to each weld's residual,
  ``k = (1 + ρ) / (1 − ρ)`` (lag-1 autocorrelation ρ, clipped to [0, 0.99]);
- the welds' disagreement: a leave-one-weld-out jackknife of the linearised fit
  (:func:`weld_jackknife`). Model error that differs from weld to weld (the plant's weld
  friction varies by a few percent per weld) shows here and not in the scatter;
- the values held at their priors (not fitted, not identifiable): each is taken to be off
  by :data:`PRIOR_SPREAD` (1 sigma) and moves the fitted ones by the linearised refit
  ``−J⁺·J_held·δ`` (:func:`held_effect`). The scatter alone cannot see this error: a
  parameter that makes up for a wrong held value fits tightly and wrongly. A value held
  by rules 2-3 counts against all but its partner, which stands in for it
  (:attr:`Fixed.stand_ins`): a pair at |r| = 0.95 leaves a tenth of its variance to the
  others.

``se = √(max(scatter, jackknife)² + held²)``; 95 % intervals are ±1.96 se; the correlation
matrix is the scatter part's; the singular values of J with unit columns give the rank
and condition number.

A parameter is *not identifiable from these welds*, and left at its prior, when
(checked in this order, one parameter at a time, re-assessing the rest after each):

1. its sensitivity is below noise: a 10 % change of it moves the model by less than the
   sheet's sensor noise lets these welds resolve, ``‖J_i‖ · 0.1 · |x_i| < 1.96 · N / √m``
   (N the norm that the sensor noise alone gives the residual vector, m its length: the
   95 % half-interval the parameter would have from white sensor noise alone is wider than
   10 %). Cheap, and needs no fit: it prunes at the prior what no fit could use;
2. it is nearly collinear with another (|r| > :data:`CORRELATION_LIMIT`): of the pair,
   the one with the larger relative standard error goes, named with its partner (which
   :mod:`lfwbatch.calibrate.run` then reports as its stand-in);
3. the column-normalised J has a near-null singular vector (condition number above
   :data:`CONDITION_LIMIT`): the parameter with the largest share of that vector goes,
   named with the one with the next largest share (they trade off along it);
4. its fitted value is on a bound (within 0.1 % of its range): the welds push it out of
   its range (usually to make up for another parameter; the reason names the one it is
   most correlated with);
5. its 95 % interval is wider than its bounds;
6. its 95 % interval is no narrower than the ±1.96·:data:`PRIOR_SPREAD` the prior is
   taken to be off by: the welds do not tell it better than the sheet does. The reason
   names what dominates (a held value it hangs on, the welds' disagreement, or the
   scatter). One that fails 5-6 only by hanging on a held value (the scatter and weld
   parts alone pass) stays fitted, in that value's stead (:attr:`Assessment.conditional`).

When a parameter is identifiable from the welds together but from no single weld (rules
2-3 applied to one weld's rows), its note says so: different components separate it.

"A 10 % change", "off by 15 %" and the relative standard errors read each parameter's
size, |x| (x = value / prior); a parameter whose prior is zero (a term's, such as the
position feedback's gain error) is scaled by its bound instead (x = 1 at the bound,
:mod:`lfwbatch.calibrate.parameters`), and its size is 1: its percentages are of its bound.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

CORRELATION_LIMIT = 0.95
CONDITION_LIMIT = 1e3
#: A fitted value closer than this share of its range to a bound is "on the bound".
BOUND_GAP = 1e-3
#: Relative move of a parameter whose effect is compared with the sensor noise.
SENSITIVITY_MOVE = 0.1
Z95 = 1.959963984540054
#: Relative 1-sigma of a value held at its prior: a real machine differs from the sheet's
#: assumed entries by "tens of percent" (issue 11), taken as ±30 % at 95 %.
PRIOR_SPREAD = 0.15
BELOW_NOISE = "sensitivity below noise"
JOINT_NOTE = (
    "identifiable only from the welds together: no single weld separates it from the "
    "others, welds of different components do"
)


@dataclass(frozen=True, eq=False)
class Assessment:
    """Identifiability of ``names`` (scaled units): ``se`` of each (NaN where not
    identifiable), ``correlation`` over the parameters that passed the noise check (the
    matrix the decisions read), ``kept`` the identifiable ones, ``reasons`` per name ("" when
    identifiable and nothing to add), ``condition`` and ``rank`` of the kept columns."""

    names: tuple[str, ...]
    identifiable: tuple[bool, ...]
    reasons: tuple[str, ...]
    se: np.ndarray
    correlation: np.ndarray
    correlation_names: tuple[str, ...]
    condition: float
    rank: int
    inflation: float
    #: The three parts of ``se`` (rows: residual scatter, weld-to-weld, held values).
    se_parts: np.ndarray
    #: Pairs split by rules 2-3 here (one held, one fitted in its stead).
    trades: frozenset[frozenset[str]] = frozenset()
    #: Not identifiable, yet fitted: name -> the held value it hangs on (rules 5-6: that
    #: value's error alone makes its interval too wide; the welds tell it given that value).
    conditional: Mapping[str, str] = field(default_factory=dict)


def inflation(residual: np.ndarray, blocks: Sequence[slice]) -> float:
    """Length-weighted ``(1 + ρ) / (1 − ρ)`` of the blocks' lag-1 autocorrelation ρ."""
    total, weight = 0.0, 0
    for b in blocks:
        r = residual[b]
        if r.size < 3 or not np.any(r):
            continue
        rho = float(np.clip(np.dot(r[1:], r[:-1]) / np.dot(r, r), 0.0, 0.99))
        total += r.size * (1.0 + rho) / (1.0 - rho)
        weight += r.size
    return total / weight if weight else 1.0


def sizes(x: np.ndarray, zero_prior: Sequence[bool]) -> np.ndarray:
    """Each parameter's size in scaled units: |x|, or 1 for one scaled by its bound (a
    zero prior)."""
    return np.where(np.asarray(zero_prior, dtype=bool), 1.0, np.abs(x))


def gram_svd(jac: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Singular values (descending) and right singular vectors (rows) of ``jac`` from its
    n x n Gram matrix JᵀJ: an SVD of the m x n matrix costs m·n² per call (2 s for 128 000
    rows under load, dozens of calls per assessment), the Gram matrix a fraction of it. A
    singular value below 1e-8 of the largest (the Gram matrix's rounding floor) is zero."""
    lam, v = np.linalg.eigh(jac.T @ jac)
    order = np.argsort(lam)[::-1]
    sv = np.sqrt(np.clip(lam[order], 0.0, None))
    return np.where(sv > 1e-8 * sv[0], sv, 0.0) if sv.size else sv, v[:, order].T


def covariance(jac: np.ndarray, residual: np.ndarray, k: float) -> np.ndarray:
    """``s² k (JᵀJ)⁻¹`` (infinite variance along a zero singular value)."""
    m, n = jac.shape
    s2 = float(residual @ residual) / max(m - n, 1)
    sv, vt = gram_svd(jac)
    with np.errstate(divide="ignore"):
        inv = np.where(sv > 0, 1.0 / sv**2, np.inf)
    return s2 * k * (vt.T * inv) @ vt


def _correlation(cov: np.ndarray) -> np.ndarray:
    se = np.sqrt(np.diag(cov))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    return np.clip(np.nan_to_num(corr, nan=0.0), -1.0, 1.0)


def _at_bound(
    active: list[int],
    names: Sequence[str],
    x: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    cov: np.ndarray,
) -> tuple[int, int, str] | None:
    """Rule 4: a fitted value on its bound (the welds push it out of its range)."""
    span = upper[active] - lower[active]
    gap = np.minimum(x[active] - lower[active], upper[active] - x[active]) / span
    at = [i for i, g in enumerate(gap) if g < BOUND_GAP]
    if not at:
        return None
    i = at[0]
    corr = _correlation(cov)[i].copy()
    corr[i] = 0.0
    j = int(np.argmax(np.abs(corr))) if len(active) > 1 else i
    side = "lower" if x[active[i]] - lower[active[i]] < upper[active[i]] - x[active[i]] else "upper"
    partner = f"; it trades off most with {names[active[j]]} (r = {corr[j]:+.2f})" if j != i else ""
    return (
        active[i],
        active[j],
        (
            f"the fit ends on its {side} bound: these welds push it out of its range, so its "
            f"value is not told by them{partner}"
        ),
    )


def _normalised_svd(jac: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    norms = np.linalg.norm(jac, axis=0)
    return gram_svd(jac / np.where(norms > 0, norms, 1.0))


def _collinear(
    jac: np.ndarray, active: list[int], names: Sequence[str], size: np.ndarray, cov: np.ndarray
) -> tuple[int, int, str] | None:
    """Rule 2 or 3 on the ``active`` columns: (index to drop, its partner, reason), or None."""
    if len(active) < 2:
        return None
    corr = _correlation(cov)
    np.fill_diagonal(corr, 0.0)
    i, j = np.unravel_index(int(np.argmax(np.abs(corr))), corr.shape)
    if abs(corr[i, j]) > CORRELATION_LIMIT:
        rel = np.sqrt(np.diag(cov)) / np.maximum(size[active], 1e-300)
        drop, keep = (i, j) if rel[i] >= rel[j] else (j, i)
        return (
            active[drop],
            active[keep],
            (
                f"nearly collinear with {names[active[keep]]} (r = {corr[i, j]:+.3f}): these welds "
                "cannot tell the two apart; it trades off with it"
            ),
        )
    sv, vt = _normalised_svd(jac[:, active])
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else np.inf
    if cond > CONDITION_LIMIT:
        share = np.argsort(-np.abs(vt[-1]))
        return (
            active[share[0]],
            active[share[1]],
            (
                f"trades off with {names[active[share[1]]]} along a near-null direction of the "
                f"Jacobian (condition number {cond:.3g} > {CONDITION_LIMIT:g})"
            ),
        )
    return None


def assess(
    jac: np.ndarray,
    residual: np.ndarray,
    blocks: Sequence[slice],
    names: Sequence[str],
    x: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    noise_norm: float,
    intervals: bool = True,
    fixed: Fixed | None = None,
    zero_prior: Sequence[bool] = (),
) -> Assessment:
    """Apply the rules of the module docstring to the columns of ``jac``; rules 4-6 only with
    ``intervals`` (at the prior the residual is mostly parameter error, so ``s²`` would
    make every interval wide: there rules 1-3 prune, and rules 4-6 wait for the solution).
    ``fixed``: parameters held at their priors outside ``names`` (for rules 5-6 and
    ``se``; leave out those held by rules 2-3, whose partner stands in for them).
    ``zero_prior``: per name, whether its prior is zero (x scaled by its bound, size 1)."""
    n = len(names)
    zero = np.zeros(n, dtype=bool) if not len(zero_prior) else np.asarray(zero_prior, bool)
    size = sizes(x, zero)
    pct = ["% of its bound" if z else "%" for z in zero]
    reasons = [""] * n
    k = inflation(residual, blocks)
    active = []
    resolvable = Z95 * noise_norm / np.sqrt(len(residual))
    for i in range(n):
        effect = float(np.linalg.norm(jac[:, i])) * SENSITIVITY_MOVE * size[i]
        if effect < resolvable:
            reasons[i] = (
                f"{BELOW_NOISE}: {'a change of 10 % of its bound' if zero[i] else 'a 10 % change'}"
                f" moves the model by "
                f"{effect / resolvable:.2g} of what the sensor noise lets these welds resolve"
            )
        else:
            active.append(i)
    sensitive = list(active)

    def partners(name: str) -> tuple[str, ...]:
        """The fitted partners of rules 2-3 that stand in for ``name`` (split here)."""
        return tuple(q for pair in pairs if name in pair for q in pair if q != name)

    def held(act: list[int]) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
        """Names and Jacobian columns of what is held at its prior besides ``act``, and
        (act x held) whether each one's error counts against each fitted one: not
        against its partner of rules 2-3, which stands in for it (the welds tell their
        combination); the others' share of it is theirs."""
        out = [i for i in range(n) if i not in act]
        fixed_names = fixed.names if fixed else ()
        fixed_ins = fixed.stand_ins if fixed and fixed.stand_ins else ((),) * len(fixed_names)
        names_held = (*(names[i] for i in out), *fixed_names)
        stand_ins = [*(partners(names[i]) for i in out), *fixed_ins]
        counted = np.array([[names[a] not in s for s in stand_ins] for a in act], dtype=bool)
        cols = [jac[:, out], *((fixed.jac,) if fixed else ())]
        jac_held = np.column_stack(cols) if cols else np.zeros((len(residual), 0))
        return names_held, jac_held, counted.reshape(len(act), len(names_held))

    corr_all = np.zeros((0, 0))
    if sensitive:
        corr_all = _correlation(covariance(jac[:, sensitive], residual, k))
    pairs: set[frozenset[str]] = set()  # split by rules 2-3 here
    conditional: dict[int, str] = {}  # fitted, but hangs on this held value (rule 5-6)
    while active:
        cov = covariance(jac[:, active], residual, k)
        found = _collinear(jac, active, names, size, cov)
        if found is None:
            if not intervals:
                break
            found = _at_bound(active, names, x, lower, upper, cov)
        else:
            pairs.add(frozenset((names[found[0]], names[found[1]])))
        if found is None:
            wide = _too_wide(
                jac, residual, blocks, active, names, size, pct, lower, upper, k, held(active),
                list(conditional),
            )  # fmt: skip
            if wide is None:
                break
            i, hung, why = wide
            reasons[i] = why
            if hung is None:
                active.remove(i)
            else:  # the welds tell it given the held value: fitted in that value's stead
                conditional[i] = hung
            continue
        reasons[found[0]] = found[2]
        active.remove(found[0])
        conditional.pop(found[0], None)
    se_all = np.full(n, np.nan)
    parts = np.full((3, n), np.nan)
    cond, rank = np.nan, 0
    if active:
        parts[:, active] = interval_parts(jac[:, active], residual, blocks, k, *held(active)[1:])
        se_all[active] = total(parts[:, active])
        sv, _ = _normalised_svd(jac[:, active])
        cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else np.inf
        rank = int(np.sum(sv > sv[0] * 1e-10))
        if len(blocks) > 1:
            alone = _separated(jac, residual, blocks, names, size, active, k)
            for i in set(active) - alone - set(conditional):
                reasons[i] = JOINT_NOTE
    return Assessment(
        tuple(names), tuple(i in active and i not in conditional for i in range(n)),
        tuple(reasons), se_all, corr_all, tuple(names[i] for i in sensitive), cond, rank, k,
        parts, frozenset(pairs), {names[i]: h for i, h in sorted(conditional.items())},
    )  # fmt: skip


@dataclass(frozen=True, eq=False)
class Fixed:
    """Parameters held at their priors: names and Jacobian columns (the same rows as the
    fitted ones'; scaled units, so each is off by :data:`PRIOR_SPREAD` at 1 sigma)."""

    names: tuple[str, ...]
    jac: np.ndarray
    #: Per held name, the fitted names that stand in for it (rules 2-3): its error is
    #: theirs to make up, not counted against them ((): none).
    stand_ins: tuple[tuple[str, ...], ...] = ()


def weld_jackknife(jac: np.ndarray, residual: np.ndarray, blocks: Sequence[slice]) -> np.ndarray:
    """Leave-one-weld-out standard error of each column (NaN where fewer than two welds
    inform it): the linearised refit without weld b moves x by (H − J_bᵀJ_b)⁻¹ J_bᵀ r_b
    (H = JᵀJ, at a solution where Jᵀr = 0), and the jackknife variance is
    (B − 1)/B · Σ (shift_b − mean)². A parameter with no rows left without weld b (a
    pre-charge of that weld's component alone) sits that weld out."""
    n = jac.shape[1]
    h = jac.T @ jac
    full = np.sqrt(np.diag(h))
    shifts = np.full((len(blocks), n), np.nan)
    for row, b in enumerate(blocks):
        jb = jac[b]
        rest = h - jb.T @ jb
        ok = np.sqrt(np.clip(np.diag(rest), 0.0, None)) > 1e-6 * full
        if ok.any():
            g = (jb.T @ residual[b])[ok]
            shifts[row, ok] = np.linalg.lstsq(rest[np.ix_(ok, ok)], g, rcond=None)[0]
    count = np.sum(np.isfinite(shifts), axis=0)
    out = np.full(n, np.nan)
    for i in np.flatnonzero(count >= 2):
        d = shifts[np.isfinite(shifts[:, i]), i]
        out[i] = np.sqrt((count[i] - 1) / count[i] * np.sum((d - d.mean()) ** 2))
    return out


def held_effect(
    jac: np.ndarray, held_jac: np.ndarray, counted: np.ndarray | None = None
) -> np.ndarray:
    """(fitted x held) shift of each fitted parameter [scaled] when a held value is off by
    :data:`PRIOR_SPREAD`: the linearised refit moves x by −J⁺·J_held·δ; zero where
    ``counted`` (fitted x held) is False (a stand-in's own move)."""
    if held_jac.shape[1] == 0:
        return np.zeros((jac.shape[1], 0))
    shift = np.linalg.lstsq(jac.T @ jac, jac.T @ held_jac, rcond=None)[0]
    effect = np.abs(shift) * PRIOR_SPREAD
    return effect if counted is None else np.where(counted, effect, 0.0)


def interval_parts(
    jac: np.ndarray,
    residual: np.ndarray,
    blocks: Sequence[slice],
    k: float,
    held_jac: np.ndarray,
    counted: np.ndarray | None = None,
) -> np.ndarray:
    """Rows: the standard error from the residual's scatter (s²k(JᵀJ)⁻¹), from the welds'
    disagreement (:func:`weld_jackknife`) and from the values held at their priors
    (:func:`held_effect`, root sum of squares), per column of ``jac``."""
    scatter = np.sqrt(np.diag(covariance(jac, residual, k)))
    welds = (
        weld_jackknife(jac, residual, blocks) if len(blocks) > 1 else np.full_like(scatter, np.nan)
    )
    held = np.sqrt(np.sum(held_effect(jac, held_jac, counted) ** 2, axis=1))
    return np.vstack([scatter, welds, held])


def total(parts: np.ndarray) -> np.ndarray:
    """se = √(max(scatter, weld-to-weld)² + held²): the scatter and the jackknife estimate
    one error two ways (the larger is kept); a held value's error adds to it."""
    return np.sqrt(np.fmax(parts[0], parts[1]) ** 2 + parts[2] ** 2)


def _too_wide(
    jac: np.ndarray,
    residual: np.ndarray,
    blocks: Sequence[slice],
    active: list[int],
    names: Sequence[str],
    size: np.ndarray,
    pct_of: Sequence[str],
    lower: np.ndarray,
    upper: np.ndarray,
    k: float,
    held: tuple[tuple[str, ...], np.ndarray, np.ndarray],
    skip: Sequence[int] = (),
) -> tuple[int, str | None, str] | None:
    """Rules 5-6 on the ``active`` columns but ``skip``: the widest interval, if too wide
    (``size`` and ``pct_of``: each parameter's size and what its percentages are of), as
    (index, the held name it hangs on or None, reason). It hangs on a held value when that
    value's error dominates its interval and the welds alone (scatter and weld-to-weld
    parts) would pass both rules: the welds tell it, given the held value."""
    held_names, held_jac, counted = held
    parts = interval_parts(jac[:, active], residual, blocks, k, held_jac, counted)
    span, prior_half = upper[active] - lower[active], Z95 * PRIOR_SPREAD * size[active]
    half = Z95 * total(parts)
    over = np.fmax(2.0 * half / span, half / prior_half)
    over[[active.index(i) for i in skip]] = 0.0
    worst = int(np.argmax(over))
    if over[worst] <= 1.0:
        return None
    i = active[worst]
    pct, of = 100 * half[worst] / size[i], pct_of[i]
    scatter, welds, held_se = parts[:, worst]
    data_half = Z95 * np.fmax(scatter, welds)
    hung = None
    if held_se >= np.fmax(scatter, welds):
        effect = held_effect(jac[:, active], held_jac, counted)[worst]
        j = int(np.argmax(effect))
        why = (
            f"it hangs on {held_names[j]}, held at its prior: ±{100 * PRIOR_SPREAD:.0f} % of "
            f"that moves it by ±{100 * effect[j] / size[i]:.3g} {of}"
        )
        if 2.0 * data_half <= span[worst] and data_half <= prior_half[worst]:
            hung = held_names[j]
    elif welds >= scatter:
        why = f"the welds disagree on it (leaving one out moves it by ±{100 * welds / size[i]:.3g} {of})"
    else:
        why = "the residual's scatter leaves it that uncertain"
    if 2.0 * half[worst] > span[worst]:
        return i, hung, f"95 % interval ±{pct:.3g} {of} is wider than its bounds: {why}"
    return i, hung, (
        f"95 % interval ±{pct:.3g} {of} is no narrower than the ±{100 * Z95 * PRIOR_SPREAD:.0f} % "
        f"the sheet's assumed values are taken to be off by: {why}"
    )  # fmt: skip


def _separated(
    jac: np.ndarray,
    residual: np.ndarray,
    blocks: Sequence[slice],
    names: Sequence[str],
    size: np.ndarray,
    active: list[int],
    k: float,
) -> set[int]:
    """Parameters of ``active`` that at least one weld alone separates from the others:
    in that weld's rows they are neither dropped by rules 2-3 nor the partner of one
    that is (nor without effect)."""
    out: set[int] = set()
    for b in blocks:
        keep = [i for i in active if np.any(jac[b][:, i])]
        tangled: set[int] = set()
        while keep:
            cov = covariance(jac[b][:, keep], residual[b], k)
            found = _collinear(jac[b], keep, names, size, cov)
            if found is None:
                break
            tangled.update(found[:2])
            keep.remove(found[0])
        out.update(set(keep) - tangled)
    return out
