"""Per-weld validation rows and the archive summary (thesis Table 6 shape)."""

from __future__ import annotations

import json
import math

import numpy as np
import polars as pl
import pytest

from lfwbatch.errors import LfwError
from lfwbatch.metrics import (
    THESIS_TABLE6,
    VALIDATION_SCHEMA,
    amplitude_phase,
    nrmse,
    nrmse_std,
    summarize,
    validation_frame,
    validation_rows,
    worst_welds,
)

FS = 1024.0
F0 = 30.0


def weld(seed=0):
    t = np.arange(0.0, 3.0, 1.0 / FS)
    masks = {
        "contact": t < 0.5,
        "conditioning": (t >= 0.5) & (t < 2.5),
        "forging": t >= 2.5,
        "oscillation": (t >= 0.5) & (t < 2.5),
    }
    osc = masks["oscillation"]
    rng = np.random.default_rng(seed)
    wave = np.where(osc, np.cos(2 * np.pi * F0 * t), 0.0)
    lag = np.where(osc, np.cos(2 * np.pi * F0 * t - 0.1), 0.0)
    actual = {
        "position_m": 1e-3 * wave + rng.normal(0, 1e-5, t.size),
        "actuator_p1_pa": 100e5 + 30e5 * wave,
        "command_position_m": 1e-3 * wave,  # an input: not compared
    }
    model = {
        "position_m": 0.95e-3 * lag,
        "actuator_p1_pa": 101e5 + 33e5 * lag,
        "supply_pressure_pa": np.full(t.size, 200e5),  # not recorded: not compared
    }
    return t, actual, model, masks


def test_one_row_per_signal_and_phase_with_the_direct_measures():
    t, actual, model, masks = weld()
    rows = validation_rows("W1", "blisk-A", "production", t, actual, model, masks, FS, F0)
    assert [(r["signal"], r["phase"]) for r in rows] == [
        (s, p) for s in ("position_m", "actuator_p1_pa") for p in masks
    ]
    assert all(set(r) == set(VALIDATION_SCHEMA) for r in rows)
    by = {(r["signal"], r["phase"]): r for r in rows}
    osc = masks["oscillation"]
    for s in ("position_m", "actuator_p1_pa"):
        r = by[(s, "oscillation")]
        ap = amplitude_phase(actual[s][osc], model[s][osc], FS, f0=F0)
        assert r["nrmse"] == pytest.approx(nrmse(actual[s][osc], model[s][osc]), rel=1e-12)
        assert r["nrmse_std"] == pytest.approx(nrmse_std(actual[s][osc], model[s][osc]), rel=1e-12)
        assert r["amplitude_ratio"] == pytest.approx(ap.amplitude_ratio, rel=1e-12)
        assert r["phase_difference_deg"] == pytest.approx(ap.phase_difference_deg, abs=1e-9)
        assert r["n_samples"] == int(osc.sum())
        assert (r["weld_id"], r["component"], r["weld_kind"]) == ("W1", "blisk-A", "production")
    assert by[("actuator_p1_pa", "oscillation")]["amplitude_ratio"] == pytest.approx(1.1, abs=1e-9)
    assert by[("actuator_p1_pa", "oscillation")]["phase_difference_deg"] == pytest.approx(
        -math.degrees(0.1), abs=1e-9
    )
    for phase in ("contact", "forging"):  # no oscillation: AR/PD not meaningful
        r = by[("position_m", phase)]
        assert math.isnan(r["amplitude_ratio"]) and math.isnan(r["frequency_actual_hz"])
        assert not math.isnan(r["nrmse"])


def test_a_mask_with_a_gap_keeps_the_time_base():
    t, actual, model, masks = weld()
    gappy = masks["oscillation"] & ~((t > 1.0) & (t < 1.3))
    rows = validation_rows("W", "c", None, t, actual, model, {"oscillation": gappy}, FS, None)
    p1 = next(r for r in rows if r["signal"] == "actuator_p1_pa")
    assert p1["amplitude_ratio"] == pytest.approx(1.1, abs=1e-9)
    assert p1["phase_difference_deg"] == pytest.approx(-math.degrees(0.1), abs=1e-9)
    assert p1["frequency_actual_hz"] == pytest.approx(F0, abs=1e-9)
    assert p1["n_samples"] == int(gappy.sum())


def test_bad_masks_and_lengths_are_refused_naming_them():
    t, actual, model, masks = weld()
    with pytest.raises(LfwError, match="phase mask 'contact' must be a boolean array"):
        validation_rows(
            "W", "c", None, t, actual, model, {"contact": masks["contact"].astype(int)}, FS, F0
        )
    actual["position_m"] = actual["position_m"][:-1]
    with pytest.raises(LfwError, match="weld W: recording signal 'position_m' has shape"):
        validation_rows("W", "c", None, t, actual, model, masks, FS, F0)


def table(rows):
    base = {
        "component": "c",
        "weld_kind": "production",
        "frequency_actual_hz": 30.0,
        "frequency_model_hz": 30.0,
        "n_samples": 100,
    }
    return validation_frame([{**base, **r} for r in rows])


def row(weld_id, signal, nrmse_, ar, pd, phase="oscillation", nrmse_std_=0.5):
    return {
        "weld_id": weld_id,
        "signal": signal,
        "phase": phase,
        "nrmse": nrmse_,
        "nrmse_std": nrmse_std_,
        "amplitude_ratio": ar,
        "phase_difference_deg": pd,
    }


def test_summary_has_the_json_shape_and_the_thesis_figures():
    frame = table(
        [
            row("A", "position_m", 0.02, 1.00, 5.0),
            row("B", "position_m", 0.04, 1.15, -40.0),
            row("C", "position_m", 0.06, 0.95, 10.0),
            row("D", "position_m", 0.08, 0.85, 30.0),
            row("A", "stroke_m", 0.10, float("nan"), 50.0),
            row("B", "stroke_m", float("nan"), 1.05, 0.0),
            row("A", "position_m", 0.9, 3.0, 170.0, phase="contact"),  # another phase: ignored
        ]
    )
    summary = summarize(frame)
    assert set(summary) == {"welds", "signals"} and summary["welds"] == 4
    assert list(summary["signals"]) == ["position_m", "stroke_m"]
    pos = summary["signals"]["position_m"]
    assert set(pos) == {
        "nrmse_mean",
        "nrmse_max",
        "nrmse_std_mean",
        "ar_out_of_limits",
        "pd_out_of_limits",
        "thesis_nrmse",
        "nrmse_within_thesis",
        "ar_within_thesis",
        "pd_within_thesis",
        "fit_for_limits",
    }
    assert pos["nrmse_mean"] == pytest.approx(0.05, abs=1e-15)
    assert pos["nrmse_max"] == pytest.approx(0.08, abs=1e-15)
    assert pos["nrmse_std_mean"] == pytest.approx(0.5, abs=1e-15)
    assert pos["ar_out_of_limits"] == pytest.approx(0.5, abs=1e-15)  # 1.15 and 0.85 of 4
    assert pos["pd_out_of_limits"] == pytest.approx(0.25, abs=1e-15)  # −40° of 4
    assert pos["thesis_nrmse"] == 0.07
    stroke = summary["signals"]["stroke_m"]
    assert stroke["nrmse_mean"] == pytest.approx(0.10, abs=1e-15)  # the NaN weld left out
    assert stroke["ar_out_of_limits"] == 0.0  # 1 finite AR, inside
    assert stroke["pd_out_of_limits"] == pytest.approx(0.5, abs=1e-15)  # 50° of 2 finite PDs
    assert stroke["thesis_nrmse"] is None
    # against the thesis's real-LF60 row for position (7 %, 0 % AR out, 0 % PD out): the
    # NRMSE is within it, the AR and PD shares are not, so the signal is not fit for limits
    assert (pos["nrmse_within_thesis"], pos["ar_within_thesis"]) == (True, False)
    assert (pos["pd_within_thesis"], pos["fit_for_limits"]) == (False, False)
    assert stroke["fit_for_limits"] is None and stroke["nrmse_within_thesis"] is None
    json.dumps(summary, allow_nan=False)
    assert worst_welds(frame) == {"position_m": "D", "stroke_m": "A"}


def test_a_signal_without_any_value_is_null_in_json():
    nan = float("nan")
    summary = summarize(table([row("A", "servo_drive", nan, nan, nan, nrmse_std_=nan)]))
    fig = summary["signals"]["servo_drive"]
    assert fig["nrmse_mean"] is None and fig["ar_out_of_limits"] is None
    assert (
        json.loads(json.dumps(summary, allow_nan=False))["signals"]["servo_drive"]["thesis_nrmse"]
        == 0.21
    )


def test_summary_refuses_bad_tables():
    good = table([row("A", "position_m", 0.1, 1.0, 0.0)])
    with pytest.raises(LfwError, match=r"lacks column\(s\) \['nrmse_std'\]"):
        summarize(good.drop("nrmse_std"))
    with pytest.raises(
        LfwError, match="no rows for phase 'burn_off'; phases present: \\['oscillation'\\]"
    ):
        summarize(good, phase="burn_off")
    with pytest.raises(
        LfwError, match="duplicated weld × signal pair.*weld 'A' signal 'position_m'"
    ):
        summarize(pl.concat([good, good]))


def test_thesis_table6_holds_the_issue_s_figures():
    expected = {
        "position_m": 0.07,
        "force_n": 0.41,
        "actuator_p1_pa": 0.21,
        "actuator_p2_pa": 0.22,
        "resonator_load_n": 0.13,
        "acceleration_m_s2": 0.29,
        "resonator_p1_pa": 0.08,
        "resonator_p2_pa": 0.07,
        "resonator_x1_m": 0.37,
        "resonator_x2_m": 0.40,
        "valve_a_spool_m": 0.18,
        "servo_drive": 0.21,
    }
    assert {k: v.nrmse_mean for k, v in THESIS_TABLE6.items()} == expected


def test_weld_rows_judge_each_weld_against_the_thesis_bands():
    from lfwbatch.metrics.summary import weld_rows

    frame = table(
        [
            row("A", "position_m", 0.05, 1.09, 35.0),  # inside both bands, NRMSE under 7 %
            row("B", "position_m", 0.08, 1.11, 0.0),  # AR 11 % off: out; NRMSE over 7 %
            row("C", "position_m", 0.01, 0.95, -37.0),  # PD beyond -36°: out
            row("A", "stroke_m", 0.10, float("nan"), float("nan")),  # no thesis figure, no AR
        ]
    )
    rows = {(r["weld_id"], r["signal"]): r for r in weld_rows(frame)}
    a, b, c = (rows[(w, "position_m")] for w in "ABC")
    assert (a["ar_within"], a["pd_within"], a["passed"], a["nrmse_within_thesis"]) == (
        True, True, True, True,
    )  # fmt: skip
    assert (b["ar_within"], b["passed"], b["nrmse_within_thesis"]) == (False, False, False)
    assert (c["ar_within"], c["pd_within"], c["passed"]) == (True, False, False)
    assert a["thesis_nrmse"] == 0.07 and a["component"] == "c"
    s = rows[("A", "stroke_m")]
    assert s["amplitude_ratio"] is None and s["passed"] is None and s["thesis_nrmse"] is None
    json.dumps(list(rows.values()), allow_nan=False)
