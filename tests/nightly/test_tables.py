"""The state folder's results tables read through per-partition caches: the same rows as
reading every part file, and a partition read again exactly when its parts changed."""

from __future__ import annotations

import os
from datetime import date
from pathlib import Path

import polars as pl
import pytest

from lfwbatch.nightly.tables import CACHE_DIR, day_window, read_table

TABLE = "validation"


def _part(state: Path, component: str, date: str, weld: str, values: list[float]) -> Path:
    path = state / "results" / TABLE / f"component={component}" / f"date={date}" / f"{weld}.parquet"
    path.parent.mkdir(parents=True, exist_ok=True)
    frame = pl.DataFrame({"weld_id": [weld] * len(values), "nrmse": values})
    frame.write_parquet(path)
    return path


def _every_part(state: Path, since: str = "") -> pl.DataFrame:
    """The table as the parts give it, without any cache: every part file in path order."""
    files = sorted(
        str(p)
        for p in (state / "results" / TABLE).rglob("*.parquet")
        if not p.name.startswith(".") and p.parent.name.removeprefix("date=") >= since
    )
    return pl.read_parquet(files, hive_partitioning=False)


def _cache(state: Path, component: str, date: str) -> Path:
    return state / CACHE_DIR / TABLE / f"component={component}" / f"date={date}.parquet"


@pytest.fixture
def state(tmp_path: Path) -> Path:
    _part(tmp_path, "blisk-a", "2024-02-19", "W1", [0.1, 0.2])
    _part(tmp_path, "blisk-a", "2024-02-19", "W2", [0.3])
    _part(tmp_path, "blisk-a", "2024-03-20", "W3", [0.4, 0.5, 0.6])
    _part(tmp_path, "blisk-b", "2024-02-19", "W4", [0.7])
    return tmp_path


def test_the_table_is_every_part_in_path_order_with_or_without_caches(state):
    assert read_table(state, TABLE).equals(_every_part(state))
    assert _cache(state, "blisk-a", "2024-02-19").exists()
    assert read_table(state, TABLE).equals(_every_part(state))  # now from the caches


def test_only_a_partition_whose_parts_changed_is_read_again(state):
    read_table(state, TABLE)
    kept, touched = _cache(state, "blisk-a", "2024-03-20"), _cache(state, "blisk-a", "2024-02-19")
    os.utime(kept, ns=(1, 1))
    os.utime(touched, ns=(1, 1))
    _part(state, "blisk-a", "2024-02-19", "W5", [0.8])  # a new weld in one partition
    assert read_table(state, TABLE).equals(_every_part(state))
    assert kept.stat().st_mtime_ns == 1  # taken from its cache, not written again
    assert touched.stat().st_mtime_ns != 1
    (state / "results" / TABLE / "component=blisk-a" / "date=2024-02-19" / "W1.parquet").unlink()
    _part(state, "blisk-a", "2024-03-20", "W3", [0.9])  # a part rewritten with other rows
    table = read_table(state, TABLE)
    assert table.equals(_every_part(state))
    assert "W1" not in table["weld_id"] and 0.9 in table["nrmse"]


def test_a_damaged_cache_is_made_again_and_temporary_files_are_not_parts(state):
    read_table(state, TABLE)
    _cache(state, "blisk-b", "2024-02-19").write_bytes(b"not parquet")
    folder = state / "results" / TABLE / "component=blisk-b" / "date=2024-02-19"
    (folder / ".W9.parquet.tmp-1-1").write_bytes(b"half written")
    assert read_table(state, TABLE).equals(_every_part(state))


def test_the_window_ends_at_the_newest_date_not_after_today_and_since_keeps_its_welds(state):
    assert day_window(state, TABLE, 10) == (date(2024, 3, 10), date(2024, 3, 20))
    assert day_window(state, TABLE, 10, date(2024, 3, 1)) == (date(2024, 2, 9), date(2024, 2, 19))
    assert day_window(state, TABLE, 10, date(2024, 1, 1)) == (date(2023, 12, 22), date(2024, 1, 1))
    assert day_window(state, TABLE, 10, date(2025, 1, 1)) == (date(2024, 3, 10), date(2024, 3, 20))
    assert read_table(state, TABLE, since=date(2024, 3, 10)).equals(
        _every_part(state, since="2024-03-10")
    )
    assert day_window(state / "nothing", TABLE, 10) is None
    assert read_table(state / "nothing", TABLE).is_empty()
