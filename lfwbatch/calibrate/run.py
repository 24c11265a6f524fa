"""Calibrate a machine sheet to fault-free welds: screen, split, fit, assess, score, write.

1. Every weld is read and simulated at the prior (the sheet as given); a weld that cannot
   be read or simulated is an error naming it. The welds are screened as ``limits build``
   screens them (:func:`lfwbatch.limits.screening.screen`, robust z of the per-phase
   residual statistics, all welds pooled because a calibration set holds few welds per
   component); a weld that stands out is dropped with its reason.
2. The welds are split into fit and held-out welds (:mod:`lfwbatch.calibrate.split`).
3. The Jacobian at the prior over the fit welds prunes the parameters whose sensitivity
   is below noise (rule 1 of :mod:`lfwbatch.calibrate.identifiability`); the rest are
   fitted (:mod:`lfwbatch.calibrate.fit`), the weld friction one value per weld
   (:mod:`lfwbatch.calibrate.layout`). Collinearity is judged at the solution, not at
   the prior: the Jacobian there is the one that matters, and on the moved plant a pair
   that looked collinear at the prior (the pilot's natural frequency and the 3rd-stage
   flow gain, r = 0.96) was then left at a prior 15 % off. At the solution all six rules
   are applied to the shared parameters (per-weld ones profiled out) and rule 6 to the
   per-weld means; a parameter that fails is put back at its prior and the others
   refitted from the Jacobian known (up to :data:`MAX_ROUNDS` rounds, and a last refit
   when the last round holds one), but for one that
   fails only by hanging on a held value, which stays fitted as that value's stand-in.
   The rounds after the first fit the full-band objective (the accelerometer's band above
   the low-pass added, :mod:`lfwbatch.calibrate.residual`), from a fresh Jacobian of every
   parameter at a finer step where the first round's low band left the values; the rules
   of those rounds read it (what the prune and the first round held stays held). When all
   pass on it, the profile check (:mod:`lfwbatch.calibrate.profile`) moves each one the
   others nearly explain by 10 % and refits the rest: it widens their intervals to what that
   shows, and one the welds fit as well 10 % away is not identifiable (it trades off with
   the parameter that moved most in its stead) but keeps its fitted value.
4. The held-out welds are scored at the prior and at the calibrated values; the sheet is
   written only if the held-out objective (the full band's, when the fit had it) improves.
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from threadpoolctl import threadpool_limits

from lfwbatch.batch.limits import learning_rate
from lfwbatch.batch.loop import run_batch
from lfwbatch.batch.residuals import residuals
from lfwbatch.batch.simulate import SimulateOptions, forging_start, machine_for
from lfwbatch.calibrate import parameters as P
from lfwbatch.calibrate.evaluate import Prepared, model_at, prepared
from lfwbatch.calibrate.fit import (
    CalibrationError,
    Evaluator,
    FitResult,
    jacobian,
    least_squares_fit,
    stacked,
    stacked_at,
)
from lfwbatch.calibrate.identifiability import (
    BELOW_NOISE,
    PRIOR_SPREAD,
    Z95,
    Assessment,
    Fixed,
    assess,
)
from lfwbatch.calibrate.layout import PER_WELD, Layout, weld_mean
from lfwbatch.calibrate.profile import check as profile_check
from lfwbatch.calibrate.profile import held_shift, with_held
from lfwbatch.calibrate.sheet import Change, write_calibrated
from lfwbatch.calibrate.split import (
    Score,
    WeldRef,
    default_held_out,
    one_machine,
    score,
    split,
)
from lfwbatch.errors import LfwError, WriteError
from lfwbatch.io.phases import detect_phases
from lfwbatch.io.repair import onto_rate, same_rate, whole_multiple
from lfwbatch.io.store import check_writable
from lfwbatch.limits.screening import screen
from lfwbatch.limits.settings import LimitSettings
from lfwbatch.limits.summary import WeldResiduals, summarise
from lfwbatch.sim.run import SimResult

#: Fewest welds calibration takes: screening compares at least three, and one is held out.
MIN_WELDS = 3
MAX_ROUNDS = 4


@dataclass(frozen=True)
class CalibrateOptions:
    """What a calibration needs besides the files."""

    simulate: SimulateOptions = SimulateOptions()
    params: tuple[str, ...] | None = None
    held_out: int | None = None
    jobs: int = 1
    backend: str = "loky"
    scheduler: str | None = None
    #: Take the recorded transducers' own gain and zero out of the residual
    #: (:mod:`lfwbatch.calibrate.transducers`); off where what follows reads the
    #: recordings as they are (missing-physics discovery).
    transducers: bool = True
    #: Fit the accelerometer's band above the low-pass too, in every round after the
    #: first (:mod:`lfwbatch.calibrate.residual`); off where what follows locates mismatches by
    #: band itself (missing-physics discovery).
    full_band: bool = True


@dataclass(frozen=True)
class ParameterResult:
    """One parameter's outcome [SI, ``unit``]: ``ci95`` None when not identifiable."""

    name: str
    label: str
    prior: float
    value: float
    ci95: tuple[float, float] | None
    unit: str
    identifiable: bool
    reason: str
    lower: float
    upper: float
    #: The parameters held at their priors that this one was fitted in the stead of (rule
    #: 2-3 partners): not identifiable by itself, its value carries their combination.
    stands_in_for: tuple[str, ...] = ()
    #: The fitted parameter it trades off with along a curved valley (the profile check:
    #: the welds fit as well 10 % away): not identifiable, its value one point of the valley.
    trades_with: tuple[str, ...] = ()

    @property
    def fitted(self) -> bool:
        """Whether the value is the fit's (identifiable, standing in for a partner, or a
        point of a valley it trades off along)."""
        return self.identifiable or bool(self.stands_in_for) or bool(self.trades_with)

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name, "prior": self.prior, "value": self.value,
            "ci95": None if self.ci95 is None else list(self.ci95), "unit": self.unit,
            "identifiable": self.identifiable, "reason": self.reason,
            "stands_in_for": list(self.stands_in_for), "trades_with": list(self.trades_with),
        }  # fmt: skip


@dataclass(frozen=True, eq=False)
class HeldOutRun:
    """One held-out weld with its prior and calibrated model runs (for the report)."""

    weld: Prepared
    prior: SimResult
    calibrated: SimResult


@dataclass(frozen=True, eq=False)
class CalibrationResult:
    """Everything a calibration found; :meth:`to_json` is the ``--json`` object."""

    parameters: tuple[ParameterResult, ...]
    before: Score
    after: Score
    welds_fit: tuple[str, ...]
    welds_held_out: tuple[str, ...]
    dropped: tuple[tuple[str, str], ...]
    written: bool
    out: Path
    assessment: Assessment | None
    fits: tuple[FitResult, ...]
    runs: int
    example: HeldOutRun | None
    notes: tuple[str, ...]
    #: CPU time [s] of the fit's model runs (summed over the workers).
    cpu_s: float = 0.0
    #: (file, why) of each byte-identical copy of another file, processed once as that file.
    copies: tuple[tuple[str, str], ...] = ()

    def to_json(self) -> dict[str, Any]:
        return {
            "parameters": [p.to_json() for p in self.parameters],
            "nrmse_before": self.before.nrmse,
            "nrmse_after": self.after.nrmse,
            "welds_fit": list(self.welds_fit),
            "welds_held_out": list(self.welds_held_out),
            "written": self.written,
            "welds_dropped": [{"weld_id": w, "reason": r} for w, r in self.dropped],
            "files_duplicate": [{"file": f, "reason": r} for f, r in self.copies],
        }


def _screen_task(
    path: str, options: SimulateOptions, rate_hz: float | None = None
) -> tuple[str, Any, str, float]:
    """Simulate one weld at the prior and summarise its residuals (in a worker), on
    ``rate_hz`` [Hz] when given (:func:`lfwbatch.io.repair.onto_rate`); returns (path,
    summary or None, reason, the rate it was summarised at)."""
    try:
        prep = prepared(path, options)
        weld, start = prep.weld, prep.forging_start_s
        if rate_hz is not None and not same_rate(weld.sample_rate_hz, rate_hz):
            weld = onto_rate(weld, rate_hz, "the other welds' screening")
            start = forging_start(weld)
        machine = machine_for(options.machine_path)
        result = model_at(weld, machine, {}, options, start)
        if not result.ok:
            return path, None, f"its simulation fails at the prior sheet: {result.reason}", 0.0
        w = WeldResiduals(
            weld.weld_id, weld.component, "", weld.time_s,
            residuals(weld, result.channels, machine), detect_phases(weld).boundaries,
            machine_id=weld.machine_id,
        )  # fmt: skip
        return path, summarise(w, LimitSettings()), "", weld.sample_rate_hz
    except LfwError as exc:
        return path, None, str(exc), 0.0


def _rate_reason(rate_hz: float, common_hz: float) -> str:
    """Why a weld at ``rate_hz`` [Hz] cannot be screened beside welds at ``common_hz`` [Hz],
    and what to do."""
    how = "slower than" if rate_hz < common_hz else "no whole multiple of"
    return (
        f"recorded at {rate_hz:g} Hz, {how} the {common_hz:g} Hz of most of the welds: it "
        "cannot be brought onto their rate, and a residual's spread per sample depends on "
        "the rate, so screening cannot compare it with them. Fix: calibrate the welds at "
        f"{rate_hz:g} Hz on their own, or export this one at {common_hz:g} Hz or a whole "
        "multiple of it"
    )


def screen_welds(
    paths: Sequence[str],
    options: CalibrateOptions,
    say: Callable[[str], None],
    copies: list[tuple[str, str]] | None = None,
) -> tuple[list[str], list[tuple[str, str]]]:
    """(accepted paths, [(weld id, reason)] dropped); bad welds are one error. Welds are
    compared on one sample rate, their most common (the others decimated onto it, as
    ``limits build`` does; one that cannot be is a bad weld): a residual's spread per sample
    depends on the rate. A byte-identical copy of another file is processed once, as that
    file; ``copies`` receives (path, why) of each."""
    copies = [] if copies is None else copies

    def skipped(path: str, status: str, reason: str) -> tuple[str, Any, str, float]:
        if status == "duplicate":
            copies.append((path, reason))
        return path, None, f"{status}: {reason}", 0.0

    def batch(items: list[str], rate: float | None) -> list[tuple[str, Any, str, float]]:
        return list(
            run_batch(
                items, _screen_task, (options.simulate, rate), skipped,
                read=options.simulate.read, jobs=options.jobs, backend=options.backend,
                scheduler=options.scheduler,
            )
        )  # fmt: skip

    found = batch(list(paths), None)
    found = [f for f in found if f[0] not in dict(copies)]
    rates = [f[3] for f in found if f[1] is not None]
    if rates:
        common = learning_rate(rates)
        other = [f for f in found if f[1] is not None and not same_rate(f[3], common)]
        redo = [f[0] for f in other if f[3] > common and whole_multiple(f[3], common)]
        again = {f[0]: f for f in batch(redo, common)} if redo else {}
        cannot = {f[0]: (f[0], None, _rate_reason(f[3], common), 0.0) for f in other}
        found = [again.get(f[0], cannot.get(f[0], f)) for f in found]
    found.sort(key=lambda f: f[0])
    bad = [f"{path}: {reason}" for path, summary, reason, _ in found if summary is None]
    if bad:
        raise LfwError(
            f"{len(bad)} weld(s) cannot be used; fix or leave them out:\n  " + "\n  ".join(bad)
        )
    summaries = [f[1] for f in found]
    one_machine({f[0]: f[1].machine_id for f in found}, "calibrate")
    settings = replace(LimitSettings(), min_welds=MIN_WELDS)
    verdicts = screen(summaries, [], settings, component="(all components)")
    accepted, dropped = [], []
    for (path, *_), v in zip(found, verdicts, strict=True):
        if v.accepted:
            accepted.append(path)
        else:
            dropped.append((v.weld_id, f"{v.reason} (file {path})"))
    if len(accepted) < MIN_WELDS:
        raise LfwError(
            f"only {len(accepted)} fault-free weld(s) left after screening; calibration needs "
            f"at least {MIN_WELDS}: {_dropped_text(dropped)}"
        )
    return accepted, dropped


def _dropped_text(dropped: Sequence[tuple[str, str]]) -> str:
    """The welds screening ``dropped`` ((weld id, reason)) in words, for an error that
    stops the command before they are printed."""
    return f"screening dropped {len(dropped)} weld(s) as not fault-free: " + "; ".join(
        f"{weld_id}: {reason}" for weld_id, reason in dropped
    )


@dataclass
class _Tally:
    """Model runs and their CPU time [s] over every evaluator of a calibration."""

    runs: int = 0
    cpu_s: float = 0.0

    def add(self, ev: Evaluator) -> None:
        self.runs += ev.runs
        self.cpu_s += ev.cpu_s


@dataclass(frozen=True, eq=False)
class _Rounds:
    """What the fit rounds found: SI values (an array per name: one entry, or one per
    weld), the last assessment of the shared parameters, the reasons of those left at
    their priors, and the fits."""

    values: dict[str, np.ndarray]
    assessment: Assessment | None
    reasons: dict[str, str]
    fits: list[FitResult]
    trades: frozenset[frozenset[str]] = frozenset()
    #: Fitted, but the welds fit as well 10 % away (the profile check of the last round):
    #: name -> (the parameter it trades off with, reason).
    valley: Mapping[str, tuple[str, str]] = field(default_factory=dict)

    def stand_ins(self) -> dict[str, tuple[str, ...]]:
        """Fitted parameter -> the held values it was fitted in the stead of: its partners
        of rules 2-3, or the one it hangs on (rules 5-6, :attr:`Assessment.conditional`)."""
        out: dict[str, list[str]] = {}
        if self.assessment is not None:
            for name, held in self.assessment.conditional.items():
                out[name] = [held]
        for pair in self.trades:
            a, b = sorted(pair)
            for kept, held in ((a, b), (b, a)):
                if kept not in self.reasons and held in self.reasons:
                    out.setdefault(kept, []).append(held)
        return {k: tuple(sorted(v)) for k, v in out.items()}


def _family_check(p: P.Parameter, values: np.ndarray) -> str:
    """Rule 6 for a per-weld parameter: "" if the welds' mean is known better than the prior."""
    mean, half = weld_mean(values)
    if half <= Z95 * PRIOR_SPREAD * abs(mean):
        return ""
    return (
        f"fitted per weld, its mean is known to ±{100 * half / abs(mean):.3g} % (95 %), no "
        f"better than the ±{100 * Z95 * PRIOR_SPREAD:.0f} % the sheet's assumed values are "
        f"taken to be off by: the welds disagree on it"
    )


def _stacked_each(ev: Evaluator, xs: list[np.ndarray]) -> list[np.ndarray | None]:
    """The stacked residual at each of ``xs`` (None where a weld fails)."""
    return [stacked(evals) for evals in ev.evaluate(xs)]


def _held_along_valley(
    evaluator_for: Callable[[Layout, bool], Evaluator],
    fl: Layout,
    fit: FitResult,
    values: Mapping[str, np.ndarray],
    held: Sequence[tuple[P.Parameter, tuple[str, ...]]],
    columns: Mapping[str, np.ndarray],
    last: Assessment,
    zero_prior: Sequence[bool],
    tally: _Tally,
    full_band: bool,
) -> Assessment:
    """``last`` with each interval's held part taken along the valley: every shared value
    held at its prior (with the fitted parameters standing in for it) is moved by its
    assumed error and the fitted ones refitted (:func:`lfwbatch.calibrate.profile.held_shift`:
    on seed 23, with three refit steps, the actuator leakage's ±15 % moved the pilot damping
    by 2.4 % along the valley, by 0.03 % along the tangent), and rules 5-6 read the widened intervals
    (:func:`lfwbatch.calibrate.profile.with_held`)."""
    n = len(fl.shared)
    shifts, counted, names = [], [], []
    for h, partners in held:
        if h.name in PER_WELD:
            continue
        lay = Layout.of([*fl.params, h], fl.welds)
        ev = evaluator_for(lay, full_band)
        jac = np.column_stack([fit.jac[:, :n], columns[h.name], fit.jac[:, n:]])
        shift = held_shift(
            partial(_stacked_each, ev), lay.x(values), fit.residual, jac, n, *lay.bounds()
        )
        tally.add(ev)
        shifts.append(shift[:n])
        counted.append([q.name not in partners for q in fl.shared])
        names.append(h.name)
    if not shifts:
        return last
    lo, hi = fl.bounds()
    return with_held(
        last, np.column_stack(shifts), np.column_stack(counted), names, fit.x[:n], lo[:n],
        hi[:n], zero_prior,
    )  # fmt: skip


class Noise(NamedTuple):
    """The norm the sheet's sensor noise alone gives the fit welds' residual: the low
    bands', and with the high bands (:class:`lfwbatch.calibrate.residual.ResidualPlan`)."""

    low: float
    full: float


def _fit_rounds(
    evaluator_for: Callable[[Layout, bool], Evaluator],
    params: list[P.Parameter],
    welds: int,
    noise: Noise,
    say: Callable[[str], None],
    tally: _Tally,
    full_band: bool = False,
) -> _Rounds:
    """Prune at the prior, fit, re-assess (module docstring). Every fit starts from the
    Jacobian already known (the prior's for the first, the last fit's columns for a
    refit), so a round costs one fresh Jacobian at its solution besides the optimiser's
    residuals. With ``full_band``, the rounds after the first fit the full-band objective
    (``evaluator_for(layout, True)``), from a Jacobian of every parameter at the first
    round's values: the rules of those rounds and the profile check read it. What the prune
    at the prior and the first round held stays held (judged on the low band, where the
    values were too far for the full band's 450 Hz phase), but for the trade-off partners
    that come back."""
    reasons: dict[str, str] = {}
    on_full_band = False  # whether the rounds fit the full band now
    lay = Layout.of(params, welds)
    ev = evaluator_for(lay, False)
    x0 = lay.x({})
    lo, hi = lay.bounds()
    r0 = stacked_at(ev, x0, "at the prior")
    say(f"Jacobian at the prior: {len(params)} parameters x {welds} welds")
    j0 = jacobian(ev, x0, r0, lo, hi)
    tally.add(ev)
    one = lay.collapse(j0)  # a per-weld parameter moved alike in every weld
    xs = np.array([p.x(p.prior) for p in lay.params])
    a0 = assess(
        one, r0, ev.blocks, [p.name for p in lay.params], xs, *P.x_bounds(list(lay.params)),
        noise.low, False, zero_prior=[p.prior == 0 for p in lay.params],
    )  # fmt: skip
    for p, why in zip(lay.params, a0.reasons, strict=True):
        if why.startswith(BELOW_NOISE):
            reasons[p.name] = why
    free = [p for p in lay.params if p.name not in reasons]
    columns = {p.name: one[:, i] for i, p in enumerate(lay.params)}  # the latest of each
    if not free:
        raise LfwError(
            "these welds inform none of the parameters: "
            + "; ".join(f"{k}: {v}" for k, v in reasons.items())
        )
    values = lay.values(x0)
    old, r_start, j_old = lay, r0, j0
    fits, last = [], None
    trades: set[frozenset[str]] = set()
    valley: dict[str, tuple[str, str]] = {}
    readmitted: dict[str, str] = {}  # name -> the reason it was held before
    for round_ in range(MAX_ROUNDS):
        fl = Layout.of(free, welds)
        j_start = np.column_stack(
            [j_old[:, old.columns(p)] if p in old.params else columns[p.name][:, None]
             for p in fl.params]
        )  # fmt: skip
        say(f"fit {round_ + 1}{' (full band)' if on_full_band else ''}: "
            f"{', '.join(p.name for p in fl.params)}")  # fmt: skip
        ev = evaluator_for(fl, on_full_band)
        lo, hi = fl.bounds()
        x_start = np.clip(fl.x(values), lo, hi)
        if r_start is None:
            r_start = stacked(ev.evaluate([x_start])[0])
            if r_start is None:
                raise CalibrationError(
                    "the welds cannot be simulated with the parameters left out put back at "
                    "their priors; leave them out of --params"
                )
        fit = least_squares_fit(ev, x_start, lo, hi, (r_start, j_start))
        fits.append(fit)
        values.update(fl.values(fit.x))
        columns.update(zip((p.name for p in fl.params), fl.collapse(fit.jac).T, strict=True))
        shared = fl.shared
        # held values whose error reaches the fitted ones (one split off by rules 2-3:
        # but for its partner, which stands in for it)
        held = [p.name for p in params if p not in free]
        held_cols = np.column_stack([columns[h] for h in held]) if held else fit.jac[:, :0]
        stand_ins = tuple(tuple(q for t in trades if h in t for q in t if q != h) for h in held)
        n = len(shared)
        last = assess(
            fl.profiled(fit.jac[:, :n], fit.jac, fit.blocks), fit.residual, fit.blocks,
            [p.name for p in shared], fit.x[:n], lo[:n], hi[:n],
            noise.full if on_full_band else noise.low,
            fixed=Fixed(tuple(held), fl.profiled(held_cols, fit.jac, fit.blocks), stand_ins),
            zero_prior=[p.prior == 0 for p in shared],
        )  # fmt: skip
        trades |= last.trades
        failed = {
            p.name: why
            for p, ok, why in zip(shared, last.identifiable, last.reasons, strict=True)
            if not ok and p.name not in last.conditional
        }
        for p in fl.per_weld:
            why = _family_check(p, values[p.name])
            if why:
                failed[p.name] = why
        reasons.update(failed)
        for p in free:
            if p.name in failed:
                values[p.name] = np.full(len(fl.columns(p)), p.prior)
        # a parameter held because it traded off with one that is now held too comes back
        back = [
            p for p in params
            if p.name in reasons and p.name not in readmitted
            and any(p.name in t and all(q in reasons for q in t) for t in trades)
        ]  # fmt: skip
        if not failed and not back and on_full_band == full_band:  # the last round: profiles
            say(f"profiles {round_ + 1}: the fitted values moved 10 %, the others refitted")
            zero = [p.prior == 0 for p in shared]
            last, valley = profile_check(
                partial(_stacked_each, ev), fit.x, fit.residual, fit.jac, last, lo, hi, zero
            )
            held_params = [p for p in params if p not in free]
            last = _held_along_valley(
                evaluator_for, fl, fit, values, list(zip(held_params, stand_ins, strict=True)),
                columns, last, zero, tally, on_full_band,
            )  # fmt: skip
            tally.add(ev)
            break
        tally.add(ev)
        if round_ == MAX_ROUNDS - 1 and failed:
            refit = _refit_without(
                evaluator_for, fl, fit, values, on_full_band, reasons, say, tally
            )
            if refit is not None:
                fits.append(refit)
            break
        for p in back:
            readmitted[p.name] = reasons.pop(p.name)
        free = [p for p in params if p.name not in reasons]
        old, r_start, j_old = fl, None, fit.jac
        if not free:
            break
        if full_band and not on_full_band:  # the rounds after the first fit the full band
            on_full_band = True
            r_start, j_old, old = _full_band_start(evaluator_for, params, welds, values, say, tally)
            columns.update(zip((p.name for p in old.params), old.collapse(j_old).T, strict=True))
    # the rounds ran out with a readmitted parameter not refitted, or held again in the
    # last assessment: it stays held
    for p in params:
        if p.name in reasons or p.name in PER_WELD:
            continue
        i = last.names.index(p.name) if last is not None and p.name in last.names else None
        kept = i is not None and (last.identifiable[i] or p.name in last.conditional)  # type: ignore[union-attr]
        if not kept and p.name not in valley:
            last_word = last.reasons[i] if i is not None else ""  # type: ignore[union-attr]
            reasons[p.name] = readmitted.get(p.name) or last_word or "not refitted: no rounds left"
            values[p.name] = np.array([p.prior])
    return _Rounds(values, last, reasons, fits, frozenset(trades), valley)


def _refit_without(
    evaluator_for: Callable[[Layout, bool], Evaluator],
    fl: Layout,
    fit: FitResult,
    values: dict[str, np.ndarray],
    full_band: bool,
    reasons: Mapping[str, str],
    say: Callable[[str], None],
    tally: _Tally,
) -> FitResult | None:
    """The rounds ran out with parameters just held: the others of ``fl`` refitted once
    more with them at their priors (``values`` updated), so that the sheet never pairs a
    value put back at its prior with values fitted beside it free (the first version of the
    full-band rounds did: on seed 23 the pilot's natural frequency went back 26 % off beside
    a damping fitted with it free, and the servo drive's NRMSE on independent welds went to
    13.7 times the true values'). Their intervals stay the last assessment's, made with the
    held ones free: no narrower than with them held. None if nothing is left to fit or a
    weld fails there, which leaves the others at the values fitted beside the held ones."""
    rest = [p for p in fl.params if p.name not in reasons]
    if not rest:
        return None
    lay = Layout.of(rest, fl.welds)
    ev = evaluator_for(lay, full_band)
    lo, hi = lay.bounds()
    x = np.clip(lay.x(values), lo, hi)
    r = stacked(ev.evaluate([x])[0])
    if r is None:
        tally.add(ev)
        return None
    say(f"fit without {', '.join(p.name for p in fl.params if p.name in reasons)}: no rounds left")
    jac = np.column_stack([fit.jac[:, fl.columns(p)] for p in lay.params])
    out = least_squares_fit(ev, x, lo, hi, (r, jac))
    values.update(lay.values(out.x))
    tally.add(ev)
    return out


def _full_band_start(
    evaluator_for: Callable[[Layout, bool], Evaluator],
    params: list[P.Parameter],
    welds: int,
    values: Mapping[str, np.ndarray],
    say: Callable[[str], None],
    tally: _Tally,
) -> tuple[np.ndarray, np.ndarray, Layout]:
    """The full-band residual at ``values`` and its Jacobian over every parameter (held
    ones too: the rules read their columns), for the round that fits the full band."""
    every = Layout.of(params, welds)
    ev = evaluator_for(every, True)
    lo, hi = every.bounds()
    x = np.clip(every.x(values), lo, hi)
    r = stacked_at(ev, x, "at the values the first fit reached (narrow the bounds)")
    say(f"Jacobian of the full band: {len(params)} parameters x {welds} welds")
    jac = jacobian(ev, x, r, lo, hi)
    tally.add(ev)
    return r, jac, every


#: A held-out signal whose NRMSE the calibrated values raise by more than this share is
#: named in the output's notes (the sheet is judged on the objective of all signals).
WORSE_BY = 0.10


def worse_signals(before: dict[str, float], after: dict[str, float]) -> list[str]:
    """Notes naming the held-out signals the calibrated values fit worse than the prior
    by more than :data:`WORSE_BY` (NRMSE fractions per signal): a sheet that trades one
    signal for the others, or a fit in a wrong valley, says so where users look."""
    worse = [s for s, b in before.items() if s in after and after[s] > (1.0 + WORSE_BY) * b]
    return [
        f"held-out NRMSE of {s} rose from {100 * before[s]:.3g} % at the prior to "
        f"{100 * after[s]:.3g} % calibrated: the fit trades it for the other signals; if "
        "that signal matters, check the parameters it hangs on (the report's correlations)"
        for s in worse
    ]


def _stand_in_note(partners: Sequence[str]) -> str:
    return (
        f"not identifiable by itself: these welds tell only its combination with "
        f"{' and '.join(partners)} (held at the prior, rules 2-3), so it was fitted in their "
        "stead and its value makes up for their priors' error: the sheet takes it so the "
        "model keeps the combination; its interval is the combination's, not its own"
    )


def _valley_note(why: str) -> str:
    return (
        f"not identifiable from these welds: {why}. It keeps its fitted value, one point of "
        "that valley, with the interval the profile gives: the sheet takes it so the model "
        "keeps the fit (held at its prior, such a value cost another signal its fit)"
    )


def _hangs_on_note(held: str, why: str) -> str:
    return (
        f"not identifiable by itself: {why}. The welds tell it given {held}'s prior, so it "
        f"was fitted at that prior and its value makes up for that prior's error: the sheet "
        f"takes it so the model keeps what the welds tell; its interval is the welds' alone, "
        f"given {held}"
    )


def calibrate(
    paths: Sequence[str | Path],
    out: str | Path,
    options: CalibrateOptions,
    say: Callable[[str], None] = lambda _: None,
    day: str | None = None,
) -> CalibrationResult:
    """Calibrate the sheet of ``options`` to the welds at ``paths``; writes ``out`` if the
    held-out welds improve (see module docstring). ``say`` receives progress lines."""
    files = sorted(str(p) for p in paths)
    machine = machine_for(options.simulate.machine_path)  # a broken sheet: one error
    if len(files) < MIN_WELDS:
        raise LfwError(
            f"calibration needs at least {MIN_WELDS} fault-free welds (screening compares "
            f"them and one is held out); got {len(files)}"
        )
    # unknown names and the sheet's bad bounds before any simulation
    P.resolve(machine, P.requested(options.params, machine.components), machine.components)
    if Path(out).is_dir():
        raise WriteError(f"--out: {out} is a folder: give the file to write (CALIBRATED.toml)")
    check_writable(Path(out).parent, "--out")  # before the fit, not after it
    say(f"screening {len(files)} welds at the prior")
    copies: list[tuple[str, str]] = []
    accepted, dropped = screen_welds(files, options, say, copies)
    preps = {path: prepared(path, options.simulate) for path in accepted}
    refs = [
        WeldRef(path, p.weld.weld_id, p.weld.component, str(p.weld.metadata.get("started_at", "")))
        for path, p in preps.items()
    ]
    k = options.held_out if options.held_out is not None else default_held_out(len(refs))
    try:
        fit_refs, held_refs = split(refs, k)
    except LfwError as exc:  # "for N welds": say which of the files given are not counted
        if not dropped:
            raise
        raise LfwError(f"{exc} ({_dropped_text(dropped)})") from None
    components = {r.component for r in fit_refs}
    params = P.resolve(machine, P.requested(options.params, components), components)
    plans = [preps[r.path].plan for r in fit_refs]
    full_band = options.full_band and all(p.high for p in plans)
    noise = Noise(
        float(np.sqrt(sum(p.noise_norm**2 for p in plans))),
        float(np.sqrt(sum(p.noise_norm**2 + p.high_noise_norm**2 for p in plans))),
    )

    def evaluator_for(lay: Layout, full: bool = False) -> Evaluator:
        sizes = np.cumsum([0] + [p.size(full) for p in plans])
        return Evaluator(
            [r.path for r in fit_refs], lay.problem(options.simulate, options.transducers, full),
            options.jobs, options.backend, options.scheduler,
            blocks=tuple(slice(a, b) for a, b in zip(sizes[:-1], sizes[1:], strict=True)),
        )  # fmt: skip

    tally = _Tally()
    # the main process's linear algebra on one BLAS thread: the cores are the workers'.
    # With OpenBLAS's two threads beside them, JᵀJ of the 128 000 x 21 Jacobian took
    # 0.30 s of CPU, with one 0.006 s (the assessment makes dozens of them)
    with threadpool_limits(limits=1):
        rounds = _fit_rounds(evaluator_for, params, len(fit_refs), noise, say, tally, full_band)
    last, reasons, fits = rounds.assessment, rounds.reasons, rounds.fits
    kept = {n: float(np.mean(v)) for n, v in rounds.values.items() if n not in reasons}
    stand_ins = rounds.stand_ins()
    results = []
    for p in params:
        if p.name in kept and p.name in PER_WELD:
            v, half = weld_mean(rounds.values[p.name])
            per = ", ".join(f"{x:.4g}" for x in rounds.values[p.name])
            note = (
                f"fitted per weld (the weld friction differs from weld to weld): {per} "
                f"[{p.unit}]; the sheet takes their mean"
            )
            results.append(
                ParameterResult(p.name, p.label, p.prior, v, (v - half, v + half), p.unit,
                                True, note, p.lower, p.upper)
            )  # fmt: skip
        elif p.name in kept:
            i = last.names.index(p.name)  # type: ignore[union-attr]
            se = last.se[i] * p.scale  # type: ignore[union-attr]
            v = kept[p.name]
            note = last.reasons[i]  # type: ignore[union-attr]
            partners = stand_ins.get(p.name, ())
            if p.name in last.conditional:  # type: ignore[union-attr]
                se = np.fmax(*last.se_parts[:2, i]) * p.scale  # type: ignore[union-attr]
                note = _hangs_on_note(last.conditional[p.name], note)  # type: ignore[union-attr]
            elif partners:
                note = _stand_in_note(partners)
            trade = rounds.valley.get(p.name)
            if trade is not None:
                note = _valley_note(trade[1]) + (f"; {note}" if partners else "")
            results.append(
                ParameterResult(p.name, p.label, p.prior, v, (v - Z95 * se, v + Z95 * se),
                                p.unit, not partners and trade is None, note, p.lower, p.upper,
                                partners, () if trade is None else (trade[0],))
            )  # fmt: skip
        else:
            results.append(
                ParameterResult(p.name, p.label, p.prior, p.prior, None, p.unit, False,
                                "not identifiable from these welds: " + reasons[p.name],
                                p.lower, p.upper)
            )  # fmt: skip
    held = [preps[r.path] for r in held_refs]
    say(f"scoring {len(held)} held-out welds")
    before = score(held, machine, {}, options.simulate, options.transducers, full_band)
    after = score(held, machine, kept, options.simulate, options.transducers, full_band)
    written = bool(kept) and after.objective < before.objective
    notes = worse_signals(before.nrmse, after.nrmse) if kept else []
    if written:
        changes = [
            Change(
                next(p for p in params if p.name == r.name),
                r.value,
                r.ci95,  # type: ignore[arg-type]
                r.stands_in_for,
                r.trades_with,
            )
            for r in results
            if r.fitted
        ]
        write_calibrated(machine, changes, len(fit_refs), day or dt.date.today().isoformat(), out)
    else:
        notes.append(
            "calibrated sheet not written: the held-out welds do not improve "
            f"(objective {before.objective:.4g} at the prior, {after.objective:.4g} calibrated)"
            if kept
            else "calibrated sheet not written: no parameter is identifiable from these welds"
        )
    example = HeldOutRun(held[0], before.runs[0], after.runs[0]) if held else None
    return CalibrationResult(
        tuple(results), before, after, tuple(r.weld_id for r in fit_refs),
        tuple(r.weld_id for r in held_refs), tuple(dropped), written, Path(out), last,
        tuple(fits), tally.runs, example, tuple(notes), tally.cpu_s, tuple(copies),
    )  # fmt: skip
