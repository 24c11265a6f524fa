"""Runner behaviour: determinism, failure reporting, parameter layout, output time base."""

from __future__ import annotations

import numpy as np

from lfwbatch.sim import params as P
from lfwbatch.sim.model import OUTPUTS, THESIS_MODEL
from lfwbatch.sim.run import run_inputs, setpoint_inputs

from .conftest import short_recipe


def test_parameter_constants_match_names():
    assert all(getattr(P, n.upper()) == i for i, n in enumerate(P.GLOBAL_NAMES))
    assert all(getattr(P, n.upper()) == i for i, n in enumerate(P.VALVE_NAMES))
    assert len(set(P.NAMES)) == P.N_PARAMS == P.N_GLOBAL + 2 * P.N_VALVE_PARAMS
    assert [P.IDX[f"{v}.kv4"] for v in P.VALVES] == [q + P.KV4 for q in P.VALVE_PARAMS]


def test_same_inputs_give_identical_outputs(machine, blisk_a, record_time):
    t = record_time(0.6)
    inputs = setpoint_inputs(short_recipe(machine), machine, t)
    a = run_inputs(THESIS_MODEL, blisk_a, np.zeros(0), inputs, t)
    b = run_inputs(THESIS_MODEL, blisk_a, np.zeros(0), inputs, t)
    for name in OUTPUTS:
        assert np.array_equal(a.channels[name], b.channels[name]), name


def test_blow_up_is_reported_with_reason_and_time(machine, blisk_a, record_time):
    t = record_time(0.6)
    inputs = setpoint_inputs(short_recipe(machine), machine, t)
    p = blisk_a.copy()
    p[list(P.indices("v3_m3"))] = (
        5e-9  # 3rd-stage oil springs ring far beyond the explicit stability limit
    )
    res = run_inputs(THESIS_MODEL, p, np.zeros(0), inputs, t)
    assert not res.ok
    assert "at t =" in res.reason
    assert 0.0 < res.fail_time_s < 0.6


def test_outputs_on_a_time_base_between_controller_samples(machine, blisk_a):
    """A 1000 Hz recording falls between the 8192 Hz controller samples: outputs blend."""
    t = np.arange(600) / 1000.0
    inputs = setpoint_inputs(short_recipe(machine), machine, t)
    res = run_inputs(THESIS_MODEL, blisk_a, np.zeros(0), inputs, t)
    assert res.ok
    assert res.channels["position_m"].shape == t.shape
    assert np.all(np.isfinite(res.channels["position_m"]))
    fine = np.arange(int(0.6 * 8192)) / 8192
    dense = run_inputs(
        THESIS_MODEL,
        blisk_a,
        np.zeros(0),
        setpoint_inputs(short_recipe(machine), machine, fine),
        fine,
    )
    expected = np.interp(t, fine, dense.channels["position_m"])
    assert np.max(np.abs(res.channels["position_m"] - expected)) < 1e-9
