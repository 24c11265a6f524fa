"""Discover missing physics: calibrate, locate, explain, accept, say what is unexplained.

1. Every weld is read through the usability gate (a bad weld is one error naming it) and
   the welds are split into training and held-out welds (:func:`lfwbatch.calibrate.split.
   split`, a quarter held out).
2. The sheet is calibrated on the training welds (:func:`lfwbatch.calibrate.calibrate`,
   the parameters of :data:`CALIBRATE_PARAMS`), so parameter error is removed before
   anything is called missing physics.
3. Rounds, up to ``max_effects``: locate the mismatch on the training welds
   (:mod:`lfwbatch.discover.locate`); if nothing is significant, stop. Rank the candidates
   (:func:`lfwbatch.discover.explain.scan`), fit the best few, judge them on the held-out
   welds (:mod:`lfwbatch.discover.accept`) and take the best accepted one that the
   resamples of step 5 choose into the model (:func:`_take`); an accepted one they do not
   choose is reported as uncertain, left out of the model, and the rounds stop.
4. What stays significant is an ``unexplained`` finding.
5. Stability: the training welds are resampled with replacement (:data:`BOOTSTRAP` times,
   seeded) and each round's choice is made again from the kept per-weld sums of squares
   (the scan's grid), among the candidates the round's held-out welds did not refuse
   (:func:`_contenders`), and each unexplained cell's significance is judged again; a finding's
   ``stability`` is the share of resamples that make the same call. Below
   :data:`STABLE` a finding is reported as uncertain, not as a finding.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from lfwbatch.batch.loop import check_backend
from lfwbatch.calibrate.sheet import CALIBRATED_FROM
from lfwbatch.discover import engine
from lfwbatch.discover.accept import Verdict, contradicting, explained_share, verdict
from lfwbatch.discover.engine import Setup
from lfwbatch.discover.explain import Fit, Scan, fit, nuisance, scan
from lfwbatch.discover.library import Candidate, candidate, library
from lfwbatch.discover.locate import (
    Cell,
    WeldCells,
    located,
    pooled_nrmse,
    stroke_location,
    weld_cells,
)
from lfwbatch.discover.phase_free import objective
from lfwbatch.errors import LfwError
from lfwbatch.io.options import ReadOptions
from lfwbatch.io.store import check_writable
from lfwbatch.io.weld import Weld
from lfwbatch.sim.value import load_model

if TYPE_CHECKING:
    from lfwbatch.calibrate.split import WeldRef

#: Fewest welds: two to train on (a spread needs two) and one held out.
MIN_WELDS = 3
#: Sheet values calibrated first: the assumed values a machine's spread moves most, and
#: the cage and tooling mass, which sets the resonance every signal rides on and which no
#: candidate imitates. Without the mass, on a plant whose mass is 24 % below the sheet's,
#: a weld-friction hysteresis was accepted beside the seal friction, standing in for it;
#: with it, the same benchmark archives name every effect they named before, none wrong
#: (docs/discover.md, "A machine the sheet does not describe"). The weld-friction
#: constants and the guide friction are left out: a seal friction looks like a higher
#: weld-friction peak where the parts rub, and calibrated first they took half of it.
CALIBRATE_PARAMS: tuple[str, ...] = (
    "fourth_stage.flow_constant",
    "fluid.bulk_modulus",
    "components.*.resonator_precharge_pa",
    "mechanics.inner_cage_tooling_mass",
)
#: Said with every named effect when the sheet is not one ``lfwbatch calibrate`` wrote.
UNCALIBRATED_NOTE = (
    "the sheet was not calibrated to this machine by `lfwbatch calibrate` (no value in it "
    "says 'calibrated from'); discovery calibrates only "
    f"{', '.join(CALIBRATE_PARAMS)} (none with --no-calibrate), and on a machine the sheet "
    "does not describe the error of the other values can be named as physics: run "
    "`lfwbatch calibrate` on these welds first and give its sheet with --machine "
    "(docs/discover.md, 'A machine the sheet does not describe')"
)
#: Said when ``machine.toml`` is the input sheet as given (:func:`keeps_input_sheet`; a
#: field review on a plant the tool had not seen, nothing concealed: discovery's own step
#: had moved the bulk modulus 6 % off, made 8 held-out signals worse, and was written).
KEPT_NOTE = (
    "no term accepted: machine.toml is the input sheet as given, whose values `lfwbatch "
    "calibrate` fitted with the transducers' own gain and zero taken out; discovery's own "
    "calibration (calibrated.toml) reads the recordings with those errors in them and "
    "served the analysis only"
)
#: Candidates fitted per round (the best of the scan).
TOP = 3
#: Smallest share of the training objective a candidate's grid must remove to be fitted.
MIN_SCAN = 0.05
BOOTSTRAP = 20
STABLE = 0.8
MAX_UNEXPLAINED = 5


@dataclass(frozen=True)
class DiscoverOptions:
    """What discovery needs besides the files."""

    machine_path: str | None = None
    read: ReadOptions = field(default_factory=ReadOptions)
    jobs: int = 1
    held_out: int | None = None
    calibrate_params: tuple[str, ...] = CALIBRATE_PARAMS
    max_effects: int = 3
    seed: int = 0
    #: Effect or term ids of the candidates to consider (None: the whole library).
    candidates: tuple[str, ...] | None = None


@dataclass(frozen=True)
class Finding:
    """One finding (see :meth:`to_json` for the ``--json`` fields)."""

    signal: str
    phase: str
    kind: str
    where: str
    share: float
    share_explained: float
    effect: str
    explanation: str
    parameters: dict[str, dict[str, Any]]
    nrmse_before: dict[str, float]
    nrmse_after: dict[str, float]
    stability: float
    #: The same with contact and forging compared by spectrum (:func:`lfwbatch.discover.locate.pooled_nrmse`).
    nrmse_by_spectrum_before: dict[str, float] = field(default_factory=dict)
    nrmse_by_spectrum_after: dict[str, float] = field(default_factory=dict)
    values: dict[str, float] = field(default_factory=dict)
    verdict: str = ""
    #: (held-out Prepared weld, model run before, model run after) for the report.
    example: Any = field(default=None, repr=False, compare=False)

    @property
    def uncertain(self) -> bool:
        return self.stability < STABLE

    def to_json(self) -> dict[str, Any]:
        return {
            "signal": self.signal, "phase": self.phase, "kind": self.kind,
            "where": self.where, "share": self.share, "share_explained": self.share_explained,
            "effect": self.effect, "explanation": self.explanation,
            "parameters": self.parameters, "nrmse_before": self.nrmse_before,
            "nrmse_after": self.nrmse_after, "stability": self.stability,
            "nrmse_by_spectrum_before": self.nrmse_by_spectrum_before,
            "nrmse_by_spectrum_after": self.nrmse_by_spectrum_after,
        }  # fmt: skip


@dataclass(frozen=True, eq=False)
class Round:
    """One round: the located cells, the scans, the fits and their verdicts."""

    cells: list[Cell]
    scans: list[Scan]
    fits: list[tuple[Fit, Verdict]]
    accepted: Fit | None


@dataclass(frozen=True, eq=False)
class DiscoveryResult:
    """Everything discovery found; :meth:`to_json` is the ``--json`` object."""

    findings: list[Finding]
    uncertain: list[Finding]
    cells: list[Cell]
    rounds: list[Round]
    welds_fit: list[str]
    welds_held_out: list[str]
    sheet: Path
    calibrated: bool
    notes: list[str]
    runs: int

    def to_json(self) -> dict[str, Any]:
        return {
            "findings": [f.to_json() for f in self.findings],
            "uncertain": [f.to_json() for f in self.uncertain],
            "located": [c.to_json() for c in self.cells[:20]],
            "welds_fit": self.welds_fit,
            "welds_held_out": self.welds_held_out,
            "machine": str(self.sheet),
            "calibrated": self.calibrated,
        }


def _nrmse(paths: Sequence[str], runs: Sequence[Any], setup: Setup) -> dict[str, float]:
    """Pooled NRMSE (thesis eq 1, a fraction) per signal over welds ``paths``."""
    err2: dict[str, float] = {}
    act2: dict[str, float] = {}
    for p, res in zip(paths, runs, strict=True):
        prep = engine.weld(p, setup)
        for s in prep.plan.signals:
            a, m = np.asarray(prep.weld[s]), np.asarray(res.channels[s])
            ok = np.isfinite(a)
            err2[s] = err2.get(s, 0.0) + float(np.sum((a[ok] - m[ok]) ** 2))
            act2[s] = act2.get(s, 0.0) + float(np.sum(a[ok] ** 2))
    return {s: float(np.sqrt(err2[s] / act2[s])) for s in err2 if act2[s] > 0}


def _welds(paths: Sequence[str], setup: Setup) -> list[Weld]:
    """The welds at ``paths`` as read once per process."""
    return [engine.weld(p, setup).weld for p in paths]


class _State:
    """The model's current values and its runs, residuals and cells per weld."""

    def __init__(self, setup: Setup, paths: Sequence[str], values: dict[str, float], jobs: int):
        self.setup, self.values = setup, dict(values)
        self.runs = [engine.run(p, values, setup) for p in paths]
        bad = [p for p, r in zip(paths, self.runs, strict=True) if not r.ok]
        if bad:
            raise LfwError(
                f"the model fails on {len(bad)} weld(s) at the sheet's values: {', '.join(bad)} "
                f"({self.runs[paths.index(bad[0])].reason}); check the sheet with --machine"
            )
        machine = engine.model_for(setup).machine
        self.cells: list[WeldCells] = []
        self.res: list[np.ndarray] = []
        for p, r in zip(paths, self.runs, strict=True):
            prep = engine.weld(p, setup)
            self.cells.append(weld_cells(prep.weld, prep.phases, r.channels, machine))
            self.res.append(objective(prep.plan, r.channels))
        self.sse = np.array([float(v @ v) for v in self.res])


def discover(
    paths: Sequence[str | Path],
    out: str | Path,
    options: DiscoverOptions = DiscoverOptions(),
    say: Callable[[str], None] = lambda _: None,
    tick: Callable[[int], None] = lambda _: None,
) -> DiscoveryResult:
    """Discover missing physics in the welds at ``paths``; writes ``out/machine.toml``
    (see module docstring). ``say`` gets progress lines, ``tick`` the number of runs done."""
    files = sorted(str(p) for p in paths)
    outdir = Path(out)
    _enough(len(files))
    check_backend(options.jobs, "loky")  # --jobs 0 ran on one core without a word
    for c in options.candidates or ():
        candidate(c)  # an unknown id: one error before any weld is read
    notes: list[str] = []
    fit_refs, held_refs = split_welds(files, options, notes)
    train = [r.path for r in fit_refs]
    held = [r.path for r in held_refs]
    check_writable(outdir, "--out")  # before the runs, not after them
    earlier = sheet_calibrated(options.machine_path)
    sheet, calibrated, recalibrate, runs = _calibrate(train, outdir, options, say, notes, earlier)
    cands = library() if options.candidates is None else [candidate(c) for c in options.candidates]
    setup = Setup(sheet, tuple(dict.fromkeys(c.term for c in cands)), options.read)
    say("simulating every weld at the calibrated sheet")
    values: dict[str, float] = {}
    tr, ho = _State(setup, train, values, options.jobs), _State(setup, held, values, options.jobs)
    first_cells = located(tr.cells)
    rounds: list[Round] = []
    accepted: list[tuple[Fit, Verdict, _State, _State, list[Cell], Scan]] = []
    unstable: list[tuple[Fit, Verdict, _State, _State, list[Cell], Scan]] = []
    left = list(cands)
    runs += len(train) + len(held)  # the calibration's, then every weld at its sheet
    for _ in range(options.max_effects):
        cells = located(tr.cells)
        sig = [c for c in cells if c.significant]
        if not sig or not left:
            break
        say(
            f"round {len(rounds) + 1}: {len(sig)} located mismatches; ranking {len(left)} candidates"
        )
        scans = scan(left, train, values, tr.sse, setup, options.jobs, tick)
        runs += sum(len(s.values) * len(train) for s in scans)
        ranked = sorted(scans, key=lambda s: -s.reduction()[0])
        free = nuisance(recalibrate, train, values, tr.res, setup, options.jobs, tick)
        runs += len(recalibrate) * len(train)
        if recalibrate and free is None:
            notes.append(
                f"round {len(rounds) + 1}: a run failed at a 1 % step of the calibrated values; "
                "the candidates were fitted with them held"
            )
            say(notes[-1])
        tried: list[tuple[Fit, Verdict, _State]] = []
        for s in ranked[:TOP]:
            if s.reduction()[0] < MIN_SCAN:
                break
            say(f"fitting {s.candidate.effect} (scan removes {100 * s.reduction()[0]:.0f} %)")
            f = fit(s, train, values, setup, options.jobs, tick, free)
            if f is None:
                continue
            runs += f.evaluations * len(train)
            new = {**values, **f.values}
            h2 = _State(setup, held, new, options.jobs)
            keys = [(c.signal, c.phase, c.kind) for c in sig]
            before, after = [dict(w.energy) for w in ho.cells], [dict(w.energy) for w in h2.cells]
            share = explained_share(before, after, keys)
            v = verdict(f, ho.sse, h2.sse, share, contradicting(before, after))
            say(f"  {s.candidate.effect}: {v.reason}")
            tried.append((f, v, h2))
        rivals = _contenders(scans, tried)
        best, shaky = _take(tried, rivals, _bootstrap(len(train), options.seed))
        rounds.append(Round(cells, scans, [(f, v) for f, v, _ in tried], best[0] if best else None))
        if shaky is not None:
            unstable.append((shaky[0], shaky[1], ho, shaky[2], sig, rivals))
        if best is None:
            break
        f, v, h2 = best
        values = {**values, **f.values}
        tr_new = _State(setup, train, values, options.jobs)
        accepted.append((f, v, ho, h2, sig, rivals))
        left = [c for c in left if c is not f.candidate]
        tr, ho = tr_new, h2
    findings = _findings(accepted + unstable, held, setup, options.seed)
    if accepted and not earlier:
        notes.append(UNCALIBRATED_NOTE)
    unexplained = _unexplained(tr, ho, held, setup, options.seed)
    every = findings + unexplained
    written = setup
    if keeps_input_sheet(earlier, calibrated, accepted):
        written = Setup(options.machine_path, setup.terms, options.read)
        notes.append(KEPT_NOTE)
    sheet_out = _write_sheet(written, values, accepted, outdir, len(train))
    return DiscoveryResult(
        [f for f in every if not f.uncertain], [f for f in every if f.uncertain], first_cells,
        rounds, [r.weld_id for r in fit_refs], [r.weld_id for r in held_refs], sheet_out,
        calibrated, notes, runs,
    )  # fmt: skip


#: What an unexplained mismatch of a kind also is, besides missing physics.
NOT_PHYSICS_HINTS = {
    "offset": "a constant offset is also what a transducer's zero error gives: check that "
    "channel's calibration",
    "fundamental-amplitude": "an amplitude error in phase with the model is also what a "
    "transducer's gain error gives: check that channel's calibration",
}


def _unexplained_text(c: Cell) -> str:
    """The plain words of an unexplained located mismatch ``c``."""
    article = "an" if c.kind[0] in "aeiou" else "a"
    text = (
        f"the model's {c.signal} misses {article} {c.kind} error in {c.phase} "
        f"({100 * c.nrmse:.0f} % of the signal's std) that no candidate physics explains"
    )
    hint = NOT_PHYSICS_HINTS.get(c.kind)
    return f"{text}; {hint}" if hint else text


def _enough(n: int) -> None:
    """Refuse fewer than :data:`MIN_WELDS` welds (``n``)."""
    if n < MIN_WELDS:
        raise LfwError(
            f"discovery needs at least {MIN_WELDS} welds (two to train on, one held out); got {n}"
        )


def split_welds(
    files: Sequence[str], options: DiscoverOptions, notes: list[str] | None = None
) -> tuple[list[WeldRef], list[WeldRef]]:
    """(training welds, held-out welds) of ``files`` as discovery splits them
    (:func:`lfwbatch.calibrate.split.split`, ``options.held_out`` or a quarter held out);
    a broken sheet or any unusable weld is an error naming each. Copies and clashing weld
    ids are found as in every batch (:mod:`lfwbatch.io.duplicates`): a byte-identical copy
    is left out (said in ``notes``), a weld id another file has with other content is an
    unusable weld; so are welds of more than one machine (:func:`one_machine`)."""
    from lfwbatch.calibrate.split import WeldRef, default_held_out, one_machine, split
    from lfwbatch.io.duplicates import find_duplicates
    from lfwbatch.io.problems import Problems

    base_setup = Setup(options.machine_path, (), options.read)
    engine.model_for(base_setup)  # a broken sheet: one error before any weld
    dups = find_duplicates(files, options.read)
    problems, refs, machines = [], [], {}
    for p in files:
        problem = dups.problem(p)
        if problem is not None and problem.is_error:
            problems.append(f"{p}: {Problems(p, [problem]).error()}")
            continue
        if problem is not None:
            if notes is not None:
                notes.append(f"duplicate: {p}: {problem.message}")
            continue
        try:
            w = engine.weld(p, base_setup).weld
        except LfwError as exc:
            problems.append(f"{p}: {exc}")
            continue
        refs.append(WeldRef(p, w.weld_id, w.component, str(w.metadata.get("started_at", ""))))
        machines[p] = w.machine_id
    if problems:
        raise LfwError(
            f"{len(problems)} weld(s) cannot be used; fix or leave them out:\n  "
            + "\n  ".join(problems)
        )
    one_machine(machines, "discover")
    _enough(len(refs))
    k = options.held_out if options.held_out is not None else default_held_out(len(refs))
    return split(refs, k)


def _calibrate(
    train: list[str],
    outdir: Path,
    options: DiscoverOptions,
    say,
    notes: list[str],
    earlier: tuple[str, ...] = (),
) -> tuple[str | None, bool, tuple[str, ...], int]:
    """Calibrate the sheet on the training welds; (sheet to use, whether calibrated, the
    calibrated model parameters a candidate's fit refits beside it: the identifiable ones
    of this calibration and ``earlier``, the values an earlier ``lfwbatch calibrate``
    wrote into the input sheet (:func:`sheet_calibrated`), components' recipe numbers left
    out as they are no model parameters; the calibration's model runs)."""
    if not options.calibrate_params or len(train) < 3:
        return options.machine_path, False, (), 0
    from lfwbatch.batch.simulate import SimulateOptions
    from lfwbatch.calibrate import CalibrateOptions, calibrate

    path = outdir / "calibrated.toml"
    say(f"calibrating {', '.join(options.calibrate_params)} on {len(train)} training welds")
    copts = CalibrateOptions(
        simulate=SimulateOptions(machine_path=options.machine_path, read=options.read),
        params=options.calibrate_params,
        jobs=options.jobs,
        transducers=False,  # discovery reads the recordings as they are (docs/discover.md)
        # and locates the mismatch above the low-pass itself: fitted there, the parameters
        # would take up what a concealed effect leaves in the accelerometer's high band
        full_band=False,
    )
    try:
        res = calibrate(train, path, copts, say=lambda line: say("  " + line))
    except LfwError as exc:
        notes.append(f"calibration skipped: {exc}")
        return options.machine_path, False, earlier, 0
    notes.extend(res.notes)
    notes.append(
        f"calibration fitted {len(res.welds_fit)} of the {len(train)} training welds and "
        f"scored {len(res.welds_held_out)} (its own held-out check, which decides whether "
        "its sheet is taken)"
    )
    notes.extend(
        f"calibration screened out training weld {weld_id} as not fault-free: {reason}; "
        "discovery still uses it (give it fault-free welds: leave it out if it is faulty)"
        for weld_id, reason in res.dropped
    )
    if not res.written:
        return options.machine_path, False, earlier, res.runs
    own = [p.name for p in res.parameters if p.fitted and not p.name.startswith("components.")]
    return str(path), True, tuple(dict.fromkeys([*own, *earlier])), res.runs


def sheet_calibrated(machine_path: str | None) -> tuple[str, ...]:
    """The model parameters whose entries in the sheet at ``machine_path`` an earlier
    ``lfwbatch calibrate`` wrote (``source = "calibrated from N welds ..."``), in sheet
    order; () for the packaged sheet. Fitted on welds that may carry the missing effect,
    they may have taken up part of it as any calibrated value (a seal friction raises
    the weld friction's peak), so a candidate's fit refits them beside it too."""
    if machine_path is None:
        return ()
    model = load_model(machine_path)
    found: list[str] = []

    def walk(table: dict[str, Any], path: tuple[str, ...]) -> None:
        for key, value in table.items():
            if not isinstance(value, dict) or key == "components":
                continue
            source = value.get("source")
            if isinstance(source, str) and source.startswith(CALIBRATED_FROM):
                found.append(".".join((*path, key)))
            else:
                walk(value, (*path, key))

    walk(model.machine.raw, ())
    return tuple(name for name in found if name in model.params)


def _bootstrap(n: int, seed: int) -> np.ndarray:
    """Weld counts of :data:`BOOTSTRAP` resamples with replacement of ``n`` welds."""
    rng = np.random.default_rng(seed)
    return np.array([np.bincount(rng.integers(0, n, n), minlength=n) for _ in range(BOOTSTRAP)])


def _contenders(scans: list[Scan], tried: list) -> list[Scan]:
    """The round's scans but those of the candidates its held-out welds refused: a refit on
    a resample would fit those and refuse them again, and choose among the rest (the
    candidates accepted and those not fitted)."""
    refused = {f.candidate.effect for f, v, _ in tried if not v.accepted}
    return [s for s in scans if s.candidate.effect not in refused]


def _chosen_share(scans: list[Scan], effect: str, counts: np.ndarray) -> float:
    """Share of resamples in which ``effect``'s scan removes the most and enough."""
    hits = 0
    for w in counts:
        red = [(s.reduction(w.astype(float))[0], s.candidate.effect) for s in scans]
        top = max(red)
        hits += top[1] == effect and top[0] >= MIN_SCAN
    return hits / len(counts)


def _take(tried: list, scans: list[Scan], counts: np.ndarray) -> tuple[Any, Any]:
    """(the accepted fit taken into the model, or None; the accepted fit left out as
    unstable, or None) of one round's ``tried`` (fit, verdict, held-out state) triples.

    The model takes the accepted fit with the lowest training objective among those the
    resamples ``counts`` choose (:func:`_chosen_share` at least :data:`STABLE`). An accepted
    fit they do not choose is reported as uncertain and the model goes on without it: on
    a plant whose sheet values are off beyond what the calibration step fits (the moved
    plant: cage mass and weld friction 28 % off) a term that stands in for them passes
    the held-out tests, while the resamples pick another candidate every time."""
    ok = [t for t in tried if t[1].accepted]
    sure = [t for t in ok if _chosen_share(scans, t[0].candidate.effect, counts) >= STABLE]
    best = min(sure, key=lambda t: t[0].sse_after) if sure else None
    shaky = min(ok, key=lambda t: t[0].sse_after) if ok and best is None else None
    return best, shaky


def _findings(accepted, held: list[str], setup: Setup, seed: int) -> list[Finding]:
    """A finding per accepted effect: the located cell it explains most, its parameters,
    held-out NRMSE before and after it, and how often resamples choose it."""
    out = []
    held_welds = _welds(held, setup)
    for f, v, before, after, sig, scans in accepted:
        counts = _bootstrap(len(scans[0].base), seed)
        keys = [(c.signal, c.phase, c.kind) for c in sig]
        gains = {
            k: sum(w.energy.get(k, 0.0) for w in before.cells)
            - sum(w.energy.get(k, 0.0) for w in after.cells)
            for k in keys
        }
        top = max(keys, key=gains.__getitem__)
        cell = next(c for c in sig if (c.signal, c.phase, c.kind) == top)
        c: Candidate = f.candidate
        params = {
            p.name: {"value": x, "ci95": list(ci), "unit": p.unit}
            for p, x, ci in zip(c.params, f.x, f.ci95, strict=True)
        }
        out.append(
            Finding(
                cell.signal,
                cell.phase,
                cell.kind,
                stroke_location(before.cells, cell.signal),
                cell.share,
                v.explained,
                c.effect_for(f.x[0]),
                c.explanation,
                params,
                _nrmse(held, before.runs, setup),
                _nrmse(held, after.runs, setup),
                _chosen_share(scans, c.effect, counts),
                pooled_nrmse(held_welds, before.cells),
                pooled_nrmse(held_welds, after.cells),
                f.values,
                v.reason,
                (engine.weld(held[0], setup), before.runs[0], after.runs[0]),
            )
        )
    return out


def _unexplained(tr: _State, ho: _State, held: list[str], setup: Setup, seed: int) -> list[Finding]:
    """A finding per significant cell left (the largest few), its stability the share of
    resamples in which it stays significant."""
    cells = [c for c in located(tr.cells) if c.significant][:MAX_UNEXPLAINED]
    if not cells:
        return []
    counts = _bootstrap(len(tr.cells), seed)
    nr = _nrmse(held, ho.runs, setup)
    by_spectrum = pooled_nrmse(_welds(held, setup), ho.cells)
    out = []
    for c in cells:
        key = (c.signal, c.phase, c.kind)
        hits = 0
        for w in counts:
            sample = [cw for cw, k in zip(tr.cells, w, strict=True) for _ in range(k)]
            hits += any(
                (x.signal, x.phase, x.kind) == key and x.significant for x in located(sample)
            )
        out.append(
            Finding(
                c.signal,
                c.phase,
                c.kind,
                stroke_location(tr.cells, c.signal),
                c.share,
                0.0,
                "unexplained",
                _unexplained_text(c),
                {},
                nr,
                nr,
                hits / len(counts),
                by_spectrum,
                by_spectrum,
                example=(engine.weld(held[0], setup), ho.runs[0], ho.runs[0]),
            )
        )
    return out


def keeps_input_sheet(earlier: tuple[str, ...], calibrated: bool, accepted: list) -> bool:
    """Whether ``machine.toml`` is the input sheet as given: it was one ``lfwbatch
    calibrate`` wrote (``earlier``), discovery calibrated again for its analysis and found
    nothing to add. With an accepted term the refitted values go with it (below)."""
    return bool(earlier) and calibrated and not accepted


def _write_sheet(setup: Setup, values, accepted, outdir: Path, n_train: int) -> Path:
    """``outdir/machine.toml``: the (calibrated) sheet with the accepted terms' values, each
    fitted entry with its ``ci95`` in the entry's own unit; the calibrated values refitted
    beside a term take their new value without calibration's now stale interval."""
    import dataclasses

    model = load_model(setup.sheet)
    if values:
        model = model.with_params(values, note=f"discovered from {n_train} welds")
        raw = model.machine.raw
        for f, *_ in accepted:
            for name in f.recalibrated:  # refitted beside the term: calibration's interval is stale
                entry = _entry(raw, name)
                if entry is not None:
                    entry.pop("ci95", None)
            for p, ci in zip(f.candidate.params, f.ci95, strict=True):
                for name in (p.name, *p.tied):
                    entry = _entry(raw, name)
                    if entry is not None:
                        _annotate(entry, ci)
        model = dataclasses.replace(model, machine=dataclasses.replace(model.machine, raw=raw))
    return model.to_sheet(outdir / "machine.toml")


def _annotate(entry: dict, ci: tuple[float, float]) -> None:
    """Give a fitted sheet entry its ``ci95`` [SI ``ci``] in the entry's own unit."""
    scale = entry["value"] / entry["value_si"] if entry.get("value_si") else 1.0
    entry["ci95"] = [float(f"{ci[0] * scale:.6g}"), float(f"{ci[1] * scale:.6g}")]


def _entry(raw: dict, name: str) -> dict | None:
    """The parsed sheet's entry ``name`` (``section.key``, ``terms.ID.key``), or None."""
    table: Any = raw
    for part in name.split("."):
        if not isinstance(table, dict) or part not in table:
            return None
        table = table[part]
    return table if isinstance(table, dict) and "value" in table else None
