"""One machine's prediction on constructed weld rows: statuses, messages, the service
restart, the limit's sources, the horizon and the service log."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

import numpy as np
import pytest

from lfwbatch.errors import LfwError
from lfwbatch.predict.machine import Horizon, LimitSpec, PredictSettings, predict_machine
from lfwbatch.predict.service import Service, read_service_log

START = datetime(2024, 3, 4, 6, 0, tzinfo=UTC)


def rows(values, per_day=24, machine_id="M1"):
    """Weld rows with RMS ``values``, ``per_day`` welds a day from START."""
    out = []
    for i, v in enumerate(values):
        at = START + timedelta(days=i // per_day, minutes=20 * (i % per_day))
        out.append({"machine_id": machine_id, "weld_id": f"W{i:04d}",
                    "started_at": at.isoformat(), "status": "ok",
                    "flow_diff_inphase_l_min": float(v), "flow_diff_quadrature_l_min": 0.0,
                    "blisk_serial": f"B{i // 24}"})  # fmt: skip
    return out


def growth(n, rate=0.01, offset=1.3, sigma=0.02, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n)
    return offset + rate * np.clip(t - 48, 0, None) + rng.normal(0, sigma, n)


def test_a_growing_trend_warns_with_the_notification_in_words():
    # 0.01 l/min per weld after the baseline: reaches 2.0 above it at weld 248
    r = rows(growth(200))
    p = predict_machine("M1", r, settings=PredictSettings(limit=LimitSpec(2.0, "--limit")))
    assert p.status == "warning"
    assert p.forecast_weld == pytest.approx(248, abs=8)
    low, high = p.forecast_interval
    assert low <= p.forecast_weld <= high
    ahead = p.forecast_weld - 199
    assert p.message.startswith(
        f"Valve A/B flow difference will reach its limit in about {ahead} welds (between "
    )
    assert p.message.endswith(f"around {p.forecast_date}; plan a valve service")
    # 24 welds a day: about two days after the last weld (day 8)
    assert p.forecast_date == (START + timedelta(days=8 + ahead / 24)).date().isoformat()
    assert [w["weld_index"] for w in p.welds] == list(range(200))


def test_over_the_limit_is_out_of_limit_with_the_thesis_notification():
    r = rows(growth(300))
    p = predict_machine("M1", r, settings=PredictSettings(limit=LimitSpec(1.0, "--limit")))
    assert p.status == "out_of_limit"
    assert p.latest >= 1.0
    assert "Out of limit" in p.message and "notify the mechanical engineer" in p.message


def test_wear_free_history_stays_ok_with_the_learnt_limit():
    p = predict_machine("M1", rows(growth(400, rate=0.0, seed=3)))
    assert p.status == "ok" and p.limit_source == "healthy history"
    assert p.limit == pytest.approx(10 * 0.02, rel=0.35)  # 10 baseline sigma


def test_no_limit_is_learnt_from_less_than_a_whole_baseline():
    """From a few welds the scatter is no measure (from one it was the 1e-9 floor, and a
    tiny positive trend on a fresh machine read "Out of limit")."""
    for n in (1, 9, 47):
        p = predict_machine("M1", rows(growth(n, seed=n) + np.linspace(0, 1e-3, n)))
        assert p.status == "ok" and p.limit is None, (n, p.limit, p.status)
        assert "a forecast needs at least" in p.message
    assert predict_machine("M1", rows(growth(48, rate=0.0))).limit is not None


def test_far_crossing_is_ok_and_horizon_in_days_brings_it_in():
    # 4 welds a day; reaches 0.8 at weld 448, about 62 days after the last weld (199)
    r = rows(growth(200, rate=0.002), per_day=4)
    settings = PredictSettings(limit=LimitSpec(0.8, "--limit"))
    p = predict_machine("M1", r, settings=settings)
    assert p.status == "ok" and p.forecast_weld == pytest.approx(448, rel=0.1)
    assert "beyond the horizon of 20 % of the history or 30 days" in p.message
    wide = PredictSettings(limit=LimitSpec(0.8, "--limit"), horizon=Horizon.parse("90d"))
    assert predict_machine("M1", r, settings=wide).status == "warning"


def test_a_service_restarts_the_baseline():
    values = np.concatenate(
        [growth(150, seed=1), 0.9 + np.random.default_rng(2).normal(0, 0.02, 100)]
    )
    r = rows(values)
    settings = PredictSettings(limit=LimitSpec(1.5, "--limit"))
    service_at = datetime.fromisoformat(r[150]["started_at"])
    without = predict_machine("M1", r, settings=settings)
    after = predict_machine("M1", r, [Service("M1", service_at, "valves replaced")], settings)
    assert after.segment_start == 150
    assert [w["segment"] for w in after.welds].count(1) == 100
    # the new valves' offset (0.9) is the new baseline: no change after the service
    assert after.baseline.level < 0.03  # the noise floor of the change (0.02 scatter)
    assert abs(after.latest) < 0.05 and after.status == "ok"
    # measured against the old valves' baseline (1.3) the new offset is a change of 0.4
    assert without.latest == pytest.approx(0.4, abs=0.05)
    other = predict_machine("M1", r, [Service("M2", service_at, "")], settings)
    assert other.segment_start == 0  # another machine's service changes nothing


def test_short_history_says_what_it_needs():
    p = predict_machine("M1", rows(growth(30)))
    assert p.status == "ok" and p.forecast_weld is None
    assert "30 usable weld(s) since its first weld; a forecast needs at least 60" in p.message


def test_unusable_welds_keep_their_index_but_not_the_trend():
    r = rows(growth(100))
    r[10] = dict(r[10], status="no_spool_positions", flow_diff_inphase_l_min=None)
    p = predict_machine("M1", r)
    assert p.welds[10]["weld_index"] == 10 and p.welds[10]["status"] == "no_spool_positions"


def test_horizon_and_limit_reject_bad_values():
    assert Horizon.parse("20%,30d") == Horizon(0.2, 30.0, None)
    assert Horizon.parse("50") == Horizon(None, None, 50.0)
    with pytest.raises(LfwError, match="--horizon"):
        Horizon.parse("soon")
    with pytest.raises(LfwError, match="positive number of l/min"):
        LimitSpec(-1.0, "--limit")


def test_service_log_reports_every_bad_line(tmp_path):
    good = tmp_path / "services.csv"
    good.write_text("machine_id,date,note\nM1,2024-03-05,new valves\nM1,2024-01-02T10:00+01:00,x\n")
    s = read_service_log(good)
    assert [x.at.isoformat() for x in s] == [
        "2024-01-02T10:00:00+01:00",
        "2024-03-05T00:00:00+00:00",
    ]
    bad = tmp_path / "bad.csv"
    bad.write_text("machine_id,date,note\nM1,yesterday,x\n,2024-03-05,x\nM1,2024-03-05,x,y\n")
    with pytest.raises(LfwError) as exc:
        read_service_log(bad)
    text = str(exc.value)
    assert "3 problem(s)" in text and "line 2: date 'yesterday'" in text
    assert "line 3: empty machine_id" in text and "line 4:" in text
    header = tmp_path / "header.csv"
    header.write_text("machine,when\nM1,2024-03-05\n")
    with pytest.raises(LfwError, match="header machine_id,date,note"):
        read_service_log(header)


def test_the_sheet_limit_is_read_and_checked(tmp_path):
    from importlib import resources

    from lfwbatch.errors import MachineSheetError
    from lfwbatch.machine import load_machine
    from lfwbatch.predict.sheet import sheet_limit

    assert sheet_limit(load_machine()) is None
    text = resources.files("lfwbatch.machine").joinpath("lf60.toml").read_text("utf-8")
    good = tmp_path / "good.toml"
    good.write_text(
        text + '\n[prediction]\nflow_difference_limit = { value = 1.6, unit = "l/min" }\n'
    )
    assert sheet_limit(load_machine(good)) == 1.6
    bad = tmp_path / "bad.toml"
    bad.write_text(text + '\n[prediction]\nflow_difference_limit = { value = 1.6, unit = "bar" }\n')
    with pytest.raises(MachineSheetError, match="flow_difference_limit"):
        sheet_limit(load_machine(bad))
    odd = tmp_path / "odd.toml"
    odd.write_text(text + '\n[prediction]\nlimit = { value = 1.6, unit = "l/min" }\n')
    with pytest.raises(MachineSheetError, match="unknown key"):
        sheet_limit(load_machine(odd))


def test_a_fit_at_the_limit_at_the_latest_weld_says_now_not_in_0_welds():
    """The fitted curve can reach the limit at the latest weld while the trailing median,
    which the out-of-limit rule reads, lags below it: the warning says service now."""
    from lfwbatch.predict.machine import _message

    text = _message(
        "warning",
        {"ahead": 0, "low": 0, "high": 0, "date": None, "latest": 1.19, "limit": 1.3},
    )
    assert "plan a valve service now" in text and "1.19" in text and "0 welds" not in text
    later = _message(
        "warning",
        {"ahead": 12, "low": 8, "high": 20, "date": "2024-03-01", "latest": 1.0, "limit": 1.3},
    )
    assert "in about 12 welds (between 8 and 20), around 2024-03-01" in later


def test_a_baseline_that_already_trends_gives_no_learnt_limit_and_warns():
    """A valve wearing from the first weld: a limit learnt from those welds is wear (the
    field's wear trend: learnt 4 x the change at the instability, and "ok")."""
    values = 1.3 + 0.01 * np.arange(100) + np.random.default_rng(4).normal(0, 0.02, 100)
    p = predict_machine("M1", rows(values))
    assert p.baseline_trending and p.baseline_drift > 10
    assert p.status == "warning" and p.limit is None and p.forecast_weld is None
    assert "first welds already drift" in p.message and "no healthy limit" in p.message.lower()
    assert "--limit" in p.message and "[prediction]" in p.message and "service log" in p.message
    doc = p.to_json()
    assert doc["baseline_trending"] is True and doc["status"] == "warning"
    assert doc["baseline_drift"] == p.baseline_drift
    # with the site's limit the prediction goes on, saying the baseline is worn
    site = predict_machine("M1", rows(values), settings=PredictSettings(limit=LimitSpec(0.9)))
    assert site.limit == 0.9 and site.baseline_trending
    assert site.status in ("warning", "out_of_limit") and "worn baseline" in site.message


def test_flat_baselines_are_not_trending():
    """Wear-free histories and wear that starts after the baseline: drift well under the
    threshold (for independent welds its standard deviation is about 0.5 per component)."""
    from lfwbatch.predict.machine import DRIFT_LIMIT

    drifts = [predict_machine("M1", rows(growth(60, rate=0.0, seed=s))).baseline_drift
              for s in range(30)]  # fmt: skip
    assert max(drifts) < DRIFT_LIMIT / 3
    p = predict_machine("M1", rows(growth(200)), settings=PredictSettings(limit=LimitSpec(2.0)))
    assert not p.baseline_trending and p.status == "warning"
    assert p.to_json()["baseline_trending"] is False


def test_an_incomplete_baseline_measures_no_change():
    """Before the baseline is whole there is no healthy reference: ``latest`` is None (it
    read 0, "no change"), and the message says the baseline is not complete."""
    for n in (1, 30, 47):
        p = predict_machine("M1", rows(growth(n, seed=n)))
        assert p.status == "ok" and p.latest is None and p.to_json()["latest"] is None
        assert p.message.startswith("healthy baseline not complete yet, no change measured: ")
        assert p.baseline_drift is None and not p.baseline_trending
    whole = predict_machine("M1", rows(growth(50)))
    assert whole.latest is not None and "not complete" not in whole.message


def test_the_page_says_the_baseline_trends_and_gives_no_learnt_limit(tmp_path):
    import polars as pl

    from lfwbatch.batch.predict import BLISK_SCHEMA, FLOW_SCHEMA, blisk_rows
    from lfwbatch.report.predict import write_predict_report

    values = 1.3 + 0.01 * np.arange(80) + np.random.default_rng(5).normal(0, 0.02, 80)
    p = predict_machine("M1", rows(values))
    welds = pl.DataFrame([{k: r.get(k) for k in FLOW_SCHEMA} for r in p.welds], schema=FLOW_SCHEMA)
    blisks = pl.DataFrame(blisk_rows(p), schema=BLISK_SCHEMA)
    html = write_predict_report([p], welds, blisks, tmp_path / "p.html", PredictSettings())
    text = html.read_text("utf-8")
    assert "first welds already drift" in text and "healthy history" not in text
    assert "none: the baseline trends" in text and "robust scatters (trending" in text
