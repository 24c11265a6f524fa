"""The prediction report in real headless Chromium: no console errors, no requests, every
plot decoded, one row per machine, the notification in words, unusable welds listed."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

import numpy as np
import polars as pl
import pytest

from lfwbatch.batch.predict import BLISK_SCHEMA, FLOW_SCHEMA, blisk_rows, predict_rows
from lfwbatch.predict.machine import LimitSpec, PredictSettings
from lfwbatch.report.browser import inspect_page
from lfwbatch.report.predict import write_predict_report

pytestmark = pytest.mark.browser

TEXT = """(() => ({
  rows: document.getElementById('machines-table').tBodies[0].rows.length,
  text: document.body.innerText,
}))()"""


def _rows(machine_id: str, rate: float, n: int = 160) -> list[dict]:
    rng = np.random.default_rng(len(machine_id))
    start = datetime(2024, 3, 4, 6, tzinfo=UTC)
    out = []
    for i in range(n):
        v = 1.2 + rate * max(i - 48, 0) + rng.normal(0, 0.02)
        out.append({"machine_id": machine_id, "weld_id": f"{machine_id}-{i}",
                    "started_at": (start + timedelta(minutes=40 * i)).isoformat(),
                    "status": "ok", "flow_diff_rms_l_min": v, "flow_diff_mean_l_min": 0.1,
                    "flow_diff_inphase_l_min": v, "flow_diff_quadrature_l_min": 0.0,
                    "blisk_serial": f"{machine_id}-B{i // 24}", "source": f"{machine_id}/{i}"})  # fmt: skip
    out[5] = dict(out[5], status="no_spool_positions", flow_diff_inphase_l_min=None,
                  reason="required channel valve_b_spool_m is missing <b>x</b>")  # fmt: skip
    return out


@pytest.fixture(scope="module")
def predict_report(tmp_path_factory):
    settings = PredictSettings(limit=LimitSpec(2.0, "--limit"))
    machines, _ = predict_rows([*_rows("LF60-W", 0.01), *_rows("LF60-F", 0.0)], settings)
    welds = pl.DataFrame([{k: r.get(k) for k in FLOW_SCHEMA} for m in machines for r in m.welds],
                         schema=FLOW_SCHEMA)  # fmt: skip
    blisks = pl.DataFrame([b for m in machines for b in blisk_rows(m)], schema=BLISK_SCHEMA)
    path = tmp_path_factory.mktemp("predict-report") / "predict.html"
    return write_predict_report(machines, welds, blisks, path, settings), machines


def test_predict_report_renders_in_chromium(chromium, predict_report):
    path, machines = predict_report
    assert {m.status for m in machines} == {"ok", "warning"}
    page = inspect_page(path, width=1300, height=2400, chromium=chromium, evaluate=TEXT)
    plots = 2 * len(machines)  # per machine: per weld with the forecast, per blisk
    assert page.problems(tables={"machines-table": 2}, images=plots) == []
    assert page.images_decoded == plots
    text = page.evaluated["text"]
    assert "Valve A/B flow difference will reach its limit in about" in text
    assert "plan a valve service" in text
    assert "required channel valve_b_spool_m is missing <b>x</b>" in text  # escaped, shown
