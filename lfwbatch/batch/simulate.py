"""Batch simulation: the model beside every recording, in parallel, through the results store.

Each weld is one task (read, simulate, write), so a batch's memory does not grow with the
number of welds. Results are independent of the worker count and backend: every task is a
pure function of its file, the machine sheet and the options, and the summary is sorted.
A weld that cannot be read or simulated is a row with its status and reason, never dropped.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import polars as pl
import pyarrow as pa
import pyarrow.parquet as pq

from lfwbatch.batch.loop import run_batch
from lfwbatch.batch.options import SimulateOptions, machine_for
from lfwbatch.channels import MODEL_OUTPUTS, TIME
from lfwbatch.errors import LfwError
from lfwbatch.io.fingerprint import content_hash
from lfwbatch.io.gate import read_usable
from lfwbatch.io.phases import detect_phases
from lfwbatch.io.store import weld_file, write_parquet
from lfwbatch.io.weld import Weld
from lfwbatch.sim.run import SimResult, simulate_weld
from lfwbatch.sim.value import Model, load_model
from lfwbatch.sim.version import model_version

#: Columns of a model result file: the contract's own names, so recording and model line up.
MODEL_COLUMNS: tuple[str, ...] = (
    TIME, "command_position_m", *MODEL_OUTPUTS, "forge_force_n", "supply_pressure_pa",
)  # fmt: skip
SUMMARY_FILE = "simulation_summary.parquet"
MODEL_DIR = "model"
META_KEY = b"lfw_model"


@cache
def _model(path: str | None, substeps: int, measured_supply: bool) -> Model:
    return load_model(path, substeps=substeps, measured_supply=measured_supply)


def model_for(options: SimulateOptions) -> Model:
    """The model built from the batch's sheet and run options, once per worker process."""
    return _model(options.machine_path, options.substeps, options.measured_supply)


def read_for(path: str | Path, options: SimulateOptions) -> Weld:
    """Read a weld with the batch's read options through the usability gate (the one
    ``check`` uses), range-checked against its machine sheet."""
    return read_usable(path, options.read, machine_for(options.machine_path))


def forging_start(weld: Weld) -> float | None:
    """Start of forging [s] from the recording's phases (when it carries no control_mode)."""
    if weld.has("control_mode"):
        return None
    return detect_phases(weld).span("forging")[0]


def result_columns(result: SimResult) -> dict[str, np.ndarray]:
    """A result's columns: the contract's :data:`MODEL_COLUMNS`, then the extra output
    channels of the model's physics terms (``supply_drop_pa``, ...)."""
    extra = [c for c in result.channels if c not in MODEL_COLUMNS]
    return {TIME: result.time_s, **{c: result.channels[c] for c in (*MODEL_COLUMNS[1:], *extra)}}


def result_table(weld: Weld, result: SimResult, key: str, weld_hash: str) -> pa.Table:
    """A model result as a Parquet table: contract columns (and the terms' extra outputs)
    plus metadata naming its model."""
    columns = result_columns(result)
    table = pa.table(
        {name: pa.array(np.asarray(v, dtype=np.float64)) for name, v in columns.items()}
    )
    meta = {
        "model_key": key,
        "model_version": model_version(),
        "weld_hash": weld_hash,
        "weld_id": weld.weld_id,
        "component": weld.component,
        "processing": list(weld.processing),
    }
    return table.replace_schema_metadata(
        {b"lfw": json.dumps(weld.metadata).encode(), META_KEY: json.dumps(meta).encode()}
    )


def stored_result(path: Path, key: str, weld_hash: str) -> bool:
    """True when ``path`` holds the result of this model for this weld's content."""
    if not path.exists():
        return False
    try:
        meta = pq.read_schema(path).metadata or {}
        info = json.loads(meta.get(META_KEY, b"{}"))
    except (OSError, ValueError, pa.ArrowException):
        return False
    return info.get("model_key") == key and info.get("weld_hash") == weld_hash


def read_model(path: str | Path) -> dict[str, np.ndarray]:
    """A stored model result as {column: array}."""
    table = pq.read_table(path)
    return {name: table.column(name).to_numpy() for name in table.column_names}


def new_row(path: str | Path, status: str = "unreadable", reason: str = "") -> dict[str, Any]:
    """A summary row for ``path`` before anything is known (status ``unreadable``); also the
    row of a file the batch does not process (``duplicate``, or a clashing weld id)."""
    return {
        "source": str(path), "weld_id": None, "component": None, "status": status,
        "reason": reason, "model_file": None, "sim_wall_s": 0.0, "duration_s": 0.0,
        "processing": "", "wall_s": 0.0,
    }  # fmt: skip


@contextmanager
def weld_row(path: str | Path) -> Iterator[dict[str, Any]]:
    """The summary row of one weld task: a project error inside the block makes the weld
    ``unreadable`` with the error as its reason (the batch goes on); ``wall_s`` [s] is the
    block's wall time."""
    t0 = time.perf_counter()
    row = new_row(path)
    try:
        yield row
    except LfwError as exc:
        row.update(status="unreadable", reason=str(exc))
    finally:
        row["wall_s"] = time.perf_counter() - t0


def simulate_loaded(
    weld: Weld, out_dir: str | Path, options: SimulateOptions, row: dict[str, Any]
) -> dict[str, np.ndarray] | None:
    """Simulate a weld already read (or reuse its stored result); fills ``row`` and returns
    the model's channels, or None when the simulation failed.

    ``status`` becomes ``ok``, ``cached`` (an identical result was already stored) or
    ``failed`` (the simulation blew up; ``reason`` says how and when).
    """
    model = model_for(options)
    row.update(weld_id=weld.weld_id, component=weld.component, duration_s=weld.duration_s)
    row["processing"] = ";".join(weld.processing)
    model.machine.component(weld.component)
    key = model.key
    weld_hash = content_hash(weld)
    target = weld_file(Path(out_dir) / MODEL_DIR, weld)
    if options.reuse and stored_result(target, key, weld_hash):
        row.update(status="cached", model_file=str(target))
        return read_model(target)
    result = simulate_weld(weld, model, forging_start_s=forging_start(weld))
    row["sim_wall_s"] = result.wall_time_s
    if not result.ok:
        row.update(status="failed", reason=f"simulation failed: {result.reason}")
        return None
    write_parquet(result_table(weld, result, key, weld_hash), target)
    row.update(status="ok", model_file=str(target))
    return result_columns(result)


def simulate_file(path: str, out_dir: str, options: SimulateOptions) -> dict[str, Any]:
    """Read, simulate and store one weld; returns its summary row (never raises LfwError).

    A file that cannot be read or names an unknown component is ``unreadable`` with the
    reason.
    """
    with weld_row(path) as row:
        simulate_loaded(read_for(path, options), out_dir, options, row)
    return row


SUMMARY_SCHEMA = {
    "source": pl.String, "weld_id": pl.String, "component": pl.String, "status": pl.String,
    "reason": pl.String, "model_file": pl.String, "sim_wall_s": pl.Float64,
    "duration_s": pl.Float64, "processing": pl.String, "wall_s": pl.Float64,
}  # fmt: skip


def simulate_batch(
    paths: Iterable[str | Path],
    out_dir: str | Path,
    options: SimulateOptions,
    jobs: int = 1,
    backend: str = "loky",
    scheduler: str | None = None,
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> pl.DataFrame:
    """Simulate every weld file into ``out_dir``; writes and returns the summary table."""
    model_for(options)  # a broken sheet is one error, not one per weld
    rows = list(
        run_batch(
            list(paths),
            simulate_file,
            (str(out_dir), options),
            new_row,
            read=options.read,
            jobs=jobs,
            backend=backend,
            scheduler=scheduler,
            out_root=out_dir,
            on_item=on_row,
        )  # fmt: skip
    )
    summary = pl.DataFrame(rows, schema=SUMMARY_SCHEMA).sort("source")
    write_parquet(summary, Path(out_dir) / SUMMARY_FILE)
    return summary
