"""`lfwbatch simulate`: per-weld model files, summary, reuse, failures, determinism."""

from __future__ import annotations

import json

import numpy as np
import polars as pl
import pyarrow.parquet as pq

from lfwbatch.channels import MODEL_OUTPUTS
from tests.cli.conftest import invoke
from tests.modelwelds import write_model_welds


def _model_files(out):
    return sorted((out / "model").rglob("*.parquet"))


def test_simulate_writes_contract_columns_and_a_summary(tmp_path):
    write_model_welds(tmp_path / "welds", 2)
    code, stdout, _ = invoke(["simulate", tmp_path / "welds", "--out", tmp_path / "out", "--json"])
    assert code == 0
    rows = [json.loads(line) for line in stdout.splitlines()]
    assert [r["status"] for r in rows] == ["ok", "ok"]
    files = _model_files(tmp_path / "out")
    assert len(files) == 2 and all("component=blisk-a" in str(f) for f in files)
    table = pq.read_table(files[0])
    assert table.column_names[0] == "time_s"
    assert set(MODEL_OUTPUTS) <= set(table.column_names)
    summary = pl.read_parquet(tmp_path / "out" / "simulation_summary.parquet")
    assert summary.height == 2 and set(summary["status"]) == {"ok"}


def test_trace_driven_model_reproduces_a_recording_made_by_the_model(tmp_path):
    """A recording from the model's set-point run, re-simulated from its own command and
    forge force, matches to far better than the sensor noise (no noise here)."""
    from tests.modelwelds import clean_run

    write_model_welds(tmp_path / "welds", 1, noise=False)
    invoke(["simulate", tmp_path / "welds", "--out", tmp_path / "out"])
    model = pq.read_table(_model_files(tmp_path / "out")[0]).to_pydict()
    _, clean, _ = clean_run()
    for name in ("position_m", "actuator_p1_pa", "servo_drive", "force_n"):
        err = np.sqrt(np.mean((np.asarray(model[name]) - clean[name]) ** 2))
        assert err < 1e-3 * np.std(clean[name]), name


def test_results_are_reused_and_identical_for_any_jobs(tmp_path):
    write_model_welds(tmp_path / "welds", 3)
    assert invoke(["simulate", tmp_path / "welds", "--out", tmp_path / "a", "-j", "1"])[0] == 0
    assert invoke(["simulate", tmp_path / "welds", "--out", tmp_path / "b", "-j", "2"])[0] == 0
    for fa, fb in zip(_model_files(tmp_path / "a"), _model_files(tmp_path / "b"), strict=True):
        assert pq.read_table(fa).equals(pq.read_table(fb))
    code, stdout, _ = invoke(["simulate", tmp_path / "welds", "--out", tmp_path / "a", "--json"])
    assert code == 0
    assert {json.loads(line)["status"] for line in stdout.splitlines()} == {"cached"}


def test_an_unreadable_weld_is_recorded_and_the_batch_goes_on(tmp_path):
    write_model_welds(tmp_path / "welds", 1)
    (tmp_path / "welds" / "broken.parquet").write_bytes(b"not parquet")
    code, stdout, _ = invoke(["simulate", tmp_path / "welds", "--out", tmp_path / "out", "--json"])
    assert code == 2
    rows = {json.loads(line)["status"] for line in stdout.splitlines()}
    assert rows == {"ok", "unreadable"}
    summary = pl.read_parquet(tmp_path / "out" / "simulation_summary.parquet")
    broken = summary.filter(pl.col("status") == "unreadable")
    assert broken.height == 1 and "broken.parquet" in broken["reason"][0]
