"""The least-squares driver: bounded ``scipy.optimize.least_squares`` over several welds.

The welds are evaluated in parallel (joblib, or dask through the same backend switch as
``simulate``: :func:`lfwbatch.batch.loop.run_parallel`); each task is one weld at one
parameter vector, so a Jacobian of n parameters over W welds is n·W independent runs.

Jacobian: forward differences at a relative step of :data:`FD_STEP` in the scaled
parameters (1 % of the prior; :data:`FULL_BAND_FD_STEP` for the full-band objective, which
is fitted only from values the low band has brought close, so that a slope on the small
scale is the one it needs). The core is a fixed-step deterministic integrator (one
ETDRK4 step per controller sample, no error control, no adaptive step), so its outputs
are smooth functions of the parameters: a difference quotient carries no step-selection
noise, and rounding noise is ~1e-16 relative, so the model's own accuracy would allow
steps down to ~1e-6. Measured on a blisk-a weld (``benchmarks/calibrate.py`` prints it):
the quotient for the cage mass agrees to 1e-5 between steps 1e-4 and 1e-6 (smooth), but
the one for the bulk modulus still changes by a quarter between 1e-3 and 1e-4, after the
residual's low-pass filter (:mod:`lfwbatch.calibrate.residual`): what is left of the spool
ringing gives the objective a fine ripple in the stiff parameters. Calibration moves
parameters by 10-30 %, so the slope it needs is the one on that scale: 1 % measures it
(the quotient at 1 % is within 5 % of the one at 10 %), and its first-order truncation
error (under 1 % of the slope for the cage mass) is far below what Gauss-Newton steps need.
A step that would leave the bounds is taken backwards.

Between fresh Jacobians the optimiser works on a secant one (:class:`_Secant`, Broyden's
update at every residual it evaluates), so a fit costs one finite-difference Jacobian per
pass (:func:`least_squares_fit`) rather than one per accepted step: on the moved plant
the first version made 19 Jacobians and 2556 runs, this one 990 runs over two fits.

The optimiser never sees the m = 128 000 residuals (6 welds): each pass works on their
coordinates in an orthonormal basis of the pass's Jacobian, residual and trial residuals
(:class:`_Subspace`, at most n + 1 + :data:`MAX_NFEV` of them), in which every quantity the
trust-region steps read (norms, Jᵀr, the SVD of J) is the full problem's, so the steps are
the same to rounding (``tests/calibrate/test_fit.py``) while each costs an SVD of a few
dozen rows instead of m: on the moved plant the full SVDs were most of the main process's
44 s of CPU, and it is 7 s now (docs/calibrate.md, "Benchmark").
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import OptimizeResult, least_squares, lsq_linear

from lfwbatch.batch.loop import run_parallel
from lfwbatch.calibrate.evaluate import Evaluation, Problem, residual_task
from lfwbatch.calibrate.transducers import without_calibration
from lfwbatch.errors import LfwError

FD_STEP = 1e-2
#: The step of the full-band objective (:mod:`lfwbatch.calibrate.residual`), fitted from
#: values already close: its accelerometer band is linear in the bulk modulus over a few
#: tenths of a percent, not over 1 %. Measured on a blisk-a weld of the moved plant at its
#: calibrated values (norm of the band's difference quotient at steps 1e-2 / 1e-3 / 1e-4;
#: ad hoc, as ``benchmarks/calibrate.py`` prints it at the prior): bulk modulus 4.04 /
#: 3.38 / 3.31, weld mu_max 0.226 / 0.0342 / 0.0343, cage mass 0.535 / 0.498 / 0.500. The
#: low bands' quotients at 1e-3 are within 8 % of those at 1e-4 (bulk modulus 0.361 / 0.389).
FULL_BAND_FD_STEP = 1e-3
#: Residual evaluations (not counting Jacobians) the optimiser may use in one pass.
MAX_NFEV = 30
#: Relative change of x and of the cost at which a pass of ``least_squares`` stops.
XTOL = 1e-4
FTOL = 1e-6
#: The fit ends when a Gauss-Newton step on a fresh Jacobian moves no scaled parameter by
#: more than this (0.2 % of its prior, a 25th of the 5 % the issue asks for) ...
STEP_TOL = 2e-3
#: ... or would remove less than this share of ‖r‖²; else another pass (at most MAX_PASSES).
GAIN_TOL = 1e-4
MAX_PASSES = 3
#: A trial vector whose simulation fails is given this multiple of the first cost.
FAILED_COST_FACTOR = 100.0


class CalibrationError(LfwError):
    """Calibration cannot go on (a weld fails at the prior, a Jacobian column cannot be made)."""


class Evaluator:
    """Residual vectors of ``paths`` at parameter vectors, in parallel; counts the runs."""

    def __init__(
        self,
        paths: Sequence[str],
        problem: Problem,
        jobs: int = 1,
        backend: str = "loky",
        scheduler: str | None = None,
        on_runs: Callable[[int], None] | None = None,
        blocks: tuple[slice, ...] = (),
    ) -> None:
        self.paths = list(paths)
        self.problem = problem
        self.jobs, self.backend, self.scheduler = jobs, backend, scheduler
        self.on_runs = on_runs
        self.runs = 0
        self.cpu_s = 0.0
        self.blocks = blocks

    def evaluate(self, xs: Sequence[np.ndarray]) -> list[list[Evaluation]]:
        """``out[i][w]``: weld ``w`` at ``xs[i]``."""
        items = [
            ((i, w), path, tuple(float(v) for v in x))
            for i, x in enumerate(xs)
            for w, path in enumerate(self.paths)
        ]
        out: list[list[Evaluation | None]] = [[None] * len(self.paths) for _ in xs]
        for ev in run_parallel(
            items, residual_task, (self.problem,), self.jobs, self.backend, self.scheduler
        ):
            out[ev.key[0]][ev.key[1]] = ev
            self.runs += 1
            self.cpu_s += ev.cpu_s
            if self.on_runs is not None:
                self.on_runs(self.runs)
        if not self.blocks and out and all(e.residual is not None for e in out[0]):  # type: ignore[union-attr]
            self.blocks = blocks_of(out[0])  # type: ignore[arg-type]
        for row in out:
            for block, e in zip(self.blocks, row, strict=False):
                if (
                    e is not None
                    and e.residual is not None
                    and len(e.residual) != block.stop - block.start
                ):
                    raise CalibrationError(
                        f"weld {e.path}: its residual has {len(e.residual)} entries where the "
                        f"plan has {block.stop - block.start} (a bug: please report it)"
                    )
        return out  # type: ignore[return-value]


def stacked(evals: list[Evaluation]) -> np.ndarray | None:
    """The welds' vectors one after the other, with their transducers' calibration taken
    out (:mod:`lfwbatch.calibrate.transducers`), or None if any run failed."""
    if any(e.residual is None for e in evals):
        return None
    residuals = [e.residual for e in evals]
    if all(e.transducers is not None for e in evals):
        residuals = without_calibration(residuals, [e.transducers for e in evals])  # type: ignore[arg-type,misc]
    return np.concatenate(residuals)  # type: ignore[arg-type]


@dataclass(frozen=True, eq=False)
class FitResult:
    """The optimiser's answer: ``x`` (scaled), residual and Jacobian there (rows weld after
    weld: ``blocks`` are each weld's rows), cost = ½‖r‖², and what it took."""

    x: np.ndarray
    residual: np.ndarray
    jac: np.ndarray
    blocks: tuple[slice, ...]
    cost: float
    nfev: int
    message: str
    runs: int
    wall_s: float


def stacked_at(evaluator: Evaluator, x: np.ndarray, failure: str) -> np.ndarray:
    """The stacked residual at ``x``; a weld that fails there is an error naming it, its
    reason and ``failure`` (what the point is and what to do)."""
    evals = evaluator.evaluate([x])[0]
    r = stacked(evals)
    if r is None:
        bad = next(e for e in evals if e.residual is None)
        raise CalibrationError(f"weld {bad.path} cannot be simulated {failure}: {bad.reason}")
    return r


def blocks_of(evals: list[Evaluation]) -> tuple[slice, ...]:
    out, start = [], 0
    for e in evals:
        n = len(e.residual)  # type: ignore[arg-type]
        out.append(slice(start, start + n))
        start += n
    return tuple(out)


def jacobian(
    evaluator: Evaluator, x: np.ndarray, r0: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> np.ndarray:
    """Forward-difference Jacobian of the stacked residual at ``x`` (see module docstring).

    A shared parameter is one trial vector (every weld runs); a per-weld one
    (:class:`~lfwbatch.calibrate.evaluate.Problem`) is one trial that moves every weld's
    own entry at once, since weld w's entry moves weld w's rows alone: its column is that
    weld's rows of the trial, zero elsewhere. (Through the transducer gains, which a
    machine's welds share, it also moves the other welds' rows of those channels, by
    about 1/W as much; that coupling is left out.)"""
    problem, blocks = evaluator.problem, evaluator.blocks
    step = FULL_BAND_FD_STEP if problem.full_band else FD_STEP
    steps = step * np.maximum(1.0, np.abs(x))
    steps = np.where(x + steps > upper, -steps, steps)
    groups = [[i] for i in range(problem.shared)] + [
        [problem.index(k, w) for w in range(problem.welds)]
        for k in range(problem.shared, len(problem.names))
    ]
    trials = []
    for group in groups:
        xi = x.copy()
        xi[group] += steps[group]
        trials.append(xi)
    columns = evaluator.evaluate(trials)
    jac = np.zeros((len(r0), len(x)))
    for g, (group, evals) in enumerate(zip(groups, columns, strict=True)):
        r = stacked(evals)
        if r is None:
            bad = next(e for e in evals if e.residual is None)
            raise CalibrationError(
                f"cannot differentiate with respect to {problem.names[g]}: weld "
                f"{bad.path} fails {100 * step:.2g} % away from x = {x[group[0]]:.4g}: {bad.reason}; "
                "narrow its bounds or leave it out of --params"
            )
        if len(group) == 1 and g < problem.shared:
            jac[:, group[0]] = (r - r0) / steps[group[0]]
        else:
            for w, i in enumerate(group):
                b = blocks[w]
                jac[b, i] = (r[b] - r0[b]) / steps[i]
    return jac


class _Secant:
    """The Jacobian between fresh ones: Broyden's rank-one update at every residual the
    optimiser asks for, ``J += (r − r_a − J·dx) dxᵀ / dxᵀdx`` from the current iterate
    ``x_a`` (rejected trials included: each is a secant along a new direction)."""

    def __init__(self, x: np.ndarray, r: np.ndarray, jac: np.ndarray) -> None:
        self.x, self.r, self.jac = x.copy(), r, jac.copy()

    def update(self, x: np.ndarray, r: np.ndarray) -> None:
        dx = x - self.x
        dd = float(dx @ dx)
        if dd > 0:
            self.jac += np.outer(r - self.r - self.jac @ dx, dx / dd)

    def move(self, x: np.ndarray, r: np.ndarray) -> np.ndarray:
        """The optimiser accepted ``x``: it becomes the point updates start from."""
        self.x, self.r = x.copy(), r
        return self.jac.copy()


class _Subspace:
    """An orthonormal basis U (m x at most ``capacity``) of every vector one pass of
    ``least_squares`` works with, so that the optimiser sees coordinates ``Uᵀv`` (a few
    dozen numbers) instead of m = 128 000 residuals.

    It starts as the QR factors of [J, r] at the pass's start and takes in each residual
    the optimiser asks for (its part outside U, Gram-Schmidt twice). Broyden's updates
    combine J with those residuals only, so every J, r and secant J of the pass lies in U:
    the coordinates are exact (‖Uᵀv‖ = ‖v‖, (UᵀJ)ᵀ(Uᵀr) = Jᵀr, (UᵀJ)ᵀ(UᵀJ) = JᵀJ) and the
    trust-region steps, which read nothing else, are those of the full problem, with an
    SVD of a (capacity + n) x n matrix per step instead of one of (m + n) x n. Unused
    coordinates are zero."""

    def __init__(self, jac: np.ndarray, r: np.ndarray, capacity: int) -> None:
        m, n = jac.shape
        q, rr = np.linalg.qr(np.column_stack([jac, r]))
        self.basis = np.zeros((m, capacity))
        self.basis[:, : n + 1] = q
        self.size = n + 1
        self.jac = np.zeros((capacity, n))
        self.jac[: n + 1] = rr[:, :n]
        self.r = np.zeros(capacity)
        self.r[: n + 1] = rr[:, n]

    def coords(self, v: np.ndarray) -> np.ndarray:
        """Uᵀv, U first extended by the part of ``v`` outside it (unless rounding-small)."""
        u = self.basis[:, : self.size]
        c = u.T @ v
        rest = v - u @ c
        again = u.T @ rest
        c += again
        rest -= u @ again
        out = np.zeros(self.basis.shape[1])
        out[: self.size] = c
        norm = float(np.linalg.norm(rest))
        if norm > 1e-12 * float(np.linalg.norm(v)):
            if self.size == len(out):
                raise RuntimeError("calibration subspace full: more residuals than max_nfev")
            self.basis[:, self.size] = rest / norm
            out[self.size] = norm
            self.size += 1
        return out


def gauss_newton_step(
    jac: np.ndarray, r: np.ndarray, x: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> tuple[np.ndarray, float]:
    """(the bounded Gauss-Newton step from ``x``, the share of ‖r‖² it predicts to remove).

    ``jac`` and ``r`` may be coordinates in an orthonormal basis holding r and J's columns
    (:class:`_Subspace`): ‖r + J·step‖ is the same there."""
    step = lsq_linear(jac, -r, bounds=(lower - x, upper - x), method="bvls").x
    rr = float(r @ r)
    return step, (rr - float(np.sum((r + jac @ step) ** 2))) / rr if rr > 0 else 0.0


def _trust_region_pass(
    fun: Callable[[np.ndarray], np.ndarray | None],
    failed: np.ndarray,
    sub: _Subspace,
    x: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
) -> OptimizeResult:
    """One pass of ``least_squares`` from ``x`` on the coordinates of ``sub`` (which holds
    J and r at ``x``), its Jacobian the secant one (:class:`_Secant`). ``fun`` is None where
    a simulation fails: the optimiser then sees ``failed`` (a large residual) and the secant
    is left as it was.

    Method ``trf`` with the exact trust-region solver (an SVD per step, now of the small
    coordinate matrix): ``tr_solver="lsmr"`` on the full Jacobian ended the moved plant's
    pilot natural frequency, damping and actuator leakage 7-17 % off with intervals that
    missed the truth."""
    seen: dict[bytes, np.ndarray] = {x.tobytes(): sub.r}
    secant = _Secant(x, sub.r, sub.jac)

    def coords(x: np.ndarray) -> np.ndarray:
        key = x.tobytes()
        if key not in seen:
            r = fun(x)
            seen[key] = sub.coords(failed if r is None else r)
            if r is not None:
                secant.update(x, seen[key])
        return seen[key]

    return least_squares(
        coords, x, jac=lambda x: secant.move(x, coords(x)), bounds=(lower, upper),
        method="trf", x_scale=1.0, xtol=XTOL, ftol=FTOL, gtol=1e-10, max_nfev=MAX_NFEV,
    )  # fmt: skip


def least_squares_fit(
    evaluator: Evaluator,
    x0: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    start: tuple[np.ndarray, np.ndarray] | None = None,
) -> FitResult:
    """Minimise ½‖r(x)‖² within the bounds from ``x0`` (where every weld must run).

    ``start``: (r, J) at ``x0`` if known (J may be approximate, e.g. columns of a Jacobian
    at a nearby point); else both are computed. Each pass runs ``least_squares`` on the
    secant Jacobian (:class:`_Secant`), then takes a fresh finite-difference Jacobian at
    its answer; the fit ends when the bounded Gauss-Newton step with that Jacobian moves no
    parameter by more than :data:`STEP_TOL` or would remove less than :data:`GAIN_TOL` of
    the cost, else the next pass starts there (at most :data:`MAX_PASSES`). The returned
    Jacobian is the fresh one at ``x`` (what the identifiability rules read).
    """
    t0 = time.perf_counter()
    runs0 = evaluator.runs
    if start is None:
        r_first = stacked_at(evaluator, x0, "at the start")
        jac0 = jacobian(evaluator, x0, r_first, lower, upper)
    else:
        r_first, jac0 = start
    failed = np.full(
        len(r_first), np.sqrt(FAILED_COST_FACTOR * float(r_first @ r_first) / len(r_first))
    )
    cache: dict[bytes, np.ndarray | None] = {x0.tobytes(): r_first}

    def fun(x: np.ndarray) -> np.ndarray | None:
        key = x.tobytes()
        if key not in cache:
            cache[key] = stacked(evaluator.evaluate([x])[0])
        return cache[key]

    x, jac, nfev, message, r = x0, jac0, 0, "", r_first
    capacity = len(x0) + 1 + MAX_NFEV  # [J, r] and every residual a pass may ask for
    sub = _Subspace(jac0, r_first, capacity)
    for _ in range(MAX_PASSES):
        res = _trust_region_pass(fun, failed, sub, x, lower, upper)
        x, nfev, message = np.asarray(res.x), nfev + int(res.nfev), str(res.message)
        r = fun(x)  # accepted steps lower the cost, so x is never a failed run
        assert r is not None
        jac = jacobian(evaluator, x, r, lower, upper)
        sub = _Subspace(jac, r, capacity)
        step, gain = gauss_newton_step(sub.jac, sub.r, x, lower, upper)
        if np.max(np.abs(step)) <= STEP_TOL or gain <= GAIN_TOL:
            break
    return FitResult(
        x, r, jac, evaluator.blocks, float(0.5 * r @ r), nfev, message, evaluator.runs - runs0,
        time.perf_counter() - t0,
    )  # fmt: skip
