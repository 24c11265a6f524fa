"""Raw file access: a Parquet or CSV recording's columns and metadata, as stored.

Nothing here interprets the columns; it only finds out whether the file can be read at all
(empty, truncated, corrupt, duplicated columns, sidecar) and reports why not.
"""

from __future__ import annotations

import csv
import io
import json
import os
import re
import stat
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import polars as pl
import pyarrow.parquet as pq

from lfwbatch.io.problems import Problems

PARQUET_SUFFIXES = (".parquet", ".pq")
CSV_SUFFIXES = (".csv",)
#: Schema metadata key of a Parquet recording (contract "Metadata").
PARQUET_METADATA_KEY = b"lfw"

_REEXPORT = "copy or export the file again"


@dataclass(frozen=True)
class RawRecording:
    """Columns as stored (CSV: all text) and the metadata object, if any."""

    frame: pl.DataFrame
    metadata: dict[str, Any] | None
    origin: str  # where the metadata lives, for messages
    absent_reason: str | None  # why there is no metadata (None: there is)
    absent_kind: str
    csv: bool


def sidecar_path(path: Path) -> Path:
    """``NAME.json`` beside ``NAME.csv``."""
    return path.with_suffix(".json")


def is_csv(path: Path) -> bool:
    return path.suffix.lower() in CSV_SUFFIXES


def _parse_metadata(text: bytes | str, origin: str, problems: Problems) -> dict[str, Any] | None:
    kind = "bad_sidecar" if origin.startswith("sidecar") else "bad_metadata"
    try:
        obj = json.loads(text)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        problems.add(
            kind,
            f"{origin} is not valid JSON: {exc}",
            "write it as a JSON object",
            where="metadata",
        )
        return None
    if not isinstance(obj, dict):
        problems.add(
            kind,
            f"{origin} holds a JSON {type(obj).__name__}, not an object",
            'write the metadata as one JSON object {"weld_id": ..., ...}',
            where="metadata",
        )
        return None
    return obj


def _read_parquet(path: Path, problems: Problems) -> RawRecording | None:
    try:
        # one thread: a weld file is a few column chunks, and arrow's pool cost a third more
        # CPU (6.4-7.0 against 4.5-4.9 ms a file) for 0.5 ms less wall in one process; the
        # batch commands run one reader per core
        table = pq.ParquetFile(path).read(use_threads=False)
    except Exception as exc:  # pyarrow raises many types on damaged files
        problems.add(
            "corrupt_file",
            f"cannot be read as Parquet, it is truncated or corrupt ({type(exc).__name__}: {exc})",
            _REEXPORT,
        )
        return None
    names = table.column_names
    seen: dict[str, int] = {}
    for i, name in enumerate(names):
        if name in seen:
            problems.add(
                "duplicate_column",
                f"column {name!r} appears more than once; the first is used",
                "export each column once",
                where=f"column {name}",
            )
        else:
            seen[name] = i
    table = table.select(list(seen.values()))
    origin = f"the Parquet metadata key {PARQUET_METADATA_KEY.decode()!r}"
    raw_meta = (table.schema.metadata or {}).get(PARQUET_METADATA_KEY)
    metadata = None if raw_meta is None else _parse_metadata(raw_meta, origin, problems)
    try:
        frame = pl.from_arrow(table)
    except Exception as exc:  # nested or extension types polars cannot hold
        problems.add(
            "corrupt_file",
            f"has columns of unsupported types ({exc})",
            "export plain float64 columns",
        )
        return None
    assert isinstance(frame, pl.DataFrame)
    return RawRecording(
        frame=frame,
        metadata=metadata,
        origin=origin,
        absent_reason=(
            f"the Parquet file has no {PARQUET_METADATA_KEY.decode()!r} schema metadata"
            if raw_meta is None
            else (f"{origin} is unusable" if metadata is None else None)
        ),
        absent_kind="missing_metadata",
        csv=False,
    )


def _check_fields(data: bytes, separator: str, n_fields: int, problems: Problems) -> None:
    """Lines with another number of fields than the header (unquoted CSV only)."""
    if b'"' in data:
        return
    b = np.frombuffer(data, dtype=np.uint8)
    ends = np.flatnonzero(b == ord("\n"))
    if len(b) and b[-1] != ord("\n"):
        ends = np.append(ends, len(b))
    seps = np.flatnonzero(b == ord(separator))
    starts = np.concatenate(([0], ends[:-1] + 1))
    counts = np.searchsorted(seps, ends) - np.searchsorted(seps, starts) + 1
    blank = (ends - starts) <= 1  # empty line or a lone '\r'
    bad = (counts != n_fields) & ~blank
    if not bad.any():
        return
    lines = np.flatnonzero(bad)
    last = len(counts) - 1
    if len(lines) == 1 and lines[0] == last and counts[last] < n_fields:
        problems.add(
            "truncated_file",
            f"the last line (line {last + 1}) has {counts[last]} of {n_fields} fields: the "
            "file is cut off",
            _REEXPORT,
            where=f"line {last + 1}",
            row=last - 1,
        )
    else:
        first = int(lines[0])
        problems.add(
            "corrupt_file",
            f"{len(lines)} line(s) have another number of fields than the header ({n_fields}), "
            f"the first line {first + 1} with {counts[first]}",
            _REEXPORT,
            where=f"line {first + 1}",
            row=first - 1 if first else None,
        )


#: Separators a CSV export may use instead of the one expected, by name.
SEPARATOR_NAMES = {",": "commas", ";": "semicolons", "\t": "tabs", "|": "vertical bars"}
_DECIMAL_COMMA = re.compile(rb"(?:^|[;\t|])\s*-?\d+,\d+(?:[eE][-+]?\d+)?\s*(?=$|[;\t|])")


def _dialect_problem(
    header: list[str], lines: list[bytes], separator: str, decimal: str, dialect_set: bool,
    problems: Problems,
) -> bool:  # fmt: skip
    """Add a ``csv_dialect`` error when the file's separator or decimal mark is not the
    one expected (the first lines are read); True when one was added."""
    found_sep = separator
    if len(header) <= 1:
        counts = {s: lines[0].count(s.encode()) for s in SEPARATOR_NAMES if s != separator}
        best = max(counts, key=lambda s: counts[s]) if counts else None
        if best is not None and counts[best] > 0:
            found_sep = best
    body = [line.rstrip(b"\r") for line in lines[1:] if line.strip()]
    comma_decimal = (
        decimal == "."
        and found_sep != ","
        and bool(body)
        and all(_DECIMAL_COMMA.search(line) for line in body)
    )
    if found_sep == separator and not comma_decimal:
        return False
    said = []
    if found_sep != separator:
        said.append(
            f"its fields are separated by {SEPARATOR_NAMES[found_sep]} ({found_sep!r}), not "
            f"{SEPARATOR_NAMES.get(separator, repr(separator))} ({separator!r})"
        )
    if comma_decimal:
        said.append("its numbers use a decimal comma (1,5 for 1.5)")
    keys = [f"separator = {found_sep!r}"] + (["decimal = ','"] if comma_decimal else [])
    where = "the channel map's" if dialect_set else "a channel map's (--channels MAP)"
    problems.add(
        "csv_dialect",
        "the CSV is in another dialect: " + " and ".join(said),
        f"set it in {where} [csv] table: {', '.join(keys)} (docs/channel-map.md)",
        where="line 1" if found_sep != separator else "line 2",
    )
    return True


def _read_csv(
    path: Path, separator: str, decimal: str, dialect_set: bool, problems: Problems
) -> RawRecording | None:
    data = path.read_bytes()
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    if not data.strip():
        problems.add("empty_file", "the file is empty", _REEXPORT)
        return None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        problems.add(
            "corrupt_file",
            f"is not UTF-8 text (bad byte at offset {exc.start}): corrupt or not a CSV file",
            _REEXPORT,
        )
        return None
    try:
        header = next(csv.reader(io.StringIO(text.split("\n", 1)[0]), delimiter=separator), [])
    except csv.Error as exc:  # a stray carriage return in the first line, for one
        problems.add(
            "corrupt_file", f"line 1 is not a CSV header ({exc}): corrupt or not a CSV file",
            _REEXPORT, where="line 1",
        )  # fmt: skip
        return None
    if _dialect_problem(
        header, data.split(b"\n", 6)[:6], separator, decimal, dialect_set, problems
    ):
        return None
    for name in sorted({n for n in header if header.count(n) > 1}):
        problems.add(
            "duplicate_column",
            f"column {name!r} appears more than once; the first is used",
            "export each column once",
            where=f"column {name}",
        )
    _check_fields(data, separator, len(header), problems)
    if not text.endswith("\n"):
        problems.warn(
            "truncated_file",
            "the file does not end with a line break; its last row may be cut off",
            "check the end of the file, or export it again",
            where="end of file",
        )
    try:
        frame = pl.read_csv(
            data,
            infer_schema=False,
            separator=separator,
            truncate_ragged_lines=True,
            raise_if_empty=False,
        )
    except Exception as exc:  # polars raises ComputeError and friends on malformed text
        problems.add("corrupt_file", f"cannot be parsed as CSV ({exc})", _REEXPORT)
        return None
    if decimal == ",":
        frame = frame.with_columns(pl.all().str.replace(",", ".", literal=True))
    side = sidecar_path(path)
    origin = f"sidecar {side.name}"
    metadata, reason, kind = None, None, "missing_metadata"
    try:
        side_text = read_regular(side)
    except FileNotFoundError:
        reason, kind = f"the CSV has no sidecar {side.name}", "missing_sidecar"
    except NotAFileError as exc:
        problems.add("bad_sidecar", f"sidecar {exc}", NOT_A_FILE_FIX)
        reason = f"{origin} cannot be read"
    except OSError as exc:
        problems.add(
            "bad_sidecar", f"{origin} cannot be read: {exc.strerror}", "check its permissions"
        )
        reason = f"{origin} cannot be read"
    else:
        metadata = _parse_metadata(side_text, origin, problems)
        if metadata is None:
            reason = f"{origin} is unusable"
    return RawRecording(frame, metadata, origin, reason, kind, csv=True)


#: A file name that is not UTF-8 (a Latin-1 share, say): results and ledgers store names
#: as UTF-8 text, so such a file is refused with what to do.
BAD_NAME_TEXT = "the file name is not valid UTF-8 (shown with its odd bytes escaped)"
BAD_NAME_FIX = "rename it to a UTF-8 name (e.g. `convmv -f latin1 -t utf-8 --notest FILE`)"


#: What a path named like a weld file is when it is no regular file, by its ``stat`` mode.
_NOT_FILES = (
    (stat.S_ISFIFO, "named pipe (FIFO)"),
    (stat.S_ISCHR, "character device"),
    (stat.S_ISBLK, "block device"),
    (stat.S_ISSOCK, "socket"),
)
NOT_A_FILE_FIX = "remove it or export the weld again"


class NotAFileError(OSError):
    """A path that is neither a regular file nor a folder; it was not opened (opening a named
    pipe waits for a writer, so a night would hang on it)."""


def check_regular(path: str | Path) -> None:
    """Raise :class:`NotAFileError` when ``path`` is there but is no regular file or folder,
    from ``stat`` alone; a path that cannot be stat'ed is left to the caller's open."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return
    if stat.S_ISREG(mode) or stat.S_ISDIR(mode):
        return
    kind = next((kind for test, kind in _NOT_FILES if test(mode)), "special file")
    name = utf8_path(os.path.basename(os.fspath(path)))
    raise NotAFileError(f"{name} is a {kind}, not a regular file; it was not opened")


def read_regular(path: Path) -> bytes:
    """The bytes of ``path``, refused unopened (:class:`NotAFileError`) when it is no
    regular file."""
    check_regular(path)
    return path.read_bytes()


def utf8_path(path: str) -> str:
    """``path`` as valid UTF-8 text: the bytes of a name that is not UTF-8 (which Python
    keeps as lone surrogates) escaped as ``\\xNN``; any other path unchanged."""
    return path.encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace")


def _unreadable(exc: OSError) -> tuple[str, str, str]:
    """(kind, message, fix) of a file the system would not open: ``unreadable_file`` for
    missing permission (nothing wrong with the file itself), else ``corrupt_file``."""
    if isinstance(exc, PermissionError):
        return (
            "unreadable_file",
            f"cannot be read: {exc.strerror}",
            "give the user who runs lfwbatch read access to the file",
        )
    return (
        "corrupt_file",
        f"cannot be read: {exc.strerror or exc}",
        "check the path and permissions",
    )


def load_raw(
    path: Path,
    problems: Problems,
    separator: str = ",",
    decimal: str = ".",
    dialect_set: bool = False,
) -> RawRecording | None:
    """The stored columns and metadata of ``path``, or None when the file cannot be read
    (every reason added to ``problems``). A CSV is read with ``separator`` and ``decimal``
    (a channel map's, when ``dialect_set``); a CSV in another dialect (semicolons, decimal
    commas) is one ``csv_dialect`` error naming the dialect found and the channel-map keys
    that read it."""
    if utf8_path(str(path)) != str(path):
        problems.add("bad_file_name", BAD_NAME_TEXT, BAD_NAME_FIX)
        return None
    try:
        check_regular(path)
        size = path.stat().st_size
    except NotAFileError as exc:
        problems.add("not_a_file", str(exc), NOT_A_FILE_FIX)
        return None
    except OSError as exc:
        problems.add(*_unreadable(exc))
        return None
    if size == 0:
        problems.add("empty_file", "the file is empty (0 bytes)", _REEXPORT)
        return None
    try:
        raw = (
            _read_csv(path, separator, decimal, dialect_set, problems)
            if is_csv(path)
            else _read_parquet(path, problems)
        )
    except OSError as exc:
        problems.add(*_unreadable(exc))
        return None
    if raw is not None and raw.frame.height == 0:
        problems.add("empty_file", "the file has columns but no samples", _REEXPORT)
        return None
    return raw
