"""The state folder's results tables, read through one cache file per partition.

Each weld writes its own part file (``results/TABLE/component=C/date=D/WELD-SHA.parquet``),
so a table of a year's welds is tens of thousands of files, and the morning page and the
prediction read three tables every night that has new welds: on 10,400 welds' results
(31,200 part files) they took 9-11 s, growing with the archive, though a night touches
only the partitions of its own welds; 6.1-6.6 s through these caches, most of it the
valve-wear fit itself (docs/nightly.md).

:func:`read_table` therefore reads a partition's parts once into
``cache/TABLE/component=C/date=D.parquet`` and takes the cache while the partition's parts
are the same files (names, sizes and mtimes, hashed into the cache's schema metadata);
a partition that gained, lost or rewrote a part is read again. The cache is derived state:
written atomically, never the only copy, rebuilt when stale or missing, so deleting
``cache/`` loses nothing. Its rows are those of reading the parts in path order, so a table
is the same with or without it (``tests/nightly/test_tables.py``).
"""

from __future__ import annotations

import hashlib
from datetime import date, timedelta
from pathlib import Path

import polars as pl
import pyarrow.parquet as pq

from lfwbatch.io.store import write_parquet
from lfwbatch.nightly.weld import RESULTS_DIR

CACHE_DIR = "cache"
#: The cache file's schema metadata key holding its partition's parts signature.
PARTS_KEY = "lfwbatch.parts_sha256"


def read_table(state: str | Path, name: str, since: date | None = None) -> pl.DataFrame:
    """A results table (every weld's part file), empty when it has none; with ``since``,
    only the welds dated that day or later."""
    state = Path(state)
    folders = _folders(state, name)
    if since is not None:
        folders = [f for f in folders if _day(f) >= since]
    frames = [
        frame
        for folder in folders
        if (frame := _partition(folder, state / CACHE_DIR / name)) is not None
    ]
    return pl.concat(frames, how="vertical") if frames else pl.DataFrame()


def day_window(
    state: str | Path, name: str, days: int, today: date | None = None
) -> tuple[date, date] | None:
    """(first, last) day of the ``days`` days before the newest weld date of a results
    table on or before ``today`` (archives are often replayed late, and a recorder with a
    wrong clock dates its welds in the future); ``today`` without such welds; None without
    welds."""
    dates = [_day(f) for f in _folders(Path(state), name)]
    if not dates:
        return None
    last = max((d for d in dates if today is None or d <= today), default=today)
    return last - timedelta(days=days), last


def _folders(state: Path, name: str) -> list[Path]:
    return sorted((state / RESULTS_DIR / name).glob("component=*/date=*"))


def _day(folder: Path) -> date:
    return date.fromisoformat(folder.name.removeprefix("date="))


def _partition(folder: Path, cache_root: Path) -> pl.DataFrame | None:
    """The rows of one partition folder's parts (None without any), from its cache file
    when that was made from these very parts."""
    parts = sorted(p for p in folder.glob("*.parquet") if not p.name.startswith("."))
    if not parts:
        return None
    signature = _signature(parts)
    cache = cache_root / folder.parent.name / f"{folder.name}.parquet"
    if _cached_signature(cache) == signature:
        return pl.read_parquet(cache)
    frame = pl.read_parquet([str(p) for p in parts], hive_partitioning=False)
    write_parquet(frame.to_arrow(), cache, metadata={PARTS_KEY: signature})
    return frame


def _signature(parts: list[Path]) -> str:
    """sha256 [hex] of the parts' names, sizes and mtimes [ns], in order."""
    h = hashlib.sha256()
    for p in parts:
        st = p.stat()
        h.update(f"{p.name}\0{st.st_size}\0{st.st_mtime_ns}\n".encode())
    return h.hexdigest()


def _cached_signature(cache: Path) -> str | None:
    """The parts signature a cache file was made from (None: no readable cache)."""
    try:
        meta = pq.read_schema(cache).metadata or {}
    except (OSError, ValueError):
        return None
    value = meta.get(PARTS_KEY.encode())
    return value.decode() if value is not None else None
