"""The results store: atomic writes, Parquet/JSON, safe names, Hive partitions."""

from __future__ import annotations

import json
import string
from datetime import date, datetime
from pathlib import Path
from urllib.parse import unquote

import polars as pl
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import given
from hypothesis import strategies as st

from lfwbatch.errors import LfwError
from lfwbatch.io import store


def test_atomic_write_replaces_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "deep" / "a.txt"
    store.atomic_write_text(target, "one")
    store.atomic_write_text(target, "two")
    assert target.read_text() == "two"
    assert [p.name for p in target.parent.iterdir()] == ["a.txt"]


def test_failed_write_keeps_the_old_file(tmp_path):
    target = tmp_path / "a.bin"
    store.atomic_write_bytes(target, b"old")
    with pytest.raises(RuntimeError), store.atomic_path(target) as tmp:
        tmp.write_bytes(b"half")
        raise RuntimeError("disk full")
    assert target.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["a.bin"]


def test_check_writable_makes_the_folder_and_names_a_bad_one(tmp_path):
    folder = store.check_writable(tmp_path / "a" / "b", "--out")
    assert folder.is_dir() and list(folder.iterdir()) == []  # the probe is gone
    (tmp_path / "file").write_text("x")
    with pytest.raises(LfwError, match=r"--out: .*file is a file, not a folder: give another"):
        store.check_writable(tmp_path / "file", "--out")
    with pytest.raises(LfwError, match=r"--report: cannot write into the folder .*file/sub"):
        store.check_writable(tmp_path / "file" / "sub", "--report")


def test_write_parquet_from_polars_and_arrow_with_metadata(tmp_path):
    frame = pl.DataFrame({"weld_id": ["a", "b"], "nrmse": [0.1, 0.2]})
    p1 = store.write_parquet(frame, tmp_path / "x.parquet", {"lfw_results": "1"})
    p2 = store.write_parquet(frame.to_arrow(), tmp_path / "y.parquet")
    assert pl.read_parquet(p1).equals(frame) and pl.read_parquet(p2).equals(frame)
    assert pq.read_schema(p1).metadata[b"lfw_results"] == b"1"
    assert pq.ParquetFile(p1).metadata.row_group(0).column(0).compression == "ZSTD"
    assert isinstance(pq.read_table(p2), pa.Table)


def test_write_json_is_strict(tmp_path):
    path = store.write_json({"b": 1, "a": [1.5]}, tmp_path / "r.json", sort_keys=True)
    assert json.loads(path.read_text()) == {"a": [1.5], "b": 1}
    with pytest.raises(LfwError, match="cannot write .* as JSON"):
        store.write_json({"x": float("nan")}, tmp_path / "bad.json")
    assert not (tmp_path / "bad.json").exists()


@pytest.mark.parametrize(
    ("weld_id", "name"),
    [
        ("lf60-01_2024.05.06-0001", "lf60-01_2024.05.06-0001"),
        ("a/b", "a%2Fb"),
        ("..", "%2E%2E"),
        (".hidden", "%2Ehidden"),
        ("a b\tc", "a%20b%09c"),
        ("CON", "%43ON"),
        ("nul.txt", "%6Eul.txt"),
        ("Schweiß", "Schwei%C3%9F"),
        ("x=1", "x%3D1"),
    ],
)
def test_safe_name_examples(weld_id, name):
    assert store.safe_name(weld_id) == name
    assert unquote(name) == weld_id


@given(st.text(min_size=1, max_size=80))
def test_safe_name_is_a_plain_reversible_file_name(weld_id):
    name = store.safe_name(weld_id)
    assert set(name) <= set(string.ascii_letters + string.digits + "-_.%~")
    assert name not in (".", "..") and not name.startswith(".") and not name.endswith(".")
    assert len(name) <= store.MAX_NAME_LENGTH
    if "~" in name:  # cut: ends in '~' and 16 hex digits of the id's hash ('~' is else encoded)
        assert name[-17] == "~" and set(name[-16:]) <= set(string.hexdigits)
    else:
        assert unquote(name) == weld_id
    assert store.safe_name(weld_id) == name


def test_long_ids_are_cut_with_a_hash():
    a, b = "w" * 300 + "1", "w" * 300 + "2"
    assert len(store.safe_name(a)) <= store.MAX_NAME_LENGTH
    assert store.safe_name(a) != store.safe_name(b)
    assert len(store.safe_name("é" * 150)) <= store.MAX_NAME_LENGTH


def test_safe_name_refuses_empty():
    with pytest.raises(LfwError, match="non-empty string"):
        store.safe_name("")


@pytest.mark.parametrize(
    ("weld_id", "reason"),
    [("a/b", "path separator '/'"), ("a\\b", "path separator"), ("x..y", "'..'"),
     ("a\x00", "control character U+0000"), ("a\nb", "U+000A"), (" ", "empty"), (3, "not a string")],
)  # fmt: skip
def test_unsafe_weld_ids_are_named(weld_id, reason):
    assert reason in store.unsafe_weld_id_reason(weld_id)


def test_ordinary_weld_ids_are_safe():
    assert store.unsafe_weld_id_reason("lf60-01-20240506-a3f9") is None


def test_partition_dir_is_hive_style():
    root = Path("out")
    assert store.partition_dir(root, component="blisk-a", date=date(2024, 5, 6)) == Path(
        "out/component=blisk-a/date=2024-05-06"
    )
    assert store.partition_dir(root, date=datetime(2024, 5, 6, 23, 0)) == Path(
        "out/date=2024-05-06"
    )
    assert store.partition_dir(root, component="a/b") == Path("out/component=a%2Fb")
    with pytest.raises(LfwError, match="must be an identifier"):
        store.partition_dir(root, **{"bad key": "x"})


def test_weld_file_is_deterministic(weld):
    path = store.weld_file("res", weld)
    assert path == Path("res/component=blisk-a/date=2024-05-06/lf60-01-20240506-0001.parquet")
    assert store.weld_file("res", weld, ".json").suffix == ".json"


def test_hive_layout_reads_back_with_polars(tmp_path, weld):
    frame = pl.DataFrame({"weld_id": [weld.weld_id], "value": [1.0]})
    store.write_parquet(frame, store.weld_file(tmp_path, weld))
    back = pl.read_parquet(tmp_path / "**/*.parquet", hive_partitioning=True)
    assert back["component"].to_list() == ["blisk-a"]
    assert back["value"].to_list() == [1.0]
