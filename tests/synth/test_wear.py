"""Per-valve wear in the synthetic plant: valve A wears faster than B, it shows in the
recorded spool positions (so the 4th-stage sub-model sees it), and the truth says how much."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lfwbatch.predict.flows import flow_difference
from lfwbatch.synth.cases import case_specs
from lfwbatch.synth.generate import generate_weld
from lfwbatch.synth.wear import RATE_A, RATE_B, wear_schedule, wear_values

from .conftest import SHORT


def test_wear_grows_the_sub_model_flow_difference(machine, short_spec):
    rms = []
    for w in (0.0, 0.5, 1.0):
        weld, truth = generate_weld(dataclasses.replace(short_spec, wear=w), machine)
        rms.append(flow_difference(weld, machine).rms_l_min)
        assert truth["wear"]["valve_a"] == pytest.approx(RATE_A * w)
        assert truth["wear"]["valve_b"] == pytest.approx(RATE_B * w)
    # new valves: sensor noise only (about 1 l/min); worn: well above it, monotonic
    assert rms[0] < rms[1] < rms[2]
    assert rms[2] > 2.0 * rms[0]


def test_valve_a_wears_faster_in_every_term():
    v = wear_values("blisk-a", 1.0)
    assert v["flow_force_wear_a_n_pa"] == pytest.approx(3 * v["flow_force_wear_b_n_pa"])
    assert v["lap_a"] < v["lap_b"] < 0 and v["flow_gain_a"] > v["flow_gain_b"] > 0


def test_the_wear_schedule_accelerates_from_zero_to_its_end():
    u = np.linspace(0.0, 1.0, 11)
    w = np.array([wear_schedule(x, 1.3) for x in u])
    assert w[0] == 0.0 and w[-1] == pytest.approx(1.3)
    assert np.all(np.diff(w, 2) > 0)  # convex: each step larger than the last


def test_blisks_per_day_spreads_a_trend_over_working_days(machine):
    specs = case_specs("wear-trend", machine, n=24 * 10, seed=3, duration_scale=SHORT,
                       blisks_per_day=1.0)  # fmt: skip
    days = sorted({s.started_at[:10] for s in specs})
    assert len(days) == 10  # one blisk a day
    from datetime import date

    assert all(date.fromisoformat(d).weekday() < 5 for d in days)
