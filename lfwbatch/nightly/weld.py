"""One weld of the nightly run: gate, simulate, validate, diagnose, and its result files.

A task is a pure function of the file, the machine sheet, the limits database and the
options, and writes only files named after the weld (``results/TABLE/component=C/
date=D/WELD.parquet``), each atomically; so a task killed half-way and run again writes
the same bytes, and a weld is never counted twice. The ledger entry is written after the
results (by the caller), so a weld without an entry is simply done again.
"""

from __future__ import annotations

import json
import shutil
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import polars as pl

from lfwbatch.batch.options import SimulateOptions, machine_for
from lfwbatch.errors import LfwError, WriteError
from lfwbatch.io.store import weld_file, write_parquet
from lfwbatch.nightly.ledger import FAILED, NOT_DIAGNOSED, PROCESSED, QUARANTINED

if TYPE_CHECKING:
    from lfwbatch.io.weld import Weld

RESULTS_DIR = "results"
VALIDATION_TABLE = "validation"
DIAGNOSIS_TABLE = "diagnosis"
FLOW_TABLE = "flow"
REPORTS_DIR = "reports"


@dataclass(frozen=True)
class NightlyOptions:
    """What every task needs besides its file (picklable; paths, not loaded objects, so a
    cluster worker loads the sheet and the limits once, from shared storage)."""

    state_dir: str
    sim: SimulateOptions
    limits: str | None = None
    any_machine: bool = False  # diagnose welds of machines the limits were not learnt from


def _gate(path: str, options: NightlyOptions) -> tuple[Weld | None, str]:
    """The weld, or None and the reason ``check`` gives for refusing it (the same gate),
    with what to do."""
    from lfwbatch.io.gate import inspect_weld

    found = inspect_weld(path, options.sim.read, machine_for(options.sim.machine_path))
    if found.weld is not None:
        return found.weld, ""
    errors = [p for p in found.problems.items if p.is_error]
    reason = "; ".join(f"{p.kind}: {p.text(with_file=False)}" for p in errors)
    if any(p.kind in CUT_SHORT for p in errors):
        reason += " (a file still being copied when the run started is read again once it changes)"
    return None, reason


#: Problem kinds of a file that may only have been caught half-copied.
CUT_SHORT = ("corrupt_file", "truncated_file", "incomplete_weld")


def result_path(state_dir: str | Path, table: str, weld: Weld, sha256: str) -> Path:
    """``results/TABLE/component=C/date=D/WELD-SHA.parquet``: named by the weld's id and its
    file's content, so a rerun overwrites its own file and two files that claim one weld id
    never overwrite each other's results."""
    return weld_file(Path(state_dir) / RESULTS_DIR / table, weld, f"-{sha256[:12]}.parquet")


class _Stages:
    """CPU seconds [s] of this process per stage of a weld (``with stages("simulate"):``)."""

    def __init__(self) -> None:
        self.cpu_s: dict[str, float] = {}

    @contextmanager
    def __call__(self, name: str) -> Iterator[None]:
        t0 = time.process_time()
        try:
            yield
        finally:
            self.cpu_s[name] = self.cpu_s.get(name, 0.0) + time.process_time() - t0


def process_weld(path: str, sha256: str, options: NightlyOptions) -> dict[str, Any]:
    """Run one weld through the chain; returns its ledger fields (never raises LfwError),
    with ``wall_s`` [s] and ``cpu_s`` (CPU seconds per stage) for the log, and
    ``write_error`` when its results could not be written into the state folder."""
    from lfwbatch.api import diagnose, simulate, validate
    from lfwbatch.batch.diagnose import FAILED_FIELDS, open_database
    from lfwbatch.batch.simulate import model_for
    from lfwbatch.metrics.validation import validation_frame

    t0 = time.perf_counter()
    out: dict[str, Any] = {"path": path, "state": FAILED, "reason": "", "fault": False}
    stage = _Stages()
    try:
        with stage("read"):
            weld, reason = _gate(path, options)
        if weld is None:
            out.update(state=QUARANTINED, reason=reason)
            return out
        md = weld.metadata
        out.update(
            weld_id=weld.weld_id, component=weld.component,
            machine_id=md.get("machine_id"), started_at=str(md.get("started_at") or ""),
        )  # fmt: skip
        model = model_for(options.sim)
        with stage("simulate"):
            result = simulate(weld, model)
        if not result.ok:
            out["reason"] = f"simulation failed: {result.reason}"
            return out
        with stage("validate"):
            table = validation_frame(validate(weld, result)).with_columns(
                pl.lit(out["machine_id"], pl.String).alias("machine_id"),
                pl.lit(out["started_at"], pl.String).alias("started_at"),
            )
        with stage("predict"):
            flow = _flow_frame(weld, path, model)
        record = found = None
        if options.limits:
            with stage("diagnose"):
                try:
                    db = open_database(options.limits)
                    found = diagnose(weld, model, db, result, options.any_machine)
                    record = found.to_record()
                except LfwError as exc:  # validation and flows stand; the ledger says why
                    out["reason"] = f"{NOT_DIAGNOSED}: {exc}"
                    record = {"weld_id": weld.weld_id, "component": weld.component}
                    record.update(FAILED_FIELDS, error=str(exc))
            out["fault"] = bool(record["fault_detected"])
        with stage("write"):
            write_parquet(table, result_path(options.state_dir, VALIDATION_TABLE, weld, sha256))
            write_parquet(flow, result_path(options.state_dir, FLOW_TABLE, weld, sha256))
        if record is not None:
            if out["fault"]:
                with stage("report"):
                    out["report"] = str(_fault_report(found, path, sha256, options.state_dir))
            with stage("write"):
                write_parquet(
                    _diagnosis_frame(record, out),
                    result_path(options.state_dir, DIAGNOSIS_TABLE, weld, sha256),
                )
        out.update(state=PROCESSED)
    except WriteError as exc:  # the state folder's fault (full, permissions), not the weld's
        out.update(state=FAILED, reason=str(exc), write_error=True)
    except LfwError as exc:
        out.update(state=FAILED, reason=str(exc))
    finally:
        out["wall_s"] = time.perf_counter() - t0
        out["cpu_s"] = stage.cpu_s
    return out


def _fault_report(found: Any, path: str, sha256: str, state_dir: str) -> Path:
    """The weld's fault report (``lfwbatch diagnose --report``'s pages) in ``reports/``."""
    from lfwbatch.batch.diagnose import weld_view
    from lfwbatch.report.diagnosis import write_diagnosis_report

    target = result_path(state_dir, REPORTS_DIR, found.weld, sha256).with_suffix(".html")
    return write_diagnosis_report([weld_view(found, path)], target)


def _flow_frame(weld: Weld, path: str, model: Any) -> pl.DataFrame:
    """The weld's row of the prediction's flow-difference table (``lfwbatch predict``'s
    columns before the per-machine trend is added)."""
    from lfwbatch.batch.predict import FLOW_SCHEMA, flow_fields

    md = weld.metadata
    row: dict[str, Any] = {k: None for k in FLOW_SCHEMA}
    row.update({k: str(md[k]) if md.get(k) is not None else None for k in METADATA_KEYS})
    row.update(source=path, status="unreadable", reason="")
    try:
        row.update(flow_fields(weld, model.machine))
    except LfwError as exc:
        row.update(status="no_spool_positions", reason=str(exc))
    return pl.DataFrame([row], schema=FLOW_SCHEMA)


#: Metadata copied into the flow-difference rows.
METADATA_KEYS = ("machine_id", "weld_id", "started_at", "component", "blisk_serial")


def _diagnosis_frame(record: dict[str, Any], info: dict[str, Any]) -> pl.DataFrame:
    """One diagnosis row: the --json record's scalars, lists and maps as JSON text."""
    row = {
        "weld_id": record["weld_id"], "component": record["component"],
        "machine_id": info.get("machine_id"), "started_at": info.get("started_at"),
        "source": info["path"], "status": record["status"],
        "fault_detected": record["fault_detected"], "fault_case": record["fault_case"],
        "diagnosis": record["diagnosis"], "action": record["action"],
        "spike": record["spike"], "tripped": json.dumps(record["tripped"]),
        "report": info.get("report"),
        "first_trip_s": json.dumps(record["first_trip_s"]),
    }  # fmt: skip
    return pl.DataFrame([row], schema=DIAGNOSIS_SCHEMA)


DIAGNOSIS_SCHEMA = {
    "weld_id": pl.String, "component": pl.String, "machine_id": pl.String,
    "started_at": pl.String, "source": pl.String, "status": pl.String,
    "fault_detected": pl.Boolean, "fault_case": pl.String, "diagnosis": pl.String,
    "action": pl.String, "spike": pl.Boolean, "tripped": pl.String, "report": pl.String,
    "first_trip_s": pl.String,
}  # fmt: skip


def load_worker(options: NightlyOptions) -> None:
    """Load in a worker what every weld needs (the chain's modules, the model, the limits
    database), so that the first weld does not wait for it."""
    import lfwbatch.api  # noqa: F401  (the modules process_weld imports)
    import lfwbatch.io.gate  # noqa: F401
    import lfwbatch.metrics.validation  # noqa: F401
    from lfwbatch.batch.diagnose import open_database
    from lfwbatch.batch.simulate import model_for

    model_for(options.sim)
    if options.limits:
        open_database(options.limits)


def process_item(item: tuple[str, str], options: NightlyOptions) -> dict[str, Any]:
    """:func:`process_weld` of a (path, sha256) work item."""
    return process_weld(item[0], item[1], options)


def remove_results(state_dir: str | Path, sha256: str) -> None:
    """Take a file's results out of every table (a weld id that another file owns), and
    its fault report with the report's page folder."""
    root = Path(state_dir) / RESULTS_DIR
    for part in root.glob(f"*/component=*/date=*/*-{sha256[:12]}*"):
        if part.is_dir():
            shutil.rmtree(part, ignore_errors=True)
        else:
            part.unlink(missing_ok=True)
