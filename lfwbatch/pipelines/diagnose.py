"""Diagnosis of welds against a limits database (thesis 6.2-6.3): residual trips,
persistence, spikes, isolation to a named fault and an action.

Each weld: read through the usability gate, resampled onto the rate the limits were learnt
at when it was recorded at another (``notes`` says so), simulate (in memory), residuals
against the component's limits, :func:`lfwbatch.limits.diagnose_residuals`. A weld that
cannot be read, simulated or matched to limits is a ``failed`` record with its error, never
dropped; a byte-identical copy of another file of the batch is a ``duplicate`` record.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from lfwbatch.errors import LfwError
from lfwbatch.io.phases import detect_phases
from lfwbatch.io.repair import onto_rate, same_rate
from lfwbatch.limits import LimitsDatabase, diagnose_residuals, open_limits
from lfwbatch.pipelines.batch import run_batch
from lfwbatch.pipelines.limits import model_hash
from lfwbatch.pipelines.residuals import model_view, residuals, resolution_floors
from lfwbatch.pipelines.simulate import (
    SimulateOptions,
    forging_start,
    machine_for,
    read_for,
)
from lfwbatch.sim.run import simulate_weld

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


def diagnose_file(path: str, options: DiagnoseOptions) -> dict[str, Any]:
    """Diagnose one weld; returns ``{"record": --json object, "view": WeldView | None}``."""
    record: dict[str, Any] = {"weld_id": None, "component": None, "source": str(path)}
    view = None
    notes: list[str] = []
    try:
        weld = read_for(path, options.sim)
        record.update(weld_id=weld.weld_id, component=weld.component)
        machine = machine_for(options.sim.machine_path)
        limits = open_database(options.limits).component_limits(
            weld.component, sheet_sha256=machine.sha256, model_sha256=model_hash(options.sim)
        )
        if not same_rate(weld.sample_rate_hz, limits.sample_rate_hz):
            recorded = weld.sample_rate_hz
            weld = onto_rate(weld, limits.sample_rate_hz, f"the limits of {weld.component!r}")
            notes.append(
                f"recorded at {recorded:g} Hz, the limits were learnt at "
                f"{limits.sample_rate_hz:g} Hz: resampled onto {limits.sample_rate_hz:g} Hz"
            )
        notes.extend(p for p in weld.processing if p.startswith("metadata:"))
        result = simulate_weld(
            weld,
            machine,
            forging_start_s=forging_start(weld),
            measured_supply=options.sim.measured_supply,
            substeps=options.sim.substeps,
        )
        if not result.ok:
            raise LfwError(f"simulation failed: {result.reason}")
        phases = detect_phases(weld).boundaries
        res = residuals(weld, result.channels, machine)
        diagnosis = diagnose_residuals(
            res, weld.time_s, phases, limits, floors=resolution_floors(machine)
        )
        record.update(diagnosis.to_record())
        record["error"] = None
        record["notes"] = notes
        if options.keep_arrays:
            view = _view(
                weld.weld_id, weld.component, str(path), weld.time_s,
                {s: weld[s] for s in res}, model_view(result.channels, machine, len(weld.time_s)),
                diagnosis, phases,
            )  # fmt: skip
    except LfwError as exc:
        return not_diagnosed(str(path), "failed", str(exc), options, record, notes)
    return {"record": record, "view": view}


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
    machine_for(options.sim.machine_path)  # a broken sheet or a missing database is one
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
