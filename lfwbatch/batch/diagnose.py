"""Diagnosis of welds against a limits database (thesis 6.2-6.3): residual trips,
persistence, spikes, isolation to a named fault and an action.

Each weld: read through the usability gate, resampled onto the rate the limits were learnt
at when it was recorded at another (``notes`` says so), simulate (in memory), residuals
against the component's limits, :func:`lfwbatch.limits.diagnose_residuals`. A weld that
cannot be read, simulated or matched to limits (of its component and machine) is a ``failed`` record with its error, never
dropped; a byte-identical copy of another file of the batch is a ``duplicate`` record.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from lfwbatch.api import Diagnosis, diagnose, residuals
from lfwbatch.batch.loop import run_batch
from lfwbatch.batch.options import SimulateOptions, machine_for
from lfwbatch.batch.residuals import model_view
from lfwbatch.batch.simulate import model_for
from lfwbatch.errors import LfwError
from lfwbatch.io.gate import inspect_weld
from lfwbatch.io.phases import detect_phases
from lfwbatch.limits import LimitsDatabase, open_limits

#: --json fields, in order, of a weld that could not be diagnosed.
FAILED_FIELDS = {
    "status": "failed", "fault_detected": False, "fault_case": None, "diagnosis": "",
    "action": "", "tripped": [], "first_trip_s": {}, "spike": False, "candidates": [],
    "leading": [], "signals": {},
}  # fmt: skip


@cache
def database(path: str, stamp: float) -> LimitsDatabase:
    """The limits database, opened once per process (``stamp``: manifest mtime)."""
    return open_limits(path)


def open_database(path: str | Path) -> LimitsDatabase:
    manifest = Path(path) / "manifest.json"
    return database(str(path), manifest.stat().st_mtime if manifest.exists() else 0.0)


@dataclass(frozen=True)
class DiagnoseOptions:
    """A diagnosis run's inputs besides the files (picklable)."""

    limits: str
    sim: SimulateOptions
    keep_arrays: bool = False  # for the HTML report
    any_machine: bool = False  # diagnose welds of machines the limits were not learnt from


def diagnose_file(path: str, options: DiagnoseOptions) -> dict[str, Any]:
    """Diagnose one weld; returns ``{"record": --json object, "view": WeldView | None}``."""
    record: dict[str, Any] = {"weld_id": None, "component": None, "source": str(path)}
    view = None
    notes: list[str] = []
    try:
        loaded = inspect_weld(path, options.sim.read, machine_for(options.sim.machine_path))
        for key in ("weld_id", "component"):  # read before a refusal, they name it too
            value = loaded.metadata.get(key)
            record[key] = None if value is None else str(value)
        if loaded.weld is None:
            raise loaded.problems.error()
        weld = loaded.weld
        record.update(weld_id=weld.weld_id, component=weld.component)
        found = diagnose(
            weld, model_for(options.sim), open_database(options.limits),
            any_machine=options.any_machine,
        )  # fmt: skip
        weld = found.weld
        record.update(found.to_record(), source=str(path))
        if options.keep_arrays:
            view = weld_view(found, str(path))
    except LfwError as exc:
        return not_diagnosed(str(path), "failed", str(exc), options, record, notes)
    return {"record": record, "view": view}


def weld_view(found: Diagnosis, path: str) -> Any:
    """The fault report's view of a diagnosed weld: recording, model and detections."""
    weld, result = found.weld, found.result
    res = residuals(weld, result)
    return _view(
        weld.weld_id, weld.component, path, weld.time_s, {s: weld[s] for s in res},
        model_view(result.channels, result.model.machine, len(weld.time_s)), found.detail,
        detect_phases(weld).boundaries,
    )  # fmt: skip


def not_diagnosed(
    path: str,
    status: str,
    reason: str,
    options: DiagnoseOptions,
    record: dict[str, Any] | None = None,
    notes: list[str] | None = None,
) -> dict[str, Any]:
    """The item of a weld that was not diagnosed: ``failed`` (the error says why) or
    ``duplicate`` (a copy of another file of the batch; ``error`` names it)."""
    record = record or {"weld_id": None, "component": None, "source": path}
    record.update(FAILED_FIELDS, status=status, error=reason, notes=notes or [])
    view = None
    if options.keep_arrays:
        view = _view(
            str(record["weld_id"] or path), str(record["component"] or ""), path,
            np.zeros(0), {}, {}, None, {}, error=reason,
        )  # fmt: skip
    return {"record": record, "view": view}


def _view(*args: Any, **kwargs: Any) -> Any:
    """A report view of a weld (imports the plotting code only when a report is wanted)."""
    from lfwbatch.report.diagnosis import WeldView

    return WeldView(*args, **kwargs)


def diagnose_batch(
    paths: Iterable[str | Path],
    options: DiagnoseOptions,
    jobs: int = 1,
    backend: str = "loky",
    scheduler: str | None = None,
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Diagnose every file; results in file order (independent of ``jobs``)."""
    files = [str(p) for p in paths]
    model_for(options.sim)  # a broken sheet or a missing database is one
    open_database(options.limits)  # error for the batch, not one per weld

    def skipped(path: str, status: str, reason: str) -> dict[str, Any]:
        return not_diagnosed(path, "failed" if status == "unreadable" else status, reason, options)

    out = list(
        run_batch(
            files,
            diagnose_file,
            (options,),
            skipped,
            read=options.sim.read,
            jobs=jobs,
            backend=backend,
            scheduler=scheduler,
            on_item=None if on_row is None else lambda item: on_row(item["record"]),
        )  # fmt: skip
    )
    order = {f: i for i, f in enumerate(files)}
    return sorted(out, key=lambda item: order[item["record"]["source"]])
