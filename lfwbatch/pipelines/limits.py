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
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import polars as pl

from lfwbatch.errors import LimitsError
from lfwbatch.io.fingerprint import content_hash
from lfwbatch.io.phases import detect_phases
from lfwbatch.limits import (
    BuildReport,
    LimitSettings,
    WeldResiduals,
    WeldSummary,
    build_limits,
    open_limits,
    summarise,
)
from lfwbatch.pipelines.residuals import residuals
from lfwbatch.pipelines.simulate import (
    SUMMARY_SCHEMA,
    SimulateOptions,
    machine_for,
    model_for,
    read_for,
    run_tasks,
    simulate_loaded,
    weld_row,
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
) -> dict[str, Any]:
    """Simulate one weld and reduce its residuals to a :class:`WeldSummary` (in a worker),
    with the envelope settings of its component (``settings_for``, else ``default``)."""
    summary: WeldSummary | None = None
    with weld_row(path) as row:
        weld = read_for(path, options)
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
            )
            summary = summarise(w, settings_for.get(weld.component, default))
    return {"row": row, "summary": summary}


@dataclass(frozen=True)
class BuildResult:
    """Per component what the build did, and the per-weld simulation rows."""

    reports: list[BuildReport]
    simulation: pl.DataFrame


def stored_settings(db_path: Path) -> dict[str, LimitSettings]:
    """Settings each component of an existing database was built with."""
    if not (db_path / "manifest.json").exists():
        return {}
    db = open_limits(db_path)
    return {
        c: LimitSettings.from_dict(db.entry(c)["settings"], str(db_path)) for c in db.components
    }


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
) -> BuildResult:
    """Build, extend (default) or ``rebuild`` the limits of every component in the files
    (or only ``component``). ``settings`` (None: those stored for the component, else the
    defaults) must keep a stored component's envelope settings unless rebuilding."""
    db = Path(db_path)
    model_for(options)  # a broken sheet is one error, not one per weld
    stored = {} if settings is not None else stored_settings(db)
    default = settings or LimitSettings()
    files = [str(p) for p in paths]
    by_component: dict[str, list[WeldSummary]] = defaultdict(list)
    rows = []
    cache = str(db / CACHE_DIR)
    args = (cache, options, stored, default)
    for item in run_tasks(files, summarise_file, args, jobs, backend, scheduler):
        row, summary = item["row"], item["summary"]
        if summary is not None and component and summary.component != component:
            row.update(status="skipped", reason=f"component {summary.component!r} not selected")
            summary = None
        rows.append(row)
        if summary is not None:
            by_component[summary.component].append(summary)
        if on_row is not None:
            on_row(row)
    simulation = pl.DataFrame(rows, schema=SUMMARY_SCHEMA).sort("source")
    if not by_component:
        raise LimitsError(
            "no weld could be used to build limits"
            + (f" for component {component!r}" if component else "")
            + ": "
            + "; ".join(f"{r['source']}: {r['reason']}" for r in rows if r["reason"])[:2000]
        )
    reports = []
    key = model_hash(options)
    machine = machine_for(options.machine_path)
    for name in sorted(by_component):
        summaries = sorted(by_component[name], key=lambda s: s.weld_id)
        reports.append(
            build_limits(
                db,
                summaries,
                component=name,
                sheet_sha256=machine.sha256,
                model_sha256=key,
                settings=settings,
                exclude=exclude,
                include=include,
                replace=rebuild,
            )
        )
    return BuildResult(reports, simulation)
