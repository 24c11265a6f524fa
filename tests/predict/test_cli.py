"""The ``lfwbatch predict`` contract: files, columns, --json fields, statuses, exit codes."""

from __future__ import annotations

import json

import polars as pl
import pytest
from scipy.stats import spearmanr

from lfwbatch.predict.machine import DRIFT_LIMIT

from .conftest import STEADY_WELDS, WEAR_WELDS, drift_values

COLUMNS = ["machine_id", "weld_id", "weld_index", "started_at", "component", "blisk_serial",
           "flow_diff_mean_l_min", "flow_diff_rms_l_min", "trend_l_min"]  # fmt: skip
FIELDS = ["machine_id", "status", "limit", "latest", "forecast_weld", "forecast_interval",
          "forecast_date", "message", "baseline_trending", "baseline_drift"]  # fmt: skip


def test_predict_writes_its_files_and_json(predicted):
    code, stdout, stderr, out = predicted
    assert code == 0, stderr
    for name in ("flow_difference.parquet", "flow_difference_blisks.parquet", "predict.json",
                 "predict.html"):  # fmt: skip
        assert (out / name).is_file(), name
    doc = json.loads(stdout)
    assert doc == json.loads((out / "predict.json").read_text())
    assert [m["machine_id"] for m in doc["machines"]] == ["M-STEADY", "M-WEAR"]
    for m in doc["machines"]:
        assert list(m) == FIELDS
        assert m["status"] in ("ok", "warning", "out_of_limit")
        assert len(m["forecast_interval"]) == 2


def test_one_row_per_weld_in_time_order_and_the_unusable_weld_listed(predicted):
    _, _, stderr, out = predicted
    welds = pl.read_parquet(out / "flow_difference.parquet")
    assert welds.columns[: len(COLUMNS)] == COLUMNS
    assert welds.height == WEAR_WELDS + STEADY_WELDS + 1
    wear = welds.filter(pl.col("machine_id") == "M-WEAR").sort("weld_index")
    assert wear["weld_index"].to_list() == list(range(WEAR_WELDS + 1))
    assert wear["started_at"].to_list() == sorted(wear["started_at"].to_list())
    bad = welds.filter(pl.col("status") != "ok")
    assert bad.height == 1
    row = bad.row(0, named=True)
    assert row["status"] == "no_spool_positions" and "valve_b_spool_m" in row["reason"]
    assert row["weld_id"] == f"M-WEAR-{WEAR_WELDS:03d}" and row["flow_diff_rms_l_min"] is None
    assert "no_spool_positions" in stderr and "no-spool.parquet" in stderr


def test_the_flow_difference_follows_the_spool_drift(predicted):
    out = predicted[3]
    wear = pl.read_parquet(out / "flow_difference.parquet").filter(
        (pl.col("machine_id") == "M-WEAR") & (pl.col("status") == "ok")
    ).sort("weld_index")  # fmt: skip
    rms = wear["flow_diff_rms_l_min"].to_numpy()
    drift = drift_values()
    assert spearmanr(rms[24:], drift[24:]).correlation > 0.95
    steady = pl.read_parquet(out / "flow_difference.parquet").filter(
        pl.col("machine_id") == "M-STEADY"
    )  # fmt: skip
    assert abs(steady["trend_l_min"].drop_nulls().to_numpy()).max() < 0.2 * rms[-1]


def test_statuses_drift_is_flagged_and_the_steady_machine_is_ok(predicted):
    doc = json.loads(predicted[1])
    by = {m["machine_id"]: m for m in doc["machines"]}
    assert by["M-STEADY"]["status"] == "ok"
    # both baselines are flat (M-WEAR's drift starts after its 24 baseline welds)
    assert not any(m["baseline_trending"] for m in doc["machines"])
    assert all(0 <= m["baseline_drift"] < DRIFT_LIMIT / 2 for m in doc["machines"])
    assert by["M-WEAR"]["status"] in ("warning", "out_of_limit")
    assert by["M-WEAR"]["latest"] > by["M-WEAR"]["limit"] or by["M-WEAR"]["forecast_weld"]


def test_per_blisk_table(predicted):
    blisks = pl.read_parquet(predicted[3] / "flow_difference_blisks.parquet")
    wear = blisks.filter(pl.col("machine_id") == "M-WEAR").sort("first_weld_index")
    assert wear["welds"].sum() == WEAR_WELDS + 1
    # the last blisk holds only the weld without spool positions: no trend
    assert wear["usable_welds"].to_list()[-1] == 0 and wear["trend_l_min"].to_list()[-1] is None
    trend = wear["trend_l_min"].drop_nulls().to_list()
    assert trend[-1] > trend[0]


def test_a_site_limit_above_everything_is_ok_and_a_low_one_out_of_limit(archive, tmp_path, invoke):
    code, stdout, _ = invoke(["predict", archive, "--out", tmp_path / "a", "--limit", "1000",
                              "--baseline-welds", "24", "--json", "--machine-id", "M-WEAR"])  # fmt: skip
    assert code == 0
    (m,) = json.loads(stdout)["machines"]
    assert m["limit"] == 1000 and m["status"] == "ok"
    code, stdout, _ = invoke(["predict", archive, "--out", tmp_path / "b", "--limit", "0.001",
                              "--baseline-welds", "24", "--json", "--machine-id", "M-WEAR"])  # fmt: skip
    (m,) = json.loads(stdout)["machines"]
    assert m["status"] == "out_of_limit" and m["message"].startswith("Out of limit")


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--limit", "-1"], "positive number of l/min"),
        (["--horizon", "soon"], "--horizon"),
        (["--machine-id", "NOPE"], "no weld of that machine"),
        (["--baseline-welds", "1"], "--baseline-welds"),
    ],
)
def test_bad_options_exit_2_with_a_message(archive, tmp_path, invoke, extra, message):
    code, _, stderr = invoke(["predict", archive, "--out", tmp_path, *extra])
    assert code == 2
    assert message in stderr and "Traceback" not in stderr


def test_bad_inputs_exit_2(archive, tmp_path, invoke):
    code, _, stderr = invoke(["predict", tmp_path / "missing", "--out", tmp_path / "o"])
    assert code == 2 and "no such file or folder" in stderr
    log = tmp_path / "services.csv"
    log.write_text("machine_id,date,note\nM-WEAR,someday,x\n")
    code, _, stderr = invoke(["predict", archive, "--out", tmp_path / "o", "--service-log", log])
    assert code == 2 and "line 2: date 'someday'" in stderr
    code, _, stderr = invoke(["predict", archive / "no-spool.parquet", "--out", tmp_path / "o"])
    assert code == 2 and "none of the 1 weld(s) could be used" in stderr


def test_a_service_log_naming_another_machine_is_a_warning(archive, tmp_path, invoke):
    log = tmp_path / "services.csv"
    log.write_text("machine_id,date,note\nLF60-9,2024-01-01,new valve\n")
    code, _, stderr = invoke(
        [
            "predict",
            archive,
            "--out",
            tmp_path / "o",
            "--service-log",
            log,
            "--machine-id",
            "M-WEAR",
        ]
    )
    assert code == 0 and "names machine LF60-9, which none of these welds is from" in stderr


def test_results_do_not_depend_on_jobs(archive, predicted, tmp_path, invoke):
    code, stdout, _ = invoke(["predict", archive, "--out", tmp_path, "--baseline-welds", "24",
                              "--json", "--jobs", "1"])  # fmt: skip
    assert code == 0 and stdout == predicted[1]
    a = pl.read_parquet(tmp_path / "flow_difference.parquet")
    b = pl.read_parquet(predicted[3] / "flow_difference.parquet")
    assert a.equals(b)
