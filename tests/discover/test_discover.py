"""Discovery end to end on short synthetic archives (the plant, richer than the model)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from lfwbatch.discover import DiscoverOptions, discover
from lfwbatch.discover.run import UNCALIBRATED_NOTE
from lfwbatch.errors import LfwError
from lfwbatch.machine import load_machine
from lfwbatch.report.discover import write_report
from lfwbatch.sim.value import load_model

FEW = ("supply-pressure-drop", "seal-friction", "sensor-offset")
OPTIONS = DiscoverOptions(calibrate_params=(), candidates=FEW, max_effects=1)


@pytest.fixture(scope="module")
def found(supply_drop, tmp_path_factory):
    out = tmp_path_factory.mktemp("found")
    return discover(supply_drop, out, OPTIONS), out


def test_a_concealed_supply_drop_is_named_and_fitted(found, supply_drop):
    result, out = found
    assert result.findings, "the supply drop was not found"
    f = result.findings[0]
    assert f.effect == "supply-pressure-drop"
    assert f.stability >= 0.8
    # against the plant's truth (only the test reads it): drop = k * (rated flows)^2
    truth = json.loads(
        next((Path(supply_drop[0]).parents[1] / "truth").glob("LF*.json")).read_text()
    )
    k = truth["effects"][0]["parameters"]["supply_drop_pa_s2_m6"]
    m = load_machine()
    rated = sum(m.stage("fourth_stage", v).rated_flow for v in ("valve_a", "valve_b"))
    fitted = f.parameters["supply.supply_pressure_drop"]["value"]
    assert fitted == pytest.approx(k * rated**2, rel=0.25)
    lo, hi = f.parameters["supply.supply_pressure_drop"]["ci95"]
    assert lo < fitted < hi
    worst = max(f.nrmse_before, key=lambda s: f.nrmse_before[s] - f.nrmse_after[s])
    assert f.nrmse_after[worst] < f.nrmse_before[worst]
    # nothing hunts here: compared by spectrum in contact and forging, the same verdict
    doc = result.to_json()["findings"][0]
    assert doc["nrmse_by_spectrum_after"][worst] < doc["nrmse_by_spectrum_before"][worst]
    assert doc["nrmse_by_spectrum_before"][worst] <= f.nrmse_before[worst] * 1.001
    assert any(
        abs(doc["nrmse_by_spectrum_before"][s] - v) > 1e-6 for s, v in f.nrmse_before.items()
    )
    assert UNCALIBRATED_NOTE in result.notes  # the packaged sheet: calibrate first, it says


def test_the_written_sheet_carries_the_accepted_term(found):
    result, out = found
    model = load_model(out / "machine.toml")
    assert "supply-drop" in model.terms
    fitted = result.findings[0].parameters["supply.supply_pressure_drop"]["value"]
    assert model.value("supply.supply_pressure_drop") == pytest.approx(fitted, rel=1e-6)
    assert "ci95" in (out / "machine.toml").read_text()


def test_no_finding_without_a_concealed_effect(nominal, tmp_path):
    result = discover(nominal, tmp_path, OPTIONS)
    assert result.findings == []
    assert result.to_json()["findings"] == []
    assert load_model(tmp_path / "machine.toml").terms == ()


def test_too_few_welds_and_unknown_candidates_are_clear_errors(nominal, tmp_path):
    with pytest.raises(LfwError, match="at least 3 welds"):
        discover(nominal[:2], tmp_path, OPTIONS)
    with pytest.raises(LfwError, match="unknown candidate 'seal-fiction'"):
        discover(nominal, tmp_path, DiscoverOptions(candidates=("seal-fiction",)))


def test_the_page_overlays_each_finding_before_and_after(found, tmp_path):
    result, _ = found
    page = write_report(result, tmp_path / "discover.html").read_text()
    assert "supply-pressure-drop: recording, old and new model on held-out weld" in page
    assert page.count("data:image/png;base64,") >= 2  # heat map and the overlay
    assert "by spectrum in contact and forging" in page
    f = result.findings[0]
    assert f"{100 * f.nrmse_by_spectrum_after[f.signal]:.1f} %" in page
