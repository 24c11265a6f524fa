"""Validation over an archive: thesis chapter 5's measures per weld, signal and phase.

Each weld is simulated (or its stored result reused), then NRMSE, NRMSE over std,
amplitude ratio and phase difference are computed per signal and phase
(:func:`lfwbatch.metrics.validation.validation_rows`). Outputs: ``validation.parquet``,
``validation_summary.json`` (the ``--json`` object), ``validation.html`` and the
simulation summary.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import polars as pl

from lfwbatch.batch.loop import input_counts, run_batch
from lfwbatch.batch.simulate import (
    SUMMARY_FILE,
    SUMMARY_SCHEMA,
    SimulateOptions,
    model_for,
    new_row,
    read_for,
    read_model,
    simulate_loaded,
    weld_row,
)
from lfwbatch.channels import MODEL_OUTPUTS, OSCILLATION, PHASES, SYNTH_GENERATOR
from lfwbatch.io.phases import detect_phases
from lfwbatch.io.store import write_json, write_parquet
from lfwbatch.io.weld import Weld
from lfwbatch.metrics.summary import summarize, worst_welds
from lfwbatch.metrics.validation import validation_frame, validation_rows

VALIDATION_FILE = "validation.parquet"
SUMMARY_JSON = "validation_summary.json"
REPORT_FILE = "validation.html"
#: Signals compared with the model: its outputs, and the supply pressure where recorded.
VALIDATED_SIGNALS: tuple[str, ...] = (*MODEL_OUTPUTS, "supply_pressure_pa")


@dataclass(frozen=True)
class ValidationResult:
    """What ``validate`` produced: the tables, the --json summary and the files written."""

    table: pl.DataFrame
    simulation: pl.DataFrame
    summary: dict[str, Any]
    report: Path | None


def weld_rows(weld: Weld, model: dict[str, np.ndarray]) -> list[dict[str, Any]]:
    """Validation rows of one weld against its model result (all phases and oscillation)."""
    phases = detect_phases(weld)
    masks = {ph: phases.mask(ph, weld.time_s) for ph in (*PHASES, OSCILLATION)}
    actual = {s: weld[s] for s in VALIDATED_SIGNALS if weld.has(s)}
    return validation_rows(
        weld.weld_id,
        weld.component,
        weld.metadata.get("weld_kind"),
        weld.time_s,
        actual,
        {s: model[s] for s in actual if s in model},
        masks,
        weld.sample_rate_hz,
        weld.metadata.get("frequency_hz"),
    )


def validate_file(path: str, out_dir: str, options: SimulateOptions) -> dict[str, Any]:
    """Simulate one weld and compute its rows; never raises the project's errors.

    ``synthetic`` says whether the weld came from ``lfwbatch synth`` (metadata generator).
    """
    rows: list[dict[str, Any]] = []
    synthetic = False
    with weld_row(path) as row:
        weld = read_for(path, options)
        synthetic = weld.metadata.get("generator") == SYNTH_GENERATOR
        model = simulate_loaded(weld, out_dir, options, row)
        if model is not None:
            rows = weld_rows(weld, model)
    return {"row": row, "rows": rows, "synthetic": synthetic}


def skipped_file(path: str, status: str, reason: str) -> dict[str, Any]:
    """The item of a file the batch does not process (a copy, a clashing weld id)."""
    return {"row": new_row(path, status, reason), "rows": []}


def inputs_note(inputs: dict[str, Any]) -> str:
    """One sentence for the report: how many input files and in which state."""
    states = ", ".join(f"{n} {status}" for status, n in inputs["by_status"].items())
    bad = [f for f in inputs["files"] if f["status"] in ("unreadable", "failed")]
    listed = "; ".join(f"{f['source']} ({f['status']}: {f['reason'][:160]})" for f in bad[:20])
    more = f" and {len(bad) - 20} more" if len(bad) > 20 else ""
    return f"{inputs['total']} input file(s): {states}" + (
        f". Not validated: {listed}{more}" if bad else ""
    )


def examples(table: pl.DataFrame, simulation: pl.DataFrame, options: SimulateOptions) -> list[Any]:
    """Recording vs model of the worst weld (highest oscillation NRMSE) of each signal."""
    from lfwbatch.report.validation import SignalExample, zoom_window  # plotting: on use

    files = {r["weld_id"]: r for r in simulation.iter_rows(named=True) if r["model_file"]}
    out = []
    cache: dict[str, tuple[Weld, dict[str, np.ndarray]]] = {}
    for signal, weld_id in worst_welds(table).items():
        if weld_id not in files:
            continue
        if weld_id not in cache:
            info = files[weld_id]
            cache[weld_id] = (
                read_for(info["source"], options),
                read_model(info["model_file"]),
            )
        weld, model = cache[weld_id]
        phases = detect_phases(weld)
        start, end = zoom_window(weld.time_s, phases.mask("conditioning", weld.time_s))
        out.append(
            SignalExample(signal, weld_id, weld.time_s, weld[signal], model[signal], start, end)
        )
    return out


def validate_archive(
    paths: Iterable[str | Path],
    out_dir: str | Path,
    options: SimulateOptions,
    jobs: int = 1,
    backend: str = "loky",
    scheduler: str | None = None,
    report: bool = True,
    on_row: Callable[[dict[str, Any]], None] | None = None,
    on_stage: Callable[[str], None] | None = None,
) -> ValidationResult:
    """Validate every weld file; writes the tables, the summary and the HTML report.

    ``on_row`` is called with each weld's simulation row as the weld finishes, ``on_stage``
    with a sentence when a slow stage after the welds starts (the report). The summary's
    ``synthetic_welds`` counts the welds made by ``lfwbatch synth``.
    """
    out = Path(out_dir)
    model_for(options)  # a broken sheet is one error, not one per weld
    sim_rows, rows, synthetic = [], [], 0
    items = run_batch(
        list(paths), validate_file, (str(out), options), skipped_file, read=options.read,
        jobs=jobs, backend=backend, scheduler=scheduler, out_root=out,
        on_item=None if on_row is None else lambda item: on_row(item["row"]),
    )  # fmt: skip
    for item in items:
        sim_rows.append(item["row"])
        rows.extend(item["rows"])
        synthetic += bool(item["rows"]) and item["synthetic"]
    simulation = pl.DataFrame(sim_rows, schema=SUMMARY_SCHEMA).sort("source")
    table = validation_frame(rows).sort("weld_id", "signal", "phase")
    write_parquet(simulation, out / SUMMARY_FILE)
    write_parquet(table, out / VALIDATION_FILE)
    summary = summarize(table) if table.height else {"welds": 0, "signals": {}}
    summary["inputs"] = input_counts(simulation.to_dicts())
    summary["synthetic_welds"] = int(synthetic)
    write_json(summary, out / SUMMARY_JSON)
    path = None
    if report and table.height:
        if on_stage is not None:
            on_stage(f"writing the validation report {out / REPORT_FILE}")
        machine = options.machine_path or "packaged LF60 sheet"
        from lfwbatch.report.validation import write_validation_report

        path = write_validation_report(
            table,
            examples(table, simulation, options),
            out / REPORT_FILE,
            machine_note=f"machine sheet: {machine}. {inputs_note(summary['inputs'])}",
            synthetic_welds=int(synthetic),
        )
    return ValidationResult(table, simulation, summary, path)
