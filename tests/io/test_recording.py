"""Reading and writing recordings: both formats, exact contract layout, options on read."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import polars as pl
import pyarrow.parquet as pq
import pytest

from lfwbatch.channels import ALL_CHANNELS, REQUIRED_CHANNELS, REQUIRED_METADATA, TIME
from lfwbatch.errors import LfwError, RecordingError
from lfwbatch.io.options import ReadOptions, read_options
from lfwbatch.io.recording import find_weld_files, load_recording, read_weld, write_weld
from lfwbatch.io.weld import Weld


def test_parquet_and_csv_give_identical_welds(weld, weld_parquet, weld_csv):
    a, b = read_weld(weld_parquet), read_weld(weld_csv)
    # exact (bitwise) equality: CSV floats are written in round-trip form
    assert a.same_as(b)
    assert a.same_as(weld)
    assert a.sample_rate_hz == 2048.0
    assert list(a.channels) == [c for c in ALL_CHANNELS if c in weld.channels]
    assert a.source == str(weld_parquet) and a.processing == ()


def test_parquet_layout_is_exactly_the_contract(weld_parquet, weld):
    table = pq.read_table(weld_parquet)
    assert table.column_names == [TIME, *(c for c in ALL_CHANNELS if c in weld.channels)]
    assert all(str(f.type) == "double" for f in table.schema)
    assert json.loads(table.schema.metadata[b"lfw"]) == weld.metadata
    assert not [p for p in weld_parquet.parent.iterdir() if p.name.startswith(".")]


def test_csv_layout_and_sidecar(weld_csv, weld):
    header = weld_csv.read_text().split("\n", 1)[0].split(",")
    assert header == [TIME, *(c for c in ALL_CHANNELS if c in weld.channels)]
    assert json.loads(weld_csv.with_suffix(".json").read_text()) == weld.metadata


def test_optional_channels_may_be_absent(tmp_path, weld_factory):
    w = weld_factory(upset=False, control_mode=False, optional=False)
    got = read_weld(write_weld(w, tmp_path / "w.parquet"))
    assert set(got.channels) == set(REQUIRED_CHANNELS)


def test_extra_columns_are_ignored(tmp_path, weld, weld_csv):
    frame = pl.read_csv(weld_csv).with_columns(pl.lit(1.0).alias("operator_note"))
    frame.write_csv(weld_csv)
    assert read_weld(weld_csv).same_as(weld)


def test_time_not_starting_at_zero_is_shifted_with_a_warning(tmp_path, weld):
    shifted = Weld(weld.time_s + 5.0, weld.channels, weld.metadata, weld.sample_rate_hz)
    path = write_weld(shifted, tmp_path / "w.parquet")
    got, problems, _ = load_recording(path)
    assert got is not None and got.time_s[0] == 0.0
    assert [p.kind for p in problems.items] == ["time_offset"]
    assert "time:shifted_s=5" in got.processing
    np.testing.assert_allclose(got.time_s, weld.time_s, rtol=0, atol=1e-12)  # [s]


def test_read_error_lists_every_problem(tmp_path, weld):
    channels = dict(weld.channels)
    del channels["force_n"]
    meta = {k: v for k, v in weld.metadata.items() if k != "component"}
    frame = pl.DataFrame({TIME: weld.time_s, **channels})
    path = tmp_path / "w.csv"
    frame.write_csv(path)
    path.with_suffix(".json").write_text(json.dumps(meta))
    with pytest.raises(RecordingError) as exc:
        read_weld(path)
    text = str(exc.value)
    assert "2 problem(s)" in text
    assert "required channel force_n is missing" in text
    assert "required metadata key 'component' is missing from sidecar w.json" in text


def test_metadata_defaults_fill_only_missing_keys(tmp_path, weld):
    frame = pl.DataFrame({TIME: weld.time_s, **weld.channels})
    path = tmp_path / "plant-0042.csv"
    frame.write_csv(path)
    meta = {k: v for k, v in weld.metadata.items() if k in REQUIRED_METADATA and k != "weld_id"}
    opts = read_options(meta=[f"{k}={v}" for k, v in meta.items()] + ["weld_id=W-{stem}"])
    got = read_weld(path, opts)
    assert got.weld_id == "W-plant-0042"
    assert got.metadata["frequency_hz"] == 50.0 and isinstance(got.metadata["schema_version"], int)
    assert got.processing[0].startswith("metadata_defaults:")
    # a file's own metadata wins over a default
    path.with_suffix(".json").write_text(json.dumps(weld.metadata))
    assert read_weld(path, opts).weld_id == weld.weld_id


def test_meta_option_rejects_unknown_keys_and_bad_values():
    with pytest.raises(LfwError, match="unknown metadata key 'colour'"):
        read_options(meta=["colour=red"])
    with pytest.raises(LfwError, match="frequency_hz must be a number"):
        read_options(meta=["frequency_hz=fast"])
    with pytest.raises(LfwError, match="expected KEY=VALUE"):
        read_options(meta=["component"])
    with pytest.raises(LfwError, match="--resample must be a rate of at least 500 Hz"):
        ReadOptions(resample_hz=100.0)


def test_repair_and_resample_are_applied_and_recorded(tmp_path, weld):
    channels = dict(weld.channels)
    for name in ("force_n", "forge_force_n"):
        lost = channels[name].copy()
        lost[1000:1030] = np.nan  # 30 samples = 14.6 ms, shorter than 20 ms
        channels[name] = lost
    path = write_weld(Weld(weld.time_s, channels, weld.metadata, 2048.0), tmp_path / "w.parquet")
    with pytest.raises(RecordingError, match="drives the model"):  # it needs every sample
        read_weld(path)
    got = read_weld(path, read_options(repair=True, resample_hz=1024.0))
    assert got.processing == ("repair:max_gap_s=0.02:filled=30", "resample:rate_hz=1024:from=2048")
    assert got.sample_rate_hz == 1024.0 and got.metadata["sample_rate_hz"] == 1024.0
    np.testing.assert_allclose(np.diff(got.time_s), 1 / 1024, rtol=0, atol=1e-12)  # [s]
    assert not np.isnan(got["forge_force_n"]).any()  # the model's input is filled
    # a measured output's lost samples stay lost (the even ones of 1000..1029 at half rate)
    assert np.isnan(got["force_n"]).sum() == 15
    # the user's file is untouched
    with pytest.raises(RecordingError):
        read_weld(path)


def test_write_refuses_non_contract_welds(tmp_path, weld):
    extra = Weld(weld.time_s, {**weld.channels, "spare": weld.time_s}, weld.metadata, 2048.0)
    with pytest.raises(RecordingError, match="channels outside the contract: spare"):
        write_weld(extra, tmp_path / "a.parquet")
    partial = {k: v for k, v in weld.channels.items() if k != "stroke_m"}
    with pytest.raises(RecordingError, match="no required channel"):
        write_weld(Weld(weld.time_s, partial, weld.metadata, 2048.0), tmp_path / "b.parquet")
    bad_meta = {**weld.metadata, "weld_id": "../up"}
    with pytest.raises(RecordingError, match="weld_id '../up'"):
        write_weld(Weld(weld.time_s, weld.channels, bad_meta, 2048.0), tmp_path / "c.csv")
    assert list(tmp_path.iterdir()) == []


def test_find_weld_files(tmp_path):
    for rel in ("b/2.parquet", "a/1.csv", "a/1.json", "a/.hidden.csv", ".tmp/x.parquet", "c.CSV"):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text("x")
    found = find_weld_files([tmp_path, tmp_path / "a" / "1.csv"])
    assert [p.relative_to(tmp_path).as_posix() for p in found] == [
        "a/1.csv",
        "b/2.parquet",
        "c.CSV",
    ]
    with pytest.raises(RecordingError, match="no such file or folder"):
        find_weld_files([tmp_path / "missing"])
    with pytest.raises(RecordingError, match="not a weld file"):
        find_weld_files([tmp_path / "a" / "1.json"])
    (tmp_path / "empty").mkdir()
    with pytest.raises(RecordingError, match=r"no weld files \(\*.parquet, \*.csv\) under"):
        find_weld_files([tmp_path / "empty"])


def test_reading_is_deterministic_for_rewritten_files(tmp_path, weld):
    first = write_weld(weld, tmp_path / "one.parquet").read_bytes()
    second = write_weld(weld, tmp_path / "one.parquet").read_bytes()
    assert first == second
    assert Path(tmp_path / "one.parquet").exists()
