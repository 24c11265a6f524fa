"""One weld of the nightly run: gate, simulate, validate, diagnose, and its result files.

A task is a pure function of the file, the machine sheet, the limits database and the
options, and writes only files named after the weld (``results/TABLE/component=C/
date=D/WELD.parquet``), each atomically; so a task killed half-way and run again writes
the same bytes, and a weld is never counted twice. The ledger entry is written after the
results (by the caller), so a weld without an entry is simply done again.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import polars as pl

from lfwbatch.errors import LfwError
from lfwbatch.io.gate import inspect_weld
from lfwbatch.io.phases import detect_phases
from lfwbatch.io.store import weld_file, write_parquet
from lfwbatch.io.weld import Weld
from lfwbatch.metrics.validation import validation_frame
from lfwbatch.nightly.ledger import FAILED, PROCESSED, QUARANTINED
from lfwbatch.pipelines.diagnose import open_database
from lfwbatch.pipelines.limits import model_hash
from lfwbatch.pipelines.residuals import residuals, resolution_floors
from lfwbatch.pipelines.simulate import SimulateOptions, machine_for, simulate_loaded
from lfwbatch.pipelines.validate import weld_rows

RESULTS_DIR = "results"
MODEL_CACHE_DIR = "simulation"
VALIDATION_TABLE = "validation"
DIAGNOSIS_TABLE = "diagnosis"
REPORTS_DIR = "reports"


@dataclass(frozen=True)
class NightlyOptions:
    """What every task needs besides its file (picklable; paths, not loaded objects, so a
    cluster worker loads the sheet and the limits once, from shared storage)."""

    state_dir: str
    sim: SimulateOptions
    limits: str | None = None
    fault_reports: bool = True


def _gate(path: str, options: NightlyOptions) -> tuple[Weld | None, str]:
    """The weld, or None and the reason ``check`` gives for refusing it (the same gate)."""
    found = inspect_weld(path, options.sim.read, machine_for(options.sim.machine_path))
    if found.weld is not None:
        return found.weld, ""
    return None, "; ".join(
        f"{p.kind}: {p.location() + ': ' if p.location() else ''}{p.message}"
        for p in found.problems.items
        if p.is_error
    )


def _diagnose(weld: Weld, model: dict, options: NightlyOptions) -> dict[str, Any]:
    """The ``diagnose --json`` record of a weld already simulated."""
    from lfwbatch.limits import diagnose_residuals

    machine = machine_for(options.sim.machine_path)
    limits = open_database(options.limits).component_limits(
        weld.component, sheet_sha256=machine.sha256, model_sha256=model_hash(options.sim)
    )
    res = residuals(weld, model, machine)
    phases = detect_phases(weld).boundaries
    diagnosis = diagnose_residuals(
        res, weld.time_s, phases, limits, floors=resolution_floors(machine)
    )
    return diagnosis.to_record(weld.weld_id)


def result_path(state_dir: str | Path, table: str, weld: Weld, sha256: str) -> Path:
    """``results/TABLE/component=C/date=D/WELD-SHA.parquet``: named by the weld's id and its
    file's content, so a rerun overwrites its own file and two files that claim one weld id
    never overwrite each other's results."""
    return weld_file(Path(state_dir) / RESULTS_DIR / table, weld, f"-{sha256[:12]}.parquet")


def process_weld(path: str, sha256: str, options: NightlyOptions) -> dict[str, Any]:
    """Run one weld through the chain; returns its ledger fields (never raises LfwError)."""
    t0 = time.perf_counter()
    out: dict[str, Any] = {"path": path, "state": FAILED, "reason": "", "fault": False}
    try:
        weld, reason = _gate(path, options)
        if weld is None:
            out.update(state=QUARANTINED, reason=reason)
            return out
        md = weld.metadata
        out.update(
            weld_id=weld.weld_id, component=weld.component,
            machine_id=md.get("machine_id"), started_at=str(md.get("started_at") or ""),
        )  # fmt: skip
        row: dict[str, Any] = {}
        model = simulate_loaded(weld, Path(options.state_dir) / MODEL_CACHE_DIR, options.sim, row)
        if model is None:
            out["reason"] = row["reason"]
            return out
        rows = weld_rows(weld, model)
        table = validation_frame(rows).with_columns(
            pl.lit(out["machine_id"], pl.String).alias("machine_id"),
            pl.lit(out["started_at"], pl.String).alias("started_at"),
        )
        write_parquet(table, result_path(options.state_dir, VALIDATION_TABLE, weld, sha256))
        if options.limits:
            record = _diagnose(weld, model, options)
            out["fault"] = bool(record["fault_detected"])
            write_parquet(
                _diagnosis_frame(record, out), result_path(options, DIAGNOSIS_TABLE, weld)
            )
        out.update(state=PROCESSED)
    except LfwError as exc:
        out.update(state=FAILED, reason=str(exc))
    finally:
        out["wall_s"] = time.perf_counter() - t0
    return out


def _diagnosis_frame(record: dict[str, Any], info: dict[str, Any]) -> pl.DataFrame:
    """One diagnosis row: the --json record's scalars, lists and maps as JSON text."""
    row = {
        "weld_id": record["weld_id"], "component": record["component"],
        "machine_id": info.get("machine_id"), "started_at": info.get("started_at"),
        "source": info["path"], "status": record["status"],
        "fault_detected": record["fault_detected"], "fault_case": record["fault_case"],
        "diagnosis": record["diagnosis"], "action": record["action"],
        "spike": record["spike"], "tripped": json.dumps(record["tripped"]),
        "first_trip_s": json.dumps(record["first_trip_s"]),
    }  # fmt: skip
    return pl.DataFrame([row], schema=DIAGNOSIS_SCHEMA)


DIAGNOSIS_SCHEMA = {
    "weld_id": pl.String, "component": pl.String, "machine_id": pl.String,
    "started_at": pl.String, "source": pl.String, "status": pl.String,
    "fault_detected": pl.Boolean, "fault_case": pl.String, "diagnosis": pl.String,
    "action": pl.String, "spike": pl.Boolean, "tripped": pl.String, "first_trip_s": pl.String,
}  # fmt: skip


def process_item(item: tuple[str, str], options: NightlyOptions) -> dict[str, Any]:
    """:func:`process_weld` of a (path, sha256) work item."""
    return process_weld(item[0], item[1], options)


def remove_results(state_dir: str | Path, sha256: str) -> None:
    """Take a file's results out of every table (a weld id that another file owns)."""
    for part in (Path(state_dir) / RESULTS_DIR).glob(
        f"*/component=*/date=*/*-{sha256[:12]}.parquet"
    ):
        part.unlink(missing_ok=True)
