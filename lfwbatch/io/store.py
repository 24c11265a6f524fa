"""The results store: the one module that decides how lfwbatch writes files.

Every file is written atomically: into a hidden temporary file in the destination folder,
flushed and fsynced, then renamed over the final name with :func:`os.replace` (and the folder
fsynced), so a half-written file is never visible under its final name. Tables are Parquet
written with pyarrow; small documents are JSON; nothing is ever pickled.

Results are laid out Hive-style, ``ROOT/component=X/date=YYYY-MM-DD/NAME.parquet``
(:func:`partition_dir`, :func:`weld_file`), with file names derived from weld ids by
:func:`safe_name`, so a rerun overwrites the same file instead of adding a second.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import string
import threading
import unicodedata
from collections.abc import Iterator, Mapping
from datetime import date, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pyarrow as pa
import pyarrow.parquet as pq

from lfwbatch.errors import LfwError, WriteError

if TYPE_CHECKING:
    import polars as pl

    from lfwbatch.io.weld import Weld

#: Characters kept as they are in file names; everything else is %-encoded (UTF-8 bytes).
SAFE_CHARACTERS = frozenset(string.ascii_letters + string.digits + "-_.")
#: Longest file-name stem [characters]; longer ids are cut and end in a hash of the id.
MAX_NAME_LENGTH = 200
_WINDOWS_RESERVED = frozenset(
    {"CON", "PRN", "AUX", "NUL"}
    | {f"COM{i}" for i in range(1, 10)}
    | {f"LPT{i}" for i in range(1, 10)}
)
#: Parquet compression of every table the store writes.
PARQUET_COMPRESSION = "zstd"


# ----------------------------------------------------------------------------- names
def unsafe_weld_id_reason(weld_id: object) -> str | None:
    """Why ``weld_id`` must be refused as a weld id (path separator, '..', control
    character, empty or not a string), or None when it is acceptable."""
    if not isinstance(weld_id, str):
        return f"it is a {type(weld_id).__name__}, not a string"
    if weld_id.strip() == "":
        return "it is empty"
    for sep in ("/", "\\"):
        if sep in weld_id:
            return f"it contains the path separator {sep!r}"
    if ".." in weld_id:
        return "it contains '..'"
    for ch in weld_id:
        if unicodedata.category(ch) in ("Cc", "Cf", "Zl", "Zp"):
            return f"it contains the control character U+{ord(ch):04X}"
    return None


def safe_name(weld_id: str) -> str:
    """A deterministic file-name stem for ``weld_id``.

    Letters, digits, ``-``, ``_`` and ``.`` are kept; every other character is %-encoded as
    its UTF-8 bytes (``a/b`` → ``a%2Fb``), and so are a leading or trailing ``.`` and the first
    letter of a Windows device name, so the result never is ``.``, ``..``, a path or a device.
    ``urllib.parse.unquote`` reverses it, except for ids longer than
    :data:`MAX_NAME_LENGTH`, which are cut and end in ``~`` and a hash of the full id.
    """
    if not isinstance(weld_id, str) or weld_id == "":
        raise LfwError(
            f"weld id {weld_id!r} cannot become a file name: it must be a non-empty string"
        )
    chars = []
    last = len(weld_id) - 1
    for i, ch in enumerate(weld_id):
        keep = ch in SAFE_CHARACTERS and not (ch == "." and i in (0, last))
        chars.append(ch if keep else "".join(f"%{b:02X}" for b in ch.encode("utf-8")))
    if weld_id.split(".")[0].upper() in _WINDOWS_RESERVED:
        chars[0] = f"%{ord(weld_id[0]):02X}"
    name = "".join(chars)
    if len(name) > MAX_NAME_LENGTH:
        digest = hashlib.sha256(weld_id.encode("utf-8")).hexdigest()[:16]
        head = name[: MAX_NAME_LENGTH - 17]
        cut = head.rfind("%", len(head) - 2)  # do not split a %XX escape
        name = (head[:cut] if cut >= 0 else head) + "~" + digest
    return name


def _partition_value(value: str | date | datetime) -> str:
    if isinstance(value, datetime):
        return value.date().isoformat()
    if isinstance(value, date):
        return value.isoformat()
    return safe_name(str(value))


def partition_dir(root: str | Path, **parts: str | date | datetime) -> Path:
    """Hive-style folder ``root/key=value/...`` in the order given.

    Dates become ``YYYY-MM-DD``; other values go through :func:`safe_name`, for example
    ``partition_dir("out", component="blisk-a", date=date(2024, 5, 6))`` is
    ``out/component=blisk-a/date=2024-05-06``. The folder is not created.
    """
    path = Path(root)
    for key, value in parts.items():
        if not key.isidentifier():
            raise LfwError(f"partition key {key!r} must be an identifier (letters, digits, _)")
        path = path / f"{key}={_partition_value(value)}"
    return path


def weld_date(metadata: Mapping[str, Any]) -> date:
    """The date a weld started, in its own UTC offset, from metadata ``started_at``."""
    text = metadata.get("started_at")
    try:
        return datetime.fromisoformat(str(text)).date()
    except ValueError:
        raise LfwError(
            f"metadata started_at {text!r} of weld {metadata.get('weld_id')!r} is not an "
            "ISO 8601 time such as 2024-05-06T08:30:00+02:00"
        ) from None


def weld_partition_dir(root: str | Path, weld: Weld) -> Path:
    """``root/component=C/date=YYYY-MM-DD`` for one weld."""
    return partition_dir(root, component=weld.component, date=weld_date(weld.metadata))


def weld_file(root: str | Path, weld: Weld, suffix: str = ".parquet") -> Path:
    """The deterministic result file of one weld: its partition folder / safe id + suffix."""
    return weld_partition_dir(root, weld) / f"{safe_name(weld.weld_id)}{suffix}"


# ----------------------------------------------------------------------------- atomic writes
def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # not supported on this platform (Windows)
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a hidden temporary path beside ``path``; on success fsync it and rename it over
    ``path``; on failure remove it. Parent folders are created."""
    final = Path(path)
    try:
        final.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise WriteError(f"cannot create folder {final.parent}: {exc.strerror}") from None
    # unique per process and thread (the threading backend writes from several threads)
    tmp = final.with_name(f".{final.name}{TEMP_MARK}{os.getpid()}-{threading.get_ident()}")
    try:
        yield tmp
        with open(tmp, "rb+") as fh:
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, final)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    _fsync_dir(final.parent)


#: Temporary files are ``.NAME.tmp-PID-THREAD`` beside their final name.
TEMP_MARK = ".tmp-"
_TEMP_NAME = re.compile(r"^\..+\.tmp-(\d+)-\d+$")


def temp_owner(path: Path) -> int | None:
    """The pid that wrote the temporary file ``path`` (by its name), or None when the name
    is not one of the store's temporary files."""
    match = _TEMP_NAME.match(path.name)
    return int(match.group(1)) if match else None


def remove_temp_files(root: str | Path, *, before: float | None = None) -> list[Path]:
    """Remove the store's temporary files under ``root`` whose writer is no longer alive on
    this host (a killed run's, or a killed worker's), and, with ``before`` [s, epoch], only
    those last modified before it. Returns the files removed; other files are never touched.
    """
    from lfwbatch.io.lock import pid_alive

    folder = Path(root)
    if not folder.is_dir():
        return []
    removed = []
    for path in folder.rglob(f".*{TEMP_MARK}*"):
        pid = temp_owner(path)
        if pid is None or pid_alive(pid) or not path.is_file():
            continue
        with contextlib.suppress(OSError):
            if before is None or path.stat().st_mtime < before:
                path.unlink()
                removed.append(path)
    return removed


def check_writable(folder: str | Path, option: str) -> Path:
    """Create ``folder`` and write a temporary file into it, or raise a WriteError saying
    which folder and what to do (``option``: the option that named it); before a long run
    that writes there only at its end. Returns the folder."""
    path = Path(folder)
    if path.exists() and not path.is_dir():
        raise WriteError(f"{option}: {path} is a file, not a folder: give another {option}")
    probe = path / f".write-check{TEMP_MARK}{os.getpid()}-{threading.get_ident()}"
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe.touch()
        probe.unlink()
    except OSError as exc:
        raise WriteError(
            f"{option}: cannot write into the folder {path}: {exc.strerror or exc}; give "
            f"another {option} or make the folder writable"
        ) from None
    return path


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path."""
    try:
        with atomic_path(path) as tmp:
            tmp.write_bytes(data)
    except OSError as exc:
        raise WriteError(f"cannot write {path}: {exc.strerror or exc}") from None
    return Path(path)


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically; returns the path."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def write_json(obj: Any, path: str | Path, *, sort_keys: bool = False) -> Path:
    """Write ``obj`` as indented JSON (strict: NaN and infinity are refused), atomically."""
    try:
        text = json.dumps(obj, indent=2, sort_keys=sort_keys, allow_nan=False, ensure_ascii=False)
    except (TypeError, ValueError) as exc:
        raise LfwError(f"cannot write {path} as JSON: {exc}") from None
    return atomic_write_text(path, text + "\n")


def write_parquet(
    table: pa.Table | pl.DataFrame,
    path: str | Path,
    metadata: Mapping[str, str] | None = None,
) -> Path:
    """Write a pyarrow table or polars frame as Parquet (zstd), atomically.

    ``metadata`` entries are added to the file's schema metadata (string keys and values).
    A polars frame without them is written by polars (a third faster than through pyarrow
    for the nightly run's one-weld tables); everything else by pyarrow.
    """
    if not isinstance(table, pa.Table) and not metadata:
        import polars as pl  # loaded already: the frame is one

        try:
            with atomic_path(path) as tmp:
                table.write_parquet(tmp, compression=PARQUET_COMPRESSION)
        except (OSError, pl.exceptions.PolarsError) as exc:
            raise WriteError(f"cannot write Parquet file {path}: {exc}") from None
        return Path(path)
    if not isinstance(table, pa.Table):
        table = table.to_arrow()
    if metadata:
        merged = dict(table.schema.metadata or {})
        merged.update({k.encode(): v.encode() for k, v in metadata.items()})
        table = table.replace_schema_metadata(merged)
    # dictionary-encoding float signals costs three times the write and saves nothing
    dictionary = [f.name for f in table.schema if not pa.types.is_floating(f.type)]
    try:
        with atomic_path(path) as tmp:
            pq.write_table(table, tmp, compression=PARQUET_COMPRESSION, use_dictionary=dictionary)
    except (OSError, pa.ArrowException) as exc:
        raise WriteError(f"cannot write Parquet file {path}: {exc}") from None
    return Path(path)
