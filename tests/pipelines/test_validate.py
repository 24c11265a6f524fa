"""`lfwbatch validate`: rows per weld x signal x phase, Table-6 summary, HTML report."""

from __future__ import annotations

import json

import polars as pl

from lfwbatch.channels import MODEL_OUTPUTS, OSCILLATION, PHASES
from tests.cli.conftest import invoke
from tests.modelwelds import write_model_welds


def test_validate_on_model_recordings(tmp_path):
    write_model_welds(tmp_path / "welds", 2)
    out = tmp_path / "out"
    code, stdout, _ = invoke(["validate", tmp_path / "welds", "--out", out, "--json"])
    assert code == 0
    summary = json.loads(stdout)
    assert summary["welds"] == 2
    for name in MODEL_OUTPUTS:
        s = summary["signals"][name]
        assert set(s) >= {"nrmse_mean", "nrmse_max", "nrmse_std_mean", "ar_out_of_limits",
                          "pd_out_of_limits"}  # fmt: skip
    # the residual is sensor noise only: position NRMSE far below the thesis's 7 %
    assert summary["signals"]["position_m"]["nrmse_max"] < 0.01
    assert summary["signals"]["position_m"]["ar_out_of_limits"] == 0.0
    table = pl.read_parquet(out / "validation.parquet")
    assert set(table["phase"]) == {*PHASES, OSCILLATION}
    assert table.filter(pl.col("phase") == OSCILLATION).height == 2 * len(set(table["signal"]))
    assert {"component", "weld_kind", "frequency_actual_hz"} <= set(table.columns)
    html = (out / "validation.html").read_text()
    assert "position_m" in html and "<img" in html
    # second run reuses the stored simulations
    sim = pl.read_parquet(out / "simulation_summary.parquet")
    assert set(sim["status"]) == {"ok"}
    invoke(["validate", tmp_path / "welds", "--out", out, "--json"])
    assert set(pl.read_parquet(out / "simulation_summary.parquet")["status"]) == {"cached"}
