"""Reading and writing weld recordings (docs/recording.md).

``read_weld`` turns a Parquet file (metadata under the schema key ``lfw``) or a CSV file with
its JSON sidecar into a :class:`~lfwbatch.io.weld.Weld`: columns mapped and converted by the
channel map, metadata defaults merged, the contract checked (every problem at once), short
NaN runs repaired and the samples resampled when asked. Both formats give identical welds
for the same recording. The user's files are never modified.
"""

from __future__ import annotations

import io
import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import polars as pl
import pyarrow as pa

from lfwbatch.channels import ALL_CHANNELS, REQUIRED_CHANNELS, TIME
from lfwbatch.errors import RecordingError
from lfwbatch.io import store
from lfwbatch.io.channel_map import apply_channel_map
from lfwbatch.io.metadata import check_metadata, merge_metadata
from lfwbatch.io.options import ReadOptions
from lfwbatch.io.problems import Problems
from lfwbatch.io.raw import (
    CSV_SUFFIXES,
    PARQUET_METADATA_KEY,
    PARQUET_SUFFIXES,
    load_raw,
    sidecar_path,
    utf8_path,
)
from lfwbatch.io.repair import repair_channels, resample, resample_mask
from lfwbatch.io.validate import (
    PhysicalLimits,
    check_nan_runs,
    check_rate_metadata,
    check_time,
    check_values,
    without_empty_optional,
)
from lfwbatch.io.weld import Weld
from lfwbatch.machine.sheet import Machine

WELD_SUFFIXES = PARQUET_SUFFIXES + CSV_SUFFIXES


class Loaded(NamedTuple):
    """What :func:`load_recording` found: the weld (None when any error was found), every
    problem, and the metadata as merged (empty when the file could not be read)."""

    weld: Weld | None
    problems: Problems
    metadata: dict[str, Any]


def load_recording(
    path: str | Path, options: ReadOptions | None = None, machine: Machine | None = None
) -> Loaded:
    """Read and check one recording, collecting every problem.

    ``machine`` [default: the packaged LF60 sheet] sets the physical range of the channels.
    """
    path = Path(path)
    opts = options if options is not None else ReadOptions()
    cmap = opts.channel_map
    problems = Problems(utf8_path(str(path)))
    raw = load_raw(
        path,
        problems,
        separator=cmap.separator if cmap is not None else ",",
        decimal=cmap.decimal if cmap is not None else ".",
        dialect_set=cmap is not None,
    )
    if raw is None:
        return Loaded(None, problems, {})
    metadata, taken = merge_metadata(raw.metadata, opts.defaults(), path.stem)
    check_metadata(
        metadata,
        raw.origin,
        problems,
        defaults_used=taken,
        absent_reason=raw.absent_reason,
        absent_kind=raw.absent_kind,
    )
    processing: list[str] = []
    if cmap is not None:
        processing.append(f"channel_map:{cmap.name}")
    if taken:
        processing.append(f"metadata_defaults:{','.join(taken)}")
    time, channels = apply_channel_map(raw.frame, cmap, problems, raw.csv)
    if time is None:
        return Loaded(None, problems, metadata)
    start = float(time[0]) if len(time) else 0.0
    time, rate = check_time(time, problems, resampling=opts.resample_hz is not None)
    if time is not None and start != 0.0:
        processing.append(f"time:shifted_s={start:.9g}")
    check_values(channels, problems, PhysicalLimits.from_machine(machine), time, cmap)
    if rate is None:
        return Loaded(None, problems, metadata)
    channels = without_empty_optional(channels, problems, cmap)
    repairing = opts.repair_max_gap_s is not None
    filled_at = None
    if repairing:
        channels, filled, filled_at = repair_channels(channels, opts.repair_max_gap_s, rate)
        processing.append(f"repair:max_gap_s={opts.repair_max_gap_s:g}:filled={filled}")
    check_nan_runs(channels, rate, opts.nan_limit_s, problems, repairing, time, cmap)
    rate_origin = "the metadata defaults" if "sample_rate_hz" in taken else raw.origin
    check_rate_metadata(metadata, rate, rate_origin, problems)
    if time is None or problems.has_errors():
        return Loaded(None, problems, metadata)
    sample_rate = float(metadata.get("sample_rate_hz", rate))
    if opts.resample_hz is not None:
        filled_at = resample_mask(time, filled_at, opts.resample_hz)
        time, channels = resample(time, channels, opts.resample_hz)
        processing.append(f"resample:rate_hz={opts.resample_hz:g}:from={sample_rate:g}")
        sample_rate = float(opts.resample_hz)
        if "sample_rate_hz" in metadata:
            metadata["sample_rate_hz"] = sample_rate
    weld = Weld(
        time_s=time,
        channels=channels,
        metadata=metadata,
        sample_rate_hz=sample_rate,
        source=str(path),
        processing=tuple(processing),
        filled=filled_at,
    )
    return Loaded(weld, problems, metadata)


def read_weld(
    path: str | Path, options: ReadOptions | None = None, machine: Machine | None = None
) -> Weld:
    """Read one recording into a :class:`Weld`; any contract problem raises one
    :class:`~lfwbatch.errors.RecordingError` listing all of them."""
    weld, problems, _ = load_recording(path, options, machine)
    if weld is None:
        raise problems.error()
    return weld


def find_weld_files(paths: Iterable[str | Path]) -> list[Path]:
    """Weld files among ``paths``: files as given, folders searched recursively for
    ``*.parquet`` and ``*.csv`` (hidden names skipped), sorted; duplicates dropped. Named
    pipes, devices and sockets so named are listed too, for the gate to refuse
    (``not_a_file``) instead of being left out."""
    out: list[Path] = []
    seen: set[Path] = set()
    for given in paths:
        p = Path(given)
        if p.is_dir():
            found = sorted(
                f
                for f in p.rglob("*")
                if f.suffix.lower() in WELD_SUFFIXES
                and f.exists()
                and not f.is_dir()  # a named pipe too: the gate refuses it, unopened
                and not any(part.startswith(".") for part in f.relative_to(p).parts)
            )
            if not found:
                raise RecordingError(f"no weld files (*.parquet, *.csv) under {p}")
        elif p.exists():  # a file, or a named pipe or device the gate refuses unopened
            if p.suffix.lower() not in WELD_SUFFIXES:
                raise RecordingError(f"{p} is not a weld file: expected a .parquet or .csv file")
            found = [p]
        else:
            raise RecordingError(f"{p}: no such file or folder")
        for f in found:
            key = f.resolve()
            if key not in seen:
                seen.add(key)
                out.append(f)
    return out


def _contract_columns(weld: Weld, path: Path) -> dict[str, np.ndarray]:
    unknown = [k for k in weld.channels if k not in ALL_CHANNELS]
    missing = [k for k in REQUIRED_CHANNELS if k not in weld.channels]
    if unknown or missing:
        raise RecordingError(
            f"cannot write {path}: the weld has "
            + "; ".join(
                s
                for s in (
                    f"channels outside the contract: {', '.join(unknown)}" if unknown else "",
                    f"no required channel(s) {', '.join(missing)}" if missing else "",
                )
                if s
            )
        )
    columns = {TIME: np.asarray(weld.time_s, dtype=np.float64)}
    for name in ALL_CHANNELS:
        if name in weld.channels:
            values = np.asarray(weld.channels[name], dtype=np.float64)
            if values.shape != columns[TIME].shape:
                raise RecordingError(
                    f"cannot write {path}: channel {name} has {values.size} samples, time_s "
                    f"{columns[TIME].size}"
                )
            columns[name] = values
    return columns


def write_weld(weld: Weld, path: str | Path, fmt: str | None = None) -> Path:
    """Write ``weld`` exactly as the contract says, atomically through the results store.

    ``fmt`` is ``"parquet"`` or ``"csv"`` (default: from the suffix). Columns are ``time_s`` and
    the channels in contract order, float64; the metadata goes to the Parquet schema key
    ``lfw`` or, for CSV, to the sidecar ``NAME.json``. Returns the path written.
    """
    path = Path(path)
    fmt = fmt or ("csv" if path.suffix.lower() in CSV_SUFFIXES else "parquet")
    if fmt not in ("parquet", "csv"):
        raise RecordingError(f"cannot write {path}: format {fmt!r} is not 'parquet' or 'csv'")
    problems = Problems(utf8_path(str(path)))
    check_metadata(weld.metadata, "the weld's metadata", problems)
    if problems.has_errors():
        raise problems.error()
    columns = _contract_columns(weld, path)
    if fmt == "parquet":
        try:
            meta = json.dumps(weld.metadata, allow_nan=False, ensure_ascii=False)
        except (TypeError, ValueError) as exc:
            raise RecordingError(f"cannot write {path}: metadata is not JSON: {exc}") from None
        table = pa.table({k: pa.array(v, type=pa.float64()) for k, v in columns.items()})
        return store.write_parquet(table, path, {PARQUET_METADATA_KEY.decode(): meta})
    buffer = io.BytesIO()
    pl.DataFrame(columns).write_csv(buffer)
    store.write_json(weld.metadata, sidecar_path(path))
    return store.atomic_write_bytes(path, buffer.getvalue())
