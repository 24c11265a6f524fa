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
    # per weld, signal and phase: the measures and the verdicts against the thesis's bands
    assert summary["report"] == str(out / "validation.html") and summary["synthetic_welds"] == 0
    rows = [r for r in summary["rows"] if r["signal"] == "position_m"]
    assert len(rows) == 2 * (len(PHASES) + 1)
    osc = [r for r in rows if r["phase"] == OSCILLATION]
    assert all(r["passed"] and r["ar_within"] and r["nrmse_within_thesis"] for r in osc)
    assert all(r["passed"] is None for r in rows if r["phase"] in ("contact", "forging"))
    assert summary["signals"]["position_m"]["fit_for_limits"] is True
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
    code, stdout, _ = invoke(["validate", tmp_path / "welds", "--out", out])
    assert set(pl.read_parquet(out / "simulation_summary.parquet")["status"]) == {"cached"}
    # off a terminal: a tab-separated table with units in its headers, the report path whole
    lines = stdout.splitlines()
    assert lines[0] == "# validation over 2 welds"
    assert lines[1].split("\t")[:3] == ["signal", "NRMSE mean [%]", "NRMSE max [%]"]
    assert lines[2].split("\t")[0] == "position_m" and lines[2].split("\t")[-1] == "yes"
    assert f"report: {out / 'validation.html'}" in lines
