"""Random corruptions thrown at the reader: a valid weld or the project's error, nothing else."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np
import polars as pl
import pyarrow.parquet as pq
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lfwbatch.channels import REQUIRED_CHANNELS, REQUIRED_METADATA, TIME
from lfwbatch.errors import LfwError
from lfwbatch.io.check import check_file
from lfwbatch.io.options import ReadOptions
from lfwbatch.io.recording import read_weld, write_weld
from lfwbatch.io.weld import Weld
from tests.weldfactory import Cycle, make_weld

#: A short weld (0.3 s, 615 samples) keeps each example fast.
SHORT = make_weld(cycle=Cycle(0.05, 0.05, 0.05, 0.05, 0.05, 0.05))
COLUMNS = [TIME, *SHORT.channels]


def assert_valid(weld: Weld) -> None:
    """What every weld the reader returns must satisfy."""
    t = weld.time_s
    assert t.dtype == np.float64 and t[0] == 0.0 and np.all(np.diff(t) > 0)
    assert set(REQUIRED_CHANNELS) <= set(weld.channels)
    for x in weld.channels.values():
        assert x.dtype == np.float64 and x.shape == t.shape
        assert not np.isinf(x).any()
    assert set(REQUIRED_METADATA) <= set(weld.metadata)
    assert weld.sample_rate_hz >= 500.0


def read_or_project_error(path: Path, options: ReadOptions | None = None) -> Weld | None:
    try:
        weld = read_weld(path, options)
    except LfwError:
        report = check_file(path, options)  # the checker never raises on a bad file
        assert not report.usable
        return None
    assert_valid(weld)
    return weld


cell_text = st.sampled_from(["abc", "1,5", "--", "0x1F", "true", "1e400", "inf", "NaN", "", " "])


@st.composite
def csv_corruption(draw):
    """A CSV and sidecar of SHORT with random damage (as bytes, written by the test)."""
    frame = pl.DataFrame({TIME: SHORT.time_s, **SHORT.channels})
    cols = list(frame.columns)
    if draw(st.booleans()):
        cols = draw(st.permutations(cols))
    drop = draw(st.lists(st.sampled_from(cols), max_size=3, unique=True))
    frame = frame.select([c for c in cols if c not in drop])
    text_frame = frame.cast(pl.String)
    edits = draw(
        st.lists(
            st.tuples(st.integers(0, frame.height - 1), st.sampled_from(frame.columns), cell_text),
            max_size=4,
        )
    )
    for row, col, value in edits:
        text_frame = text_frame.with_columns(
            pl.when(pl.int_range(pl.len()) == row)
            .then(pl.lit(value))
            .otherwise(pl.col(col))
            .alias(col)
        )
    data = text_frame.write_csv().encode()
    if draw(st.booleans()):
        data = data[: draw(st.integers(0, len(data)))]
    if draw(st.booleans()):
        at = draw(st.integers(0, max(0, len(data) - 1)))
        data = data[:at] + draw(st.binary(min_size=1, max_size=40)) + data[at + 1 :]
    meta = dict(SHORT.metadata)
    for key in draw(st.lists(st.sampled_from(sorted(meta)), max_size=2, unique=True)):
        meta[key] = draw(st.one_of(st.none(), st.text(max_size=5), st.integers(), st.floats()))
    sidecar = draw(st.sampled_from(["ok", "missing", "garbage", "list"]))
    side = {
        "ok": json.dumps(meta).encode(),
        "missing": None,
        "garbage": draw(st.binary(max_size=30)),
        "list": b"[1, 2]",
    }[sidecar]
    return data, side


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(csv_corruption(), st.booleans())
def test_corrupted_csv_gives_a_weld_or_a_project_error(damage, repair):
    data, side = damage
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "w.csv"
        path.write_bytes(data)
        if side is not None:
            path.with_suffix(".json").write_bytes(side)
        read_or_project_error(path, ReadOptions(repair_max_gap_s=0.02 if repair else None))


def test_a_stray_carriage_return_in_the_header_is_a_corrupt_file(tmp_path):
    """Hypothesis found it: a first line holding a bare CR raised the csv module's own
    error (a traceback) instead of the project's."""
    path = tmp_path / "w.csv"
    path.write_bytes(b"\r\xc2\x80ime_s,position_m\n0.0,1.0\n")
    path.with_suffix(".json").write_text(json.dumps({"schema_version": 1}))
    errors = [p for p in check_file(path).problems if p.is_error]
    assert [p.kind for p in errors] == ["corrupt_file"]
    assert "line 1 is not a CSV header" in errors[0].message


@st.composite
def nan_weld(draw):
    """SHORT with random NaN runs and wrongly typed metadata values."""
    channels = {k: v.copy() for k, v in SHORT.channels.items()}
    for _ in range(draw(st.integers(0, 4))):
        name = draw(st.sampled_from(sorted(channels)))
        start = draw(st.integers(0, len(SHORT.time_s) - 1))
        length = draw(st.integers(1, 120))
        channels[name][start : start + length] = np.nan
    return Weld(SHORT.time_s, channels, dict(SHORT.metadata), SHORT.sample_rate_hz)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(nan_weld(), st.sampled_from(["parquet", "csv"]), st.booleans())
def test_nan_runs_give_a_weld_or_a_project_error(weld, fmt, repair):
    with tempfile.TemporaryDirectory() as tmp:
        path = write_weld(weld, Path(tmp) / f"w.{fmt}")
        got = read_or_project_error(path, ReadOptions(repair_max_gap_s=0.02 if repair else None))
        if got is not None and not repair:
            for name, x in weld.channels.items():  # nothing changed without --repair
                np.testing.assert_array_equal(got[name], x)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_corrupted_parquet_gives_a_weld_or_a_project_error(data):
    with tempfile.TemporaryDirectory() as tmp:
        path = write_weld(SHORT, Path(tmp) / "w.parquet")
        raw = path.read_bytes()
        how = data.draw(st.sampled_from(["cut", "garbage", "flip", "empty"]))
        if how == "cut":
            raw = raw[: data.draw(st.integers(0, len(raw) - 1))]
        elif how == "garbage":
            at = data.draw(st.integers(0, len(raw) - 1))
            raw = raw[:at] + data.draw(st.binary(min_size=1, max_size=64)) + raw[at:]
        elif how == "flip":
            at = data.draw(st.integers(0, len(raw) - 1))
            raw = raw[:at] + bytes([raw[at] ^ 0xFF]) + raw[at + 1 :]
        else:
            raw = b""
        path.write_bytes(raw)
        read_or_project_error(path)


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.permutations(COLUMNS))
def test_column_order_does_not_matter(order):
    frame = pl.DataFrame({TIME: SHORT.time_s, **SHORT.channels}).select(order)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "w.csv"
        frame.write_csv(path)
        path.with_suffix(".json").write_text(json.dumps(SHORT.metadata))
        assert read_weld(path).same_as(SHORT)


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.sampled_from(sorted(SHORT.channels)),
    st.sampled_from([pl.String, pl.Boolean, pl.Int64, pl.Float32]),
)
def test_wrong_parquet_types_give_a_weld_or_a_project_error(column, dtype):
    frame = pl.DataFrame({TIME: SHORT.time_s, **SHORT.channels})
    frame = frame.with_columns(pl.col(column).cast(dtype))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "w.parquet"
        table = frame.to_arrow().replace_schema_metadata({"lfw": json.dumps(SHORT.metadata)})
        pq.write_table(table, path)
        got = read_or_project_error(path)
        if dtype in (pl.String, pl.Boolean):
            assert got is None
