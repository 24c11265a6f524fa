"""Fault prediction over an archive: the 4th-stage flow difference per weld, trended per machine.

One task per weld (read, sub-model, one row; :func:`flow_row`) through the shared batch
runner, so results are identical for any ``--jobs``; then per machine, in time order, the
trend, limit, forecast and status (:func:`lfwbatch.predict.machine.predict_machine`), per
blisk their means, and the outputs: ``flow_difference.parquet`` (one row per weld, every
weld, with its status and reason), ``flow_difference_blisks.parquet``, ``predict.json``
(the ``--json`` object) and ``predict.html``.

A weld that cannot be used is a row with its status and reason, never dropped:
``no_spool_positions`` (a spool channel is missing or unusable: the sub-model's inputs),
``unreadable`` (any other contract problem), ``no_machine`` (no ``machine_id`` or
``started_at``, so it cannot be placed in a machine's history).
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import polars as pl

from lfwbatch.batch.loop import run_batch
from lfwbatch.batch.options import SimulateOptions, machine_for
from lfwbatch.errors import LfwError
from lfwbatch.io.store import write_json, write_parquet
from lfwbatch.io.weld import Weld
from lfwbatch.machine import Machine
from lfwbatch.predict.machine import MachinePrediction, PredictSettings, predict_machine
from lfwbatch.predict.service import Service
from lfwbatch.predict.sheet import sheet_limit

FLOW_FILE = "flow_difference.parquet"
BLISK_FILE = "flow_difference_blisks.parquet"
JSON_FILE = "predict.json"
REPORT_FILE = "predict.html"

FLOW_SCHEMA: dict[str, Any] = {
    "machine_id": pl.String, "weld_id": pl.String, "weld_index": pl.Int64,
    "started_at": pl.String, "component": pl.String, "blisk_serial": pl.String,
    "flow_diff_mean_l_min": pl.Float64, "flow_diff_rms_l_min": pl.Float64,
    "trend_l_min": pl.Float64, "flow_diff_inphase_l_min": pl.Float64,
    "flow_diff_quadrature_l_min": pl.Float64, "change_l_min": pl.Float64,
    "baseline_l_min": pl.Float64, "segment": pl.Int64,
    "status": pl.String, "reason": pl.String,
    "supply_from": pl.String, "source": pl.String,
}  # fmt: skip
BLISK_SCHEMA: dict[str, Any] = {
    "machine_id": pl.String, "blisk_serial": pl.String, "first_weld_index": pl.Int64,
    "last_weld_index": pl.Int64, "started_at": pl.String, "welds": pl.Int64,
    "usable_welds": pl.Int64, "flow_diff_mean_l_min": pl.Float64,
    "flow_diff_rms_l_min": pl.Float64, "trend_l_min": pl.Float64, "segment": pl.Int64,
}  # fmt: skip
ROW_STATUSES = ("ok", "no_spool_positions", "unreadable", "no_machine", "duplicate")


@dataclass(frozen=True)
class PredictResult:
    """What ``predict`` produced: the per-weld and per-blisk tables, each machine's
    prediction, the ``--json`` object and the report's path."""

    welds: pl.DataFrame
    blisks: pl.DataFrame
    machines: list[MachinePrediction]
    summary: dict[str, Any]
    report: Path | None
    files: dict[str, Path] = field(default_factory=dict)


def _text(value: Any) -> str | None:
    return None if value is None else str(value)


def flow_fields(weld: Weld, machine: Machine) -> dict[str, Any]:
    """A usable weld's sub-model fields of its row (status ``ok``) [l/min]."""
    from lfwbatch.predict.flows import flow_difference  # compiled: off the trend's path

    fd = flow_difference(weld, machine)
    return {
        "status": "ok",
        "flow_diff_mean_l_min": fd.mean_l_min,
        "flow_diff_rms_l_min": fd.rms_l_min,
        "flow_diff_inphase_l_min": fd.inphase_l_min,
        "flow_diff_quadrature_l_min": fd.quadrature_l_min,
        "supply_from": fd.supply_from,
    }


def flow_row(path: str, options: SimulateOptions) -> dict[str, Any]:
    """Read one weld and run the 4th-stage sub-model; returns its row (never raises the
    project's errors: a weld that cannot be used is a row with its status and reason)."""
    from lfwbatch.io.gate import inspect_weld
    from lfwbatch.predict.flows import SPOOL_CHANNELS

    t0 = time.perf_counter()
    row: dict[str, Any] = {k: None for k in FLOW_SCHEMA}
    row.update(source=str(path), status="unreadable", reason="")
    try:
        machine = machine_for(options.machine_path)
        loaded = inspect_weld(path, options.read, machine)
        md = loaded.metadata
        for key in ("machine_id", "weld_id", "started_at", "component", "blisk_serial"):
            row[key] = _text(md.get(key))
        if loaded.weld is None:
            errors = loaded.problems.errors
            spool = any(any(c in str(e) for c in SPOOL_CHANNELS.values()) for e in errors)
            row["status"] = "no_spool_positions" if spool else "unreadable"
            row["reason"] = str(loaded.problems.error())
        else:
            row.update(flow_fields(loaded.weld, machine))
    except LfwError as exc:
        row.update(status="unreadable", reason=str(exc))
    if row["status"] == "ok" and (not row["machine_id"] or not row["started_at"]):
        row.update(status="no_machine", reason="no machine_id or started_at in the metadata")
    row["wall_s"] = time.perf_counter() - t0
    return row


def skipped_row(path: str, status: str, reason: str) -> dict[str, Any]:
    """The row of a file the batch does not process: a copy of another (``duplicate``) or
    one whose weld id another file of the batch claims (``unreadable``)."""
    row: dict[str, Any] = {k: None for k in FLOW_SCHEMA}
    row.update(source=str(path), status=status, reason=reason, wall_s=0.0)
    return row


def _median_above_baseline(rows: list[dict[str, Any]]) -> float | None:
    """The robust per-blisk trend: the median of its welds' change from the baseline beyond
    the noise floor [l/min]."""
    vals = [r["change_l_min"] - r["baseline_l_min"] for r in rows
            if r.get("baseline_l_min") is not None and r.get("change_l_min") is not None]  # fmt: skip
    return float(statistics.median(vals)) if vals else None


def blisk_rows(machine: MachinePrediction) -> list[dict[str, Any]]:
    groups: dict[tuple[int, str], list[dict[str, Any]]] = {}
    for r in machine.welds:
        if r.get("blisk_serial"):
            groups.setdefault((r["segment"], r["blisk_serial"]), []).append(r)
    out = []
    for (segment, serial), rows in groups.items():
        ok = [r for r in rows if r["status"] == "ok"]

        def mean(key: str, rows: list[dict[str, Any]] = ok) -> float | None:
            vals = [r[key] for r in rows if r.get(key) is not None]
            return sum(vals) / len(vals) if vals else None

        out.append(
            {
                "machine_id": machine.machine_id,
                "blisk_serial": serial,
                "first_weld_index": rows[0]["weld_index"],
                "last_weld_index": rows[-1]["weld_index"],
                "started_at": rows[0]["started_at"],
                "welds": len(rows),
                "usable_welds": len(ok),
                "flow_diff_mean_l_min": mean("flow_diff_mean_l_min"),
                "flow_diff_rms_l_min": mean("flow_diff_rms_l_min"),
                "trend_l_min": _median_above_baseline(ok),
                "segment": segment,
            }
        )
    return sorted(out, key=lambda r: r["first_weld_index"])


def predict_rows(
    rows: Iterable[dict[str, Any]],
    settings: PredictSettings,
    services: list[Service] = (),
    limit_from_sheet: float | None = None,
    machine_ids: Iterable[str] | None = None,
) -> tuple[list[MachinePrediction], list[dict[str, Any]]]:
    """Per-machine predictions of weld rows; returns them and the rows without a machine."""
    by_machine: dict[str, list[dict[str, Any]]] = {}
    loose = []
    for r in rows:
        if r.get("machine_id") and r.get("started_at"):
            by_machine.setdefault(r["machine_id"], []).append(r)
        else:
            loose.append(dict(r))
    if machine_ids is not None:
        wanted = set(machine_ids)
        unknown = sorted(wanted - set(by_machine))
        if unknown:
            raise LfwError(
                f"--machine-id {', '.join(unknown)}: no weld of that machine in the input "
                f"(machines found: {', '.join(sorted(by_machine)) or 'none'})"
            )
        by_machine = {k: v for k, v in by_machine.items() if k in wanted}
    machines = [
        predict_machine(mid, by_machine[mid], services, settings, limit_from_sheet)
        for mid in sorted(by_machine)
    ]
    return machines, loose


def summary_json(machines: list[MachinePrediction]) -> dict[str, Any]:
    """The ``--json`` object: ``{"machines": [...]}`` with the issue's fields."""

    def clean(value: Any) -> Any:
        if isinstance(value, float) and not math.isfinite(value):
            return None
        return value

    return {"machines": [{k: clean(v) for k, v in m.to_json().items()} for m in machines]}


def predict_archive(
    paths: Iterable[str | Path],
    out_dir: str | Path,
    options: SimulateOptions,
    settings: PredictSettings,
    services: list[Service] = (),
    jobs: int = 1,
    machine_ids: Iterable[str] | None = None,
    report: bool = True,
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> PredictResult:
    """Run the prediction over weld files; writes the tables, the JSON and the report."""
    out = Path(out_dir)
    files = [str(p) for p in paths]
    machine = machine_for(options.machine_path)  # a broken sheet is one error
    limit_from_sheet = sheet_limit(machine)
    rows = list(
        run_batch(
            files,
            flow_row,
            (options,),
            skipped_row,
            read=options.read,
            jobs=jobs,
            on_item=on_row,
        )  # fmt: skip
    )
    rows.sort(key=lambda r: r["source"])
    machines, loose = predict_rows(rows, settings, services, limit_from_sheet, machine_ids)
    weld_rows = [r for m in machines for r in m.welds] + loose
    welds = pl.DataFrame([{k: r.get(k) for k in FLOW_SCHEMA} for r in weld_rows],
                         schema=FLOW_SCHEMA)  # fmt: skip
    blisks = pl.DataFrame([b for m in machines for b in blisk_rows(m)], schema=BLISK_SCHEMA)
    summary = summary_json(machines)
    files_out = {
        "welds": write_parquet(welds, out / FLOW_FILE),
        "blisks": write_parquet(blisks, out / BLISK_FILE),
        "json": write_json(summary, out / JSON_FILE),
    }
    path = None
    if report:
        from lfwbatch.report.predict import write_predict_report

        path = write_predict_report(machines, welds, blisks, out / REPORT_FILE, settings)
        files_out["report"] = path
    return PredictResult(welds, blisks, machines, summary, path, files_out)
