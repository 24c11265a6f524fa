"""Building residual-limit databases from an archive (thesis Appendix 6).

Each weld is simulated (results are kept in the database folder's ``model-cache`` so a
later extension or nightly run reuses them), its residuals reduced to a compact summary in
the worker, and the summaries of each component handed to
:func:`lfwbatch.limits.build_limits`, which screens out welds that stand out and raises the
stored envelope with the rest.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable, Collection, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import polars as pl

from lfwbatch.batch.loop import run_batch
from lfwbatch.batch.residuals import residuals
from lfwbatch.batch.simulate import (
    SUMMARY_SCHEMA,
    SimulateOptions,
    machine_for,
    model_for,
    new_row,
    read_for,
    simulate_loaded,
    weld_row,
)
from lfwbatch.errors import LimitsError
from lfwbatch.io.fingerprint import content_hash
from lfwbatch.io.lock import folder_lock
from lfwbatch.io.phases import detect_phases
from lfwbatch.io.repair import onto_rate, recorded_rate, same_rate
from lfwbatch.limits import (
    BuildReport,
    LimitSettings,
    WeldResiduals,
    WeldSummary,
    build_limits,
    open_limits,
    summarise,
)

CACHE_DIR = "model-cache"


def model_hash(options: SimulateOptions) -> str:
    """The model identity a database is tied to (equations, terms, every parameter value
    and the run options: :attr:`lfwbatch.sim.value.Model.key`)."""
    return model_for(options).key


def summarise_file(
    path: str,
    cache_dir: str,
    options: SimulateOptions,
    settings_for: dict[str, LimitSettings],
    default: LimitSettings,
    rates: dict[str, float],
) -> dict[str, Any]:
    """Simulate one weld and reduce its residuals to a :class:`WeldSummary` (in a worker),
    with the envelope settings of its component (``settings_for``, else ``default``), on
    the component's sample rate when ``rates`` has one (resampled with a note); ``rate`` is
    the rate the summary was made at [Hz]."""
    summary: WeldSummary | None = None
    rate = None
    with weld_row(path) as row:
        weld = read_for(path, options)
        if weld.component in rates:
            weld = onto_rate(weld, rates[weld.component], f"the limits of {weld.component!r}")
        rate = weld.sample_rate_hz
        model = simulate_loaded(weld, cache_dir, options, row)
        if model is not None:
            machine = machine_for(options.machine_path)
            w = WeldResiduals(
                weld.weld_id,
                weld.component,
                content_hash(weld),
                weld.time_s,
                residuals(weld, model, machine),
                detect_phases(weld).boundaries,
                weld.machine_id,
                float(weld.metadata.get("frequency_hz", "nan")),
                recorded_rate(weld),
            )
            summary = summarise(w, settings_for.get(weld.component, default))
    return {"row": row, "summary": summary, "rate": rate}


def skipped_file(path: str, status: str, reason: str) -> dict[str, Any]:
    """The item of a file the batch does not process (a copy, a clashing weld id)."""
    return {"row": new_row(path, status, reason), "summary": None, "rate": None}


def learning_rate(rates: list[float]) -> float:
    """The rate [Hz] a new component's limits are learnt at: the most common rate of its
    welds (the lowest of equally common ones)."""
    counts: dict[float, int] = {}
    for r in rates:
        counts[r] = counts.get(r, 0) + 1
    return min(counts, key=lambda r: (-counts[r], r))


@dataclass(frozen=True)
class BuildResult:
    """Per component what the build did, and the per-weld simulation rows."""

    reports: list[BuildReport]
    simulation: pl.DataFrame
    #: Components that could not be built, with the reason (too few welds, for one): the
    #: others are built all the same.
    failed: dict[str, str] = field(default_factory=dict)

    #: ``--exclude``/``--include`` weld ids that match no input weld and no weld of the
    #: database.
    unmatched: list[str] = field(default_factory=list)


def stored_settings(db_path: Path) -> dict[str, LimitSettings]:
    """Settings each component of an existing database was built with."""
    if not (db_path / "manifest.json").exists():
        return {}
    db = open_limits(db_path)
    return {
        c: LimitSettings.from_dict(db.entry(c)["settings"], str(db_path)) for c in db.components
    }


def stored_rates(db_path: Path) -> dict[str, float]:
    """Sample rate [Hz] each component of an existing database was learnt at."""
    if not (db_path / "manifest.json").exists():
        return {}
    db = open_limits(db_path)
    return {c: db.sample_rate_hz(c) for c in db.components}


def build_from_archive(
    paths: Iterable[str | Path],
    db_path: str | Path,
    options: SimulateOptions,
    *,
    settings: LimitSettings | None = None,
    component: str | None = None,
    exclude: Collection[str] = (),
    include: Collection[str] = (),
    rebuild: bool = False,
    jobs: int = 1,
    backend: str = "loky",
    scheduler: str | None = None,
    on_row: Callable[[dict[str, Any]], None] | None = None,
    lock_wait_s: float = 0.0,
) -> BuildResult:
    """Build, extend (default) or ``rebuild`` the limits of every component in the files
    (or only ``component``). ``settings`` (None: those stored for the component, else the
    defaults) must keep a stored component's envelope settings unless rebuilding.

    The database is locked for the whole run (:func:`lfwbatch.io.lock.folder_lock`; a
    second writer waits ``lock_wait_s`` [s], then gets :class:`~lfwbatch.io.lock.LockHeld`).
    A component's limits are learnt at one sample rate, recorded in the database: the
    stored one, or for a new component its welds' most common rate; welds at another rate
    are resampled onto it (``processing`` says so) or, when slower, refused
    (:func:`lfwbatch.io.repair.onto_rate`)."""
    db = Path(db_path)
    model_for(options)  # a broken sheet is one error, not one per weld
    with folder_lock(db, lock_wait_s, what=f"limits database {db}"):
        return _build(
            list(paths), db, options, settings, component, exclude, include, rebuild, jobs,
            backend, scheduler, on_row,
        )  # fmt: skip


def _build(
    files: list[str | Path], db: Path, options: SimulateOptions,
    settings: LimitSettings | None, component: str | None, exclude: Collection[str],
    include: Collection[str], rebuild: bool, jobs: int, backend: str, scheduler: str | None,
    on_row: Callable[[dict[str, Any]], None] | None,
) -> BuildResult:  # fmt: skip
    stored = {} if settings is not None else stored_settings(db)
    rates = {} if rebuild else stored_rates(db)
    default = settings or LimitSettings()
    cache = str(db / CACHE_DIR)

    def batch(
        paths: list[str], known: dict[str, float], progress: bool = False
    ) -> list[dict[str, Any]]:
        return list(
            run_batch(
                paths,
                summarise_file,
                (cache, options, stored, default, known),
                skipped_file,
                read=options.read,
                jobs=jobs,
                backend=backend,
                scheduler=scheduler,
                out_root=db,
                on_item=(lambda item: on_row(item["row"])) if progress and on_row else None,
            )  # fmt: skip
        )

    items = batch([str(p) for p in files], rates, progress=True)
    # a new component is learnt at its welds' most common rate; the others are redone on it
    new_rates: dict[str, list[float]] = defaultdict(list)
    for item in items:
        if item["summary"] is not None and item["summary"].component not in rates:
            new_rates[item["summary"].component].append(item["rate"])
    learnt = {**rates, **{c: learning_rate(r) for c, r in new_rates.items()}}
    redo = [
        item["row"]["source"] for item in items
        if item["summary"] is not None
        and not same_rate(item["rate"], learnt[item["summary"].component])
    ]  # fmt: skip
    if redo:
        again = {i["row"]["source"]: i for i in batch(redo, learnt)}
        items = [again.get(i["row"]["source"], i) for i in items]
    by_component: dict[str, list[WeldSummary]] = defaultdict(list)
    rows = []
    for item in items:
        row, summary = item["row"], item["summary"]
        if summary is not None and component and summary.component != component:
            row.update(status="skipped", reason=f"component {summary.component!r} not selected")
            summary = None
        rows.append(row)
        if summary is not None:
            by_component[summary.component].append(summary)
    if not by_component:
        raise LimitsError(
            "no weld could be used to build limits"
            + (f" for component {component!r}" if component else "")
            + ": "
            + "; ".join(f"{r['source']}: {r['reason']}" for r in rows if r["reason"])[:2000]
        )
    reports, failed = [], {}
    key = model_hash(options)
    machine = machine_for(options.machine_path)
    for name in sorted(by_component):
        summaries = sorted(by_component[name], key=lambda s: s.weld_id)
        try:
            reports.append(
                build_limits(
                    db,
                    summaries,
                    component=name,
                    sheet_sha256=machine.sha256,
                    model_sha256=key,
                    sample_rate_hz=learnt[name],
                    settings=settings,
                    exclude=exclude,
                    include=include,
                    replace=rebuild,
                )
            )
        except LimitsError as exc:  # this component alone: the others are built
            failed[name] = str(exc)
    conflicts = {(r.component, w): why for r in reports for w, why in r.conflicts}
    for row in rows:  # a weld id clashing with the database's: bad input for that weld alone
        why = conflicts.get((row["component"], row["weld_id"]))
        if why is not None and row["status"] in ("ok", "cached"):
            row.update(status="unreadable", reason=why)
    given = set(exclude) | set(include)
    known = {r["weld_id"] for r in rows if r.get("weld_id")}
    unmatched = set.intersection(given - known, *(set(r.unmatched) for r in reports))
    frame = pl.DataFrame(rows, schema=SUMMARY_SCHEMA).sort("source")
    return BuildResult(reports, frame, failed, sorted(unmatched))
